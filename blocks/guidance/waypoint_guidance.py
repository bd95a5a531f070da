"""Waypoint guidance: a list of waypoints becomes a smooth reference with speed and
acceleration limits, the block a mission is flown with (in process and onboard alike).

The reference is Fossen's third-order reference model (Fossen, *Handbook of Marine Craft
Hydrodynamics and Motion Control*, 2nd ed., 2021, ch. 12, the reference models of guidance
systems), a critically damped filter ``(s + w)^3`` from the current waypoint ``r`` to the
desired position ``p_d``, with saturation elements on its velocity and acceleration:

- ``j = w^3 (r - p_d) - 3 w^2 v_d - 3 w a_d`` (the jerk, m/s^3);
- ``a_d <- sat(a_d + dt j, a_max)``, ``v_d <- sat(v_d + dt a_d, U)``, ``p_d <- p_d + dt v_d``
  (semi-implicit Euler at the block's ``dt``), ``sat`` limiting a vector's length;
  when the speed limit ``U`` binds, ``a_d`` is the velocity's actual change per step, so
  ``a_d`` stays the derivative of ``v_d``, within ``a_max``.

Being isotropic, the filter started at rest moves ``p_d`` on the straight line to the
waypoint. The yaw has the same filter on the wrapped yaw error, limited in rate and
acceleration; its target is the waypoint's yaw, or along the path (the bearing from ``p_d``
to the waypoint, kept when less than 0.1 m remains horizontally). Roll and pitch are zero.

Waypoint ``i`` is reached when the vehicle (the block's input ``eta``) has been within its
acceptance radius for its hold time; the next becomes the target. After the last, the
reference holds it (station keeping). The output ``waypoint`` is the current waypoint's index
(``n`` once every waypoint is reached). The yaw output is put on the branch of the vehicle's
yaw (``eta[5] + wrap(psi_d - eta[5])``), so a vehicle that reports its yaw in (-pi, pi] is
never told to turn a full circle.
"""

import math
from typing import NamedTuple

import numpy as np

from ...core.block import kernel_block
from ...core.jit import njit
from ...core.signals import signal_labels

__all__ = ["WaypointParams", "waypoint_guidance", "GUIDANCE_STATES", "GUIDANCE_OUTPUTS", "waypoint_index",
           "retarget_state", "follow_state"]

#: The block's states: the reference model's position, velocity, acceleration (NED, m and
#: derivatives), yaw, yaw rate, yaw acceleration, the yaw target (rad), the current waypoint's
#: index, the time the vehicle has been inside its radius (s).
GUIDANCE_STATES = (signal_labels("p_d", 3) + signal_labels("v_d", 3) + signal_labels("a_d", 3)
                   + ["psi_d", "r_d", "r_d_dot", "psi_target", "waypoint", "held"])
#: Its outputs: the tracking controllers' reference, and the current waypoint's index.
GUIDANCE_OUTPUTS = (signal_labels("eta_d", 6) + signal_labels("eta_d_dot", 6) + signal_labels("eta_d_ddot", 6)
                    + ["waypoint"])
_PSI_TARGET, _WAYPOINT, _HELD = 12, 13, 14
_ALONG_MIN_M = 0.1       # m: closer than this horizontally, "along the path" keeps its last bearing


class WaypointParams(NamedTuple):
    """The guidance's constants."""

    points: np.ndarray   #: (n, 3) NED positions (m)
    yaw: np.ndarray      #: (n,) the yaw at each waypoint (rad); NaN: along the path
    radius: np.ndarray   #: (n,) acceptance radii (m)
    hold: np.ndarray     #: (n,) hold times (s)
    speed: np.ndarray    #: (n,) the speed limit on the way to each waypoint (m/s)
    accel: float         #: the acceleration limit (m/s^2)
    yaw_rate: float      #: the yaw rate limit (rad/s)
    yaw_accel: float     #: the yaw acceleration limit (rad/s^2)
    omega: float         #: the reference model's natural frequency w (rad/s)
    dt: float            #: the sample time (s)


@njit
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def _guidance_output(t, x, u, p):
    y = np.zeros(19)
    for i in range(3):
        y[i], y[6 + i], y[12 + i] = x[i], x[3 + i], x[6 + i]
    y[5] = u[5] + _wrap(x[9] - u[5])          # on the vehicle's yaw branch
    y[11], y[17] = x[10], x[11]
    y[18] = x[_WAYPOINT]
    return y


@njit
def _limit(v, most):
    """``v`` shortened to length ``most`` if longer (in place); returns the factor applied."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n > most:
        f = most / n
        for i in range(3):
            v[i] *= f
        return f
    return 1.0


@njit
def _guidance_update(t, x, u, p):
    out = x.copy()
    n = p.points.shape[0]
    i = int(x[_WAYPOINT])
    if i < n:                                     # reached once the vehicle has been inside for the hold time
        d = math.sqrt((u[0] - p.points[i, 0]) ** 2 + (u[1] - p.points[i, 1]) ** 2 + (u[2] - p.points[i, 2]) ** 2)
        held = x[_HELD] + p.dt if d <= p.radius[i] else 0.0
        if d <= p.radius[i] and held >= p.hold[i]:
            i, held = i + 1, 0.0
        out[_WAYPOINT], out[_HELD] = float(i), held
    k = min(i, n - 1)
    w, h = p.omega, p.dt
    a = np.empty(3)
    for j in range(3):
        jerk = w ** 3 * (p.points[k, j] - x[j]) - 3.0 * w * w * x[3 + j] - 3.0 * w * x[6 + j]
        a[j] = x[6 + j] + h * jerk
    _limit(a, p.accel)
    v = np.empty(3)
    for j in range(3):
        v[j] = x[3 + j] + h * a[j]
    if _limit(v, p.speed[k]) < 1.0:
        for j in range(3):
            a[j] = (v[j] - x[3 + j]) / h          # the velocity's actual change: a_d stays its derivative
    for j in range(3):
        out[j], out[3 + j], out[6 + j] = x[j] + h * v[j], v[j], a[j]
    # the yaw: the waypoint's, or along the path (kept when the waypoint is nearly under p_d)
    target = x[_PSI_TARGET]
    if math.isnan(p.yaw[k]):
        dx, dy = p.points[k, 0] - x[0], p.points[k, 1] - x[1]
        if math.sqrt(dx * dx + dy * dy) > _ALONG_MIN_M:
            target = math.atan2(dy, dx)
    else:
        target = p.yaw[k]
    jerk = w ** 3 * _wrap(target - x[9]) - 3.0 * w * w * x[10] - 3.0 * w * x[11]
    r_dot = min(max(x[11] + h * jerk, -p.yaw_accel), p.yaw_accel)
    r = min(max(x[10] + h * r_dot, -p.yaw_rate), p.yaw_rate)
    r_dot = (r - x[10]) / h
    out[9], out[10], out[11], out[_PSI_TARGET] = x[9] + h * r, r, r_dot, target
    return out


def _column(name, value, n, positive, unit):
    v = np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else value, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"waypoints: {name} must be one number or one per waypoint ({n}), got shape {v.shape}")
    if not np.all(np.isfinite(v)) or np.any(v <= 0 if positive else v < 0):
        raise ValueError(f"waypoints: {name} must be finite and {'> 0' if positive else '>= 0'} {unit} "
                         f"(got {value!r})")
    return v


def _positive(name, value, unit):
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"waypoints: {name} must be a finite number > 0 {unit} (got {value!r})")
    return value


def waypoint_guidance(points, speed=0.5, accel=0.1, radius=0.5, hold=0.0, yaw=None, *, dt, omega=0.5,
                      yaw_rate=0.3, yaw_accel=0.1, name="reference"):
    """The waypoint guidance block (module docstring).

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Waypoints, NED (m): north, east, depth.
    speed : float or array_like, shape (n,), optional
        The speed limit (m/s), or one per waypoint (on the way to it).
    accel : float, optional
        The acceleration limit (m/s^2).
    radius : float or array_like, shape (n,), optional
        Acceptance radii (m).
    hold : float or array_like, shape (n,), optional
        Time to stay inside the radius before the next waypoint (s).
    yaw : float or array_like, shape (n,), optional
        The yaw at each waypoint (rad); NaN or None: along the path.
    dt : float
        The sample time (s), > 0.
    omega : float, optional
        The reference model's natural frequency (rad/s).
    yaw_rate, yaw_accel : float, optional
        The yaw's rate (rad/s) and acceleration (rad/s^2) limits.
    name : str, optional

    Returns
    -------
    Block
        Inputs ``eta[0..5]`` (the vehicle's pose, for the acceptance radii and the yaw branch),
        outputs ``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` (6 each) and ``waypoint``;
        feedthrough; states ``GUIDANCE_STATES``, which start at the vehicle's position and
        yaw, at rest, at waypoint 0. Its ``parameters``: ``points``, ``params``
        (``WaypointParams``).

    Raises
    ------
    ValueError
        Naming the argument: points not (n, 3) finite numbers, a limit not a positive number.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1 or not np.all(np.isfinite(pts)):
        raise ValueError(f"waypoints: points must be finite with shape (n, 3), n >= 1: north, east, depth (m) "
                         f"(got shape {pts.shape})")
    n = pts.shape[0]
    yaws = np.full(n, np.nan) if yaw is None else np.broadcast_to(np.asarray(yaw, dtype=float), (n,)).copy()
    if np.any(np.isinf(yaws)):
        raise ValueError(f"waypoints: yaw must be finite (rad) or NaN for along the path (got {yaw!r})")
    if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"waypoints: dt must be a sample time > 0 s (got {dt!r}); the guidance is sampled")
    params = WaypointParams(pts.copy(), yaws, _column("radius", radius, n, True, "m"),
                            _column("hold", hold, n, False, "s"),
                            _column("speed", speed, n, True, "m/s"), _positive("accel", accel, "m/s^2"),
                            _positive("yaw_rate", yaw_rate, "rad/s"), _positive("yaw_accel", yaw_accel, "rad/s^2"),
                            _positive("omega", omega, "rad/s"), float(dt))

    def initial_state(vehicle_state=None, reference=None):
        x0 = np.zeros(len(GUIDANCE_STATES))
        if vehicle_state is not None:
            eta = np.asarray(vehicle_state, dtype=float)[:6]
            x0[:3], x0[9], x0[_PSI_TARGET] = eta[:3], eta[5], eta[5]
        return x0

    return kernel_block(_guidance_output, _guidance_update, params, inputs=signal_labels("eta", 6),
                        outputs=list(GUIDANCE_OUTPUTS), states=list(GUIDANCE_STATES), dt=float(dt), name=name,
                        direct_feedthrough=True, finite_input="input eta", initial_state=initial_state,
                        parameters={"points": pts.copy(), "params": params})


def waypoint_index(x):
    """The current waypoint's index in a guidance state ``x`` (``n`` once all are reached)."""
    return int(x[_WAYPOINT])


def retarget_state(x, index=0):
    """A guidance state ``x`` that goes on from where it is toward waypoint ``index`` of a new list
    (the reference keeps its position, velocity and acceleration: no jump).
    """
    out = np.array(x, dtype=float)
    out[_WAYPOINT], out[_HELD] = float(index), 0.0
    return out


def follow_state(x, eta, eta_dot, yaw=True):
    """A guidance state ``x`` whose reference is moved onto the vehicle's horizontal position
    (and, with ``yaw``, its heading), moving as the vehicle does: ``eta`` (m, rad) and ``eta_dot``
    (m/s, rad/s, NED). The reference then holds only the depth, level (and the heading where
    it was last followed), as ArduSub's depth hold does while the pilot flies the rest, and the
    controller sees no error on the axes the pilot flies.
    """
    out = np.array(x, dtype=float)
    out[0:2], out[3:5], out[6:8] = eta[0:2], eta_dot[0:2], 0.0
    if yaw:
        out[9], out[10], out[11], out[12] = eta[5], eta_dot[5], 0.0, eta[5]
    return out
