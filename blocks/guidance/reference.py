"""Reference trajectories as source blocks: ``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` with
analytic derivatives.

Each factory but :func:`waypoints` returns a :class:`~auvtrack.core.Block` with no inputs and outputs
``eta_d[0..5]``, ``eta_d_dot[0..5]``, ``eta_d_ddot[0..5]``; the trajectory itself, a function
``t -> ndarray (3, 6)`` (rows: value, first and second derivative), is
``block.parameters["trajectory"]``. :func:`waypoints` is the waypoint guidance
(``auvtrack.blocks.guidance.waypoint_guidance``): a sampled block that reads the vehicle's
pose and flies the waypoints one after the other within speed and acceleration limits.
"""

from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from ...core.block import Block, BlockKernel
from ...core.jit import njit
from ...core.signals import check_finite, signal_labels
from .waypoint_guidance import waypoint_guidance as waypoints

__all__ = ["line", "helix", "from_function", "spline", "waypoints", "line_trajectory", "helix_trajectory",
           "reference_block", "OUTPUTS"]

OUTPUTS = signal_labels("eta_d", 6) + signal_labels("eta_d_dot", 6) + signal_labels("eta_d_ddot", 6)


def reference_block(trajectory, dt=0, name="reference"):
    """A source block from a trajectory function.

    Parameters
    ----------
    trajectory : callable
        ``trajectory(t) -> array (3, 6)``: ``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` at ``t``
        (m, rad and their derivatives).
    dt : float, optional
        0 (continuous) or the sample time (s).
    name : str, optional

    Returns
    -------
    Block
        No feedthrough (no inputs). With a ``kernel`` when sampled and ``trajectory`` carries
        one (``trajectory.kernel = (output, params)``: the line and the helix do).
    """
    def output(t, x, u, params):
        r = np.asarray(trajectory(t), dtype=float)
        if r.shape != (3, 6):
            raise ValueError(f"block '{name}': trajectory(t) must return shape (3, 6): eta_d, "
                             f"eta_d_dot, eta_d_ddot (got {r.shape})")
        check_finite(name, "reference", r)
        return r.ravel()

    compiled = getattr(trajectory, "kernel", None) if dt else None
    return Block(None, output, inputs=0, outputs=OUTPUTS, dt=dt, name=name, direct_feedthrough=False,
                 kernel=BlockKernel(compiled[0], None, compiled[1]) if compiled else None,
                 parameters={"trajectory": trajectory})


class LineParams(NamedTuple):
    """The straight line's constants (m, m/s, rad)."""

    start: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray


class HelixParams(NamedTuple):
    """The helix's constants: radius (m), rate (rad/s), climb (m/s), start depth (m), pitch (rad)."""

    radius: float
    omega: float
    climb: float
    z0: float
    theta: float


@njit
def _line_at(t, p0, v, att):
    r = np.zeros((3, 6))
    for i in range(3):
        r[0, i] = p0[i] + v[i] * t
        r[0, 3 + i] = att[i]
        r[1, i] = v[i]
    return r


@njit
def _line_output(t, x, u, p):
    return _line_at(t, p.start, p.velocity, p.attitude).ravel()


@njit
def _helix_at(t, R, w, climb, z0, theta):
    s, c = np.sin(w * t), np.cos(w * t)
    return np.array((
        (R * s, R * c, climb * t + z0, 0.0, theta, w * t),
        (R * w * c, -R * w * s, climb, 0.0, 0.0, w),
        (-R * w * w * s, -R * w * w * c, 0.0, 0.0, 0.0, 0.0),
    ))


@njit
def _helix_output(t, x, u, p):
    return _helix_at(t, p.radius, p.omega, p.climb, p.z0, p.theta).ravel()


def line_trajectory(start=(0.0, 0.5, 1.5), velocity=(0.1, 0.1, 0.2),
                    attitude=(0.0, -np.arctan(np.sqrt(2.0)), np.pi / 4)):  # noqa: B008 (a tuple of floats, immutable)
    """Straight line at constant velocity and attitude; defaults are the paper's eq. (81).

    ``p(t) = start + velocity t``, ``[phi, theta, psi] = attitude`` (the defaults point the
    vehicle along its path: ``theta = -atan(sqrt 2)``, ``psi = pi/4``).

    Parameters
    ----------
    start, velocity : sequence of 3 floats
        Position at ``t = 0`` (m) and velocity (m/s), NED.
    attitude : sequence of 3 floats
        Roll, pitch, yaw (rad).

    Returns
    -------
    callable ``t -> ndarray (3, 6)``
    """
    p0, v = np.asarray(start, float), np.asarray(velocity, float)
    att = np.asarray(attitude, float)
    for name, a in (("start", p0), ("velocity", v), ("attitude", att)):
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"line_trajectory: {name} must be 3 finite numbers (got {a.tolist()})")

    def trajectory(t):
        return _line_at(float(t), p0, v, att)
    trajectory.kernel = (_line_output, LineParams(p0, v, att))
    return trajectory


def helix_trajectory(radius=1.0, omega=0.2, climb=0.1, z0=1.0, theta=-np.arctan(0.5)):  # noqa: B008 (a float)
    """Helix; defaults are the paper's eq. (82).

    ``x = R sin(w t)``, ``y = R cos(w t)``, ``z = climb t + z0``, ``phi = 0``,
    ``theta`` constant, ``psi = w t``.

    Parameters
    ----------
    radius : float
        ``R`` (m).
    omega : float
        ``w`` (rad/s).
    climb : float
        Vertical speed (m/s; positive is down in NED).
    z0 : float
        Depth at ``t = 0`` (m).
    theta : float
        Pitch (rad).

    Returns
    -------
    callable ``t -> ndarray (3, 6)``
    """
    params = HelixParams(float(radius), float(omega), float(climb), float(z0), float(theta))
    if not np.all(np.isfinite(params)):
        raise ValueError(f"helix_trajectory: radius, omega, climb, z0, theta must be finite (got {params})")

    def trajectory(t):
        return _helix_at(float(t), *params)
    trajectory.kernel = (_helix_output, params)
    return trajectory


def line(dt=0, name="reference", **params):
    """The paper's straight line (81) as a block; ``params`` go to :func:`line_trajectory`."""
    return reference_block(line_trajectory(**params), dt=dt, name=name)


def helix(dt=0, name="reference", **params):
    """The paper's helix (82) as a block; ``params`` go to :func:`helix_trajectory`."""
    return reference_block(helix_trajectory(**params), dt=dt, name=name)


def from_function(func, dt=0, name="reference"):
    """A reference from a user function.

    Parameters
    ----------
    func : callable
        ``func(t)`` returning ``(eta_d, eta_d_dot, eta_d_ddot)``, each 6 numbers, with the
        derivatives computed analytically by the user.
    dt : float, optional
    name : str, optional
    """
    if not callable(func):
        raise ValueError(f"func must be callable: func(t) -> (eta_d, eta_d_dot, eta_d_ddot) (got {func!r})")
    return reference_block(lambda t: np.vstack(func(t)), dt=dt, name=name)


def spline(times, points, dt=0, name="reference"):
    """A C2-smooth reference through poses at given times: a clamped cubic spline per coordinate
    (:func:`waypoints` is the guidance that flies waypoints at a speed instead).

    The vehicle starts and ends at rest (zero first derivative at both ends); the spline is
    twice continuously differentiable in between, and the reference holds the last waypoint
    after the last time (before the first time, the first).

    Parameters
    ----------
    times : array_like, shape (k,)
        Strictly increasing times (s), ``k >= 2``.
    points : array_like, shape (k, 6)
        ``eta`` at those times (m, rad); angles are not wrapped.
    dt : float, optional
    name : str, optional
    """
    times = np.asarray(times, dtype=float)
    points = np.asarray(points, dtype=float)
    if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
        raise ValueError("spline: times must be at least 2 finite, strictly increasing numbers")
    if points.shape != (times.size, 6) or not np.all(np.isfinite(points)):
        raise ValueError(f"spline: points must be finite with shape ({times.size}, 6) (got {points.shape})")
    spline = CubicSpline(times, points, axis=0, bc_type="clamped")
    d1, d2 = spline.derivative(1), spline.derivative(2)
    t0, t1 = times[0], times[-1]

    def trajectory(t):
        if t <= t0:
            return np.vstack((points[0], np.zeros(6), np.zeros(6)))
        if t >= t1:
            return np.vstack((points[-1], np.zeros(6), np.zeros(6)))
        return np.vstack((spline(t), d1(t), d2(t)))
    return reference_block(trajectory, dt=dt, name=name)
