"""The vehicle as ArduPilot SITL's JSON physics: ArduSub's own firmware flies auvtrack's plant.

``sim_vehicle.py -v ArduSub -f vectored_6dof --model JSON`` runs ArduSub with an external
physics: every loop it sends its servo outputs to UDP port 9002 and waits for the sensors'
reply (lockstep, as fast as both sides go). :class:`JsonPhysics` is that physics, by the rules
of ArduPilot's ``libraries/SITL/SIM_JSON.cpp`` and ``libraries/SITL/examples/JSON/readme.md``:

- a packet with a new ``frame_count`` steps the plant by ``1 / frame_rate`` s (in RK4 substeps
  of at most :data:`MAX_STEP`) under the thrust its PWM gives (the vehicle's ``[ardupilot]``
  table: motor map, directions, PWM-thrust curve; :mod:`auvtrack.plant.ardupilot`), and is
  answered with the new state;
- the same ``frame_count`` again is a resend (ArduPilot's reply was lost): the same reply again,
  no step;
- a smaller ``frame_count`` means ArduPilot restarted: the vehicle goes back to its start at
  t = 0, and the packet steps it from there;
- a datagram of another size or magic, or with ``frame_rate`` 0, is dropped and counted by
  reason (:mod:`auvtrack.hil.ardupilot_wire`), never stepped, never answered;
- after a pause of :data:`STALL` (the physics starting, or stopped a while), the datagrams
  queued are read together, and of copies of one frame (ArduPilot's resends, one a second) only
  the last is answered: ArduPilot reads one reply a frame, so a reply to each would leave it
  that many frames behind for the rest of the run.

The reply (:func:`~auvtrack.hil.ardupilot_wire.sensor_line`) goes to the address the packet came
from: the time, the gyro (body rates), the accelerometer's specific force (the body origin's
acceleration minus gravity, in body axes), the NED position (the plant's frame: its origin is
the start's surface point when ``eta0`` is 0) and velocity, the body-to-NED quaternion, with
``seabed`` the downward altimeter as ``rng_1`` (:data:`NO_RANGE` when its beam misses the
seabed), and the battery. ArduPilot's SITL adds its own sensor noise and biases (its ``SIM_*``
parameters) to these, so they are the truth.

The water (:mod:`auvtrack.hil.water`): a constant ocean current acts through the plant's own
kinetics in a current, and thruster faults, each from its onset in physics time on, act on the
thrust the PWM gives, by the thrusters block's own kernels, as in the closed loop's runs.

Every datagram's handling is guarded: an error is counted and logged and the physics goes on. A
state that diverges is reported, and the vehicle goes back to its start.
"""

import json
import math
import select
import signal
import socket
import sys
import time

import numpy as np

from ..core.jit import njit
from ..plant.ardupilot import require_ardupilot
from ..plant.disturbances import no_disturbance
from ..plant.propulsion import thrust_wrench
from ..plant.quaternion import euler_state, quaternion_state, quaternion_state_derivative, quaternion_step
from ..plant.surface import equivalent_radius
from .ardupilot_wire import PacketError, parse_servo_packet, sensor_line
from .servable import MAX_ACCELERATION, check_servable
from .telemetry import battery_current
from .water import Water

__all__ = ["JsonPhysics", "serve_ardupilot_json", "DEFAULT_PORT", "MAX_STEP", "STATE_LIMIT", "NO_RANGE"]

#: The port ArduPilot's JSON backend sends to (``SIM_JSON.h``: ``control_port``).
DEFAULT_PORT = 9002
#: Longest RK4 substep (s): a frame of ``1 / frame_rate`` s takes ``ceil(dt / MAX_STEP)`` of them.
MAX_STEP = 0.01
#: A pause between datagrams (s) after which the queue may hold ArduPilot's resends (it resends
#: after a second without a reply: ``SIM_JSON.cpp``, ``recv_fdm``), and is read as a batch.
STALL = 0.5
#: A state component beyond this (m, m/s, rad/s) counts as diverged.
STATE_LIMIT = 1e6
#: ``rng_1`` when the altimeter's beam misses the seabed (m): ArduPilot's SITL rangefinder takes a
#: negative distance as no reading (``AP_RangeFinder_SITL::update``).
NO_RANGE = -1.0


@njit(inline="never")
def _frame(model, B, u, u_min, u_max, x, tau_d, h, substeps, surface_radius, tau, x_next, x_dot, v_c=None):
    """One frame's physics in one compiled call: ``tau = thrust_wrench(B, u, ...)``, ``x_next =
    quaternion_step(model, x, tau, tau_d, h, ..., v_c)`` and ``x_dot`` the state derivative at
    ``x_next`` (its ``nu_dot`` is the accelerometer's), written into ``tau``, ``x_next``,
    ``x_dot``. The same kernels as called one by one (the same numbers), without paying the
    ``Model`` tuple's passing three times (about 15 us a frame). ``v_c`` (NED, m/s) omitted:
    still water, compiled without the current's terms.
    """
    thrust_wrench(B, u, u_min, u_max, tau)
    quaternion_step(model, x, tau, tau_d, h, substeps, x_next, surface_radius, v_c)
    quaternion_state_derivative(model, x_next, tau, tau_d, x_dot, surface_radius, v_c)
    return x_next


def _copy_follows(batch, i):
    # The next datagram of the batch is the same frame from the same peer (ArduPilot resent it):
    # then only that one is answered. SIM_JSON's recv_fdm reads one datagram a frame, so a reply
    # to every copy would stay queued there, and ArduPilot would fly on replies that many frames
    # old for the rest of the run.
    if i + 1 >= len(batch):
        return False
    (data, addr), (after, addr_after) = batch[i], batch[i + 1]
    return addr_after == addr and len(after) == len(data) and after[4:8] == data[4:8]


class JsonPhysics:
    """A vehicle behind ArduPilot's JSON physics interface.

    Parameters
    ----------
    vehicle : Vehicle
        With an ``[ardupilot]`` table (:func:`~auvtrack.plant.ardupilot.require_ardupilot`).
    bind : tuple
        ``(host, port)``; port 0 picks a free one (see :attr:`port`).
    eta0, nu0 : array_like, shape (6,)
        The start (m, rad; m/s, rad/s), to which a restart returns.
    disturbance : callable
        ``tau_d(t)`` (N, N m).
    surface : bool
        Buoyancy fades above ``z = 0`` (:mod:`auvtrack.plant.surface`).
    seabed : float, optional
        Depth (m) of the flat seabed the altimeter (``rng_1``) sees; None: no altimeter.
    frame : str, optional
        The frame ArduSub is configured for; refused unless it is the vehicle file's.
    current : tuple, optional
        ``(speed, direction_deg)`` of a constant ocean current: m/s, and the direction it flows
        towards (deg from north, clockwise), as a scenario's (:class:`~auvtrack.hil.water.Water`).
    faults : sequence of dict, optional
        Thruster faults as a scenario's (:func:`~auvtrack.plant.propulsion.parse_faults`), each
        from ``at`` seconds of physics time on (again after a restart).
    log : callable, optional
        ``log(text)`` for the first packet, the water, each fault's onset, restarts, divergence
        and errors.

    Raises
    ------
    ValueError
        A vehicle without an ``[ardupilot]`` table, another frame, a start that is not finite, a
        malformed current or fault.
    """

    def __init__(self, vehicle, bind=("127.0.0.1", DEFAULT_PORT), eta0=(0.0,) * 6, nu0=(0.0,) * 6,
                 disturbance=no_disturbance, surface=True, seabed=None, frame=None, current=None, faults=(),
                 log=None):
        self.frame = require_ardupilot(vehicle)
        if frame is not None and frame != self.frame.frame:
            raise ValueError(f"--frame {frame}: vehicle {vehicle.name!r} is set up for ArduSub's "
                             f"{self.frame.frame} frame ([ardupilot] frame in its file)")
        check_servable(vehicle, MAX_STEP)            # the whole damping's stiffness too, at the largest substep
        worst = max(abs(v) for v in self.frame.curve.limits)
        if worst / vehicle.M[0, 0] > MAX_ACCELERATION:
            raise ValueError(f"vehicle {vehicle.name!r}: ardupilot.thrust_curve.thrust reaches {worst:g} N, which "
                             f"would accelerate {vehicle.M[0, 0]:g} kg beyond {MAX_ACCELERATION:g} m/s^2; give the "
                             "thruster's thrust in N")
        x12 = np.concatenate((np.asarray(eta0, float), np.asarray(nu0, float)))
        if x12.shape != (12,) or not np.all(np.isfinite(x12)) or np.max(np.abs(x12)) >= STATE_LIMIT / 2:
            raise ValueError("eta0 and nu0 must be 6 finite numbers each, within the state limit")
        if seabed is not None and not (math.isfinite(seabed) and seabed > 0):
            raise ValueError(f"seabed must be a depth > 0 m (got {seabed!r})")
        self.vehicle, self.disturbance, self.seabed = vehicle, disturbance, seabed
        self._zero6 = np.zeros(6)       # tau_d without a disturbance: not a call and an array a frame
        self._x_dot = np.empty(13)
        self.surface_radius = equivalent_radius(vehicle) if surface else 0.0
        self.x0 = quaternion_state(x12)
        # each thruster's limits along its direction: the curve's ends, signed by how it is mounted
        # (a thruster mounted against its direction gives its full forward thrust as the lower limit)
        ends = np.multiply.outer(np.asarray(self.frame.directions, float), self.frame.curve.limits)
        self._lo, self._hi = ends.min(axis=1), ends.max(axis=1)
        self.water = Water(vehicle, self._lo, self._hi, current, faults)
        self._in_current = () if self.water.v_c is None else (self.water.v_c,)     # _frame's v_c, or none
        self._B, self._model = vehicle.B, vehicle.model
        self._thrust_lut = self.frame.curve.thrust_at(np.arange(65536)).tolist()    # us -> N
        # battery_current is affine in sum |u|: its two coefficients, so that a frame sums floats
        idle = battery_current(np.zeros(1), True)
        self._battery = (idle, battery_current(np.ones(1), True) - idle)
        self._channels = [(int(m) - 1, float(d)) for m, d in zip(self.frame.motors, self.frame.directions, strict=True)]
        self._log = lambda text: None              # the warm-up below logs nothing
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.port = self.sock.getsockname()[1]
        #: what became of every datagram: stepped, resent (answered again), restarts, dropped
        self.stats = dict.fromkeys(("received", "stepped", "resent", "restarts", "skipped_frames", "resets"), 0)
        self.dropped, self.errors = {}, {}
        self.peer = None
        self._substeps = {}
        try:
            self._reset()
            self.step((1500,) * 16, 400)    # compiles (or loads) the kernels before ArduPilot waits on them
            self._reset()                   # frame_count None: no frame stepped yet
        except BaseException:
            self.sock.close()               # a physics that cannot start keeps no port
            raise
        self._reply = None
        self._log = log or self._log
        if self.water.describe():
            self.log(f"water: {self.water.describe()}")

    # -- the vehicle --------------------------------------------------------------------------

    @property
    def t(self):
        """Physics time (s): the sum of the steps taken since the start."""
        return self._t_base + self._k / self._rate if self._rate else self._t_base

    @property
    def eta_nu(self):
        """The true ``[eta, nu]`` (12,), the yaw in ``(-pi, pi]``."""
        return euler_state(self.x, 0.0)

    def _reset(self):
        self.x, self.u = self.x0.copy(), np.zeros(self.vehicle.n_thrusters)
        self._pwm_thrust = self.u.tolist()
        self._current = battery_current(self.u, True)
        self._t_base, self._k, self._rate = 0.0, 0, 0
        self.frame_count = None
        self.water.rewind()

    def step(self, pwm, frame_rate):
        """Advance by ``1 / frame_rate`` s under the thrust that the servo outputs ``pwm`` (us)
        give, and return the reply of the new state (bytes).

        Parameters
        ----------
        pwm : sequence of int
            ArduPilot's servo outputs 1..16 (or 32), us.
        frame_rate : int
            Hz.
        """
        if frame_rate != self._rate:                # a new step size: time so far is kept exactly
            self._t_base, self._k, self._rate = self.t, 0, frame_rate
        dt = 1.0 / frame_rate
        substeps = self._substeps.get(frame_rate) or self._substeps.setdefault(frame_rate, math.ceil(dt / MAX_STEP))
        # servo_thrust(self.frame, pwm) by table lookup: the curve at every whole pulse width
        lut = self._thrust_lut
        self._pwm_thrust = thrust = [d * lut[pwm[c]] for c, d in self._channels]
        u, lo, hi, t = np.array(thrust), self._lo, self._hi, self.t
        if t >= self.water.faults_from:              # a fault has begun: the thrust delivered
            u, (lo, hi) = self.water.delivered(t, u), self.water.unbounded
            thrust = u.tolist()
            if t >= self.water.next_onset:
                for line in self.water.announce(t):
                    self.log(line)
        self.u = u
        self._current = self._battery[0] + self._battery[1] * sum(map(abs, thrust))
        tau_d = self._zero6 if self.disturbance is no_disturbance else np.asarray(self.disturbance(t), float)
        tau, x_dot = np.empty(6), self._x_dot
        x = _frame(self._model, self._B, u, lo, hi, self.x, tau_d, dt, substeps, self.surface_radius,
                   tau, np.empty(13), x_dot, *self._in_current)
        xl = x.tolist()
        total = sum(xl)         # not finite for a NaN or an inf: min and max cannot be trusted then
        if math.isfinite(total) and max(xl) < STATE_LIMIT and min(xl) > -STATE_LIMIT:
            self.x = x
            self._k += 1
            return self._line(xl, x_dot[7:10].tolist())
        self.stats["resets"] += 1
        self.log(f"diverged at t = {self.t:.3f} s; vehicle reset to its start at t = 0")
        self._reset()
        return self.reply(tau, tau_d)

    def reply(self, tau=None, tau_d=None):
        """The sensor line (bytes) of the current state, ``tau``, ``tau_d`` the wrenches (N, N m)
        acting on it (for the accelerometer; default zero).
        """
        zero = np.zeros(6)
        nu_dot = quaternion_state_derivative(self._model, self.x, zero if tau is None else tau,
                                             zero if tau_d is None else tau_d, None, self.surface_radius,
                                             *self._in_current)
        return self._line(self.x.tolist(), nu_dot[7:10].tolist())

    def _line(self, xl, nu_dot_1):
        # the reply of the state xl (13 floats) whose body acceleration is nu_dot_1 (m/s^2)
        _, _, z, w, qx, qy, qz, u, v, wb, p, q, r = xl
        u_dot, v_dot, w_dot = nu_dot_1
        g = self.vehicle.g
        r22 = 1 - 2 * (qx * qx + qy * qy)
        # the accelerometer at the body origin: nu_dot_1 + omega x v - R^T g (body axes)
        accel = (u_dot + q * wb - r * v - g * 2 * (qx * qz - qy * w),
                 v_dot + r * u - p * wb - g * 2 * (qy * qz + qx * w),
                 w_dot + p * v - q * u - g * r22)
        velocity = ((1 - 2 * (qy * qy + qz * qz)) * u + 2 * (qx * qy - qz * w) * v + 2 * (qx * qz + qy * w) * wb,
                    2 * (qx * qy + qz * w) * u + (1 - 2 * (qx * qx + qz * qz)) * v + 2 * (qy * qz - qx * w) * wb,
                    2 * (qx * qz - qy * w) * u + 2 * (qy * qz + qx * w) * v + r22 * wb)
        rng = None
        if self.seabed is not None:
            # the slant range (telemetry.slant_range: cos(phi) cos(theta) = r22), or NO_RANGE when
            # the beam misses the seabed: SIM_JSON keeps the last rng_1 of a reply without one
            rng = max(self.seabed - z, 0.0) / r22 if r22 > 1e-9 else NO_RANGE
        battery = (self.frame.curve.voltage, self._current)
        return sensor_line(self.t, xl[10:13], accel, xl[:3], xl[3:7], velocity, rng, battery)

    # -- the protocol ---------------------------------------------------------------------------

    def handle(self, data, addr):
        """What to answer (bytes) to one datagram from ``addr``, or None: the rules of the module.

        Parameters
        ----------
        data : bytes
        addr : tuple
            ``(host, port)`` it came from.
        """
        self.stats["received"] += 1
        try:
            frame_rate, frame_count, pwm = parse_servo_packet(data)
        except PacketError as exc:
            self.dropped[exc.reason] = self.dropped.get(exc.reason, 0) + 1
            return None
        if addr != self.peer:
            self.log(f"ArduPilot at {addr[0]}:{addr[1]} ({len(pwm)} channels, {frame_rate} Hz)")
            self.peer = addr
        last = self.frame_count
        if last is not None and frame_count == last:
            self.stats["resent"] += 1
            return self._reply
        if last is not None and frame_count < last:
            self.stats["restarts"] += 1
            self.log(f"ArduPilot restarted (frame {frame_count} after {last}); vehicle back at its start, t = 0")
            self._reset()
        elif last is not None:
            self.stats["skipped_frames"] += frame_count - last - 1
        self._reply = self.step(pwm, frame_rate)
        self.frame_count = frame_count
        self.stats["stepped"] += 1
        return self._reply

    def log(self, text):
        """Pass ``text`` to the ``log`` given; a log that fails (a closed stderr) is counted in
        :attr:`errors` as ``"log"``, and the physics goes on.

        Parameters
        ----------
        text : str
        """
        try:
            self._log(text)
        except Exception:  # noqa: BLE001 - nothing a log does may stop the physics
            self.errors["log"] = self.errors.get("log", 0) + 1

    def _caught(self, exc):
        where = type(exc).__name__
        self.errors[where] = self.errors.get(where, 0) + 1
        self.log(f"internal error handling a datagram (the physics goes on): {exc!r}")

    def serve(self, should_stop, max_wall_s=None):
        """Answer ArduPilot until ``should_stop()`` is true (checked at least every 0.05 s).

        Parameters
        ----------
        should_stop : callable
        max_wall_s : float, optional
            Stop after this long (s).

        Returns
        -------
        dict
            :meth:`summary`.
        """
        start, last = time.monotonic(), -math.inf
        while not should_stop() and (max_wall_s is None or time.monotonic() - start < max_wall_s):
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            try:
                batch = [self.sock.recvfrom(2048)]
            except OSError:
                continue
            if time.monotonic() - last > STALL:         # ArduPilot may have resent meanwhile
                batch += self._queued()
            for i, (data, addr) in enumerate(batch):
                try:
                    out = self.handle(data, addr)
                    if out is not None and not _copy_follows(batch, i):
                        self.sock.sendto(out, addr)
                except Exception as exc:  # noqa: BLE001 - one datagram's error must not stop the physics
                    self._caught(exc)
            last = time.monotonic()
        return self.summary()

    def _queued(self):
        # every datagram waiting in the socket, without blocking
        queued = []
        self.sock.setblocking(False)
        try:
            while True:
                queued.append(self.sock.recvfrom(2048))
        except OSError:                             # BlockingIOError: the queue is empty
            pass
        finally:
            self.sock.setblocking(True)
        return queued

    def summary(self):
        """What the physics received, stepped, answered again and dropped, and the truth: the
        state, the thrust delivered (``thrust_N``; ``pwm_thrust_N`` what healthy thrusters would
        give for the last PWM), the current, the faults and each thruster's health.
        """
        eta_nu = self.eta_nu
        return {**self.stats, "dropped_by_reason": dict(self.dropped), "errors": dict(self.errors),
                "physics_time_s": self.t, "frame_count": self.frame_count,
                "eta": [float(v) for v in eta_nu[:6]], "nu": [float(v) for v in eta_nu[6:]],
                "thrust_N": [float(v) for v in self.u], "pwm_thrust_N": [float(v) for v in self._pwm_thrust],
                **self.water.summary(self.t)}

    def close(self):
        """Close the UDP socket."""
        self.sock.close()


def serve_ardupilot_json(vehicle, bind="127.0.0.1", port=DEFAULT_PORT, eta0=(0.0,) * 6, disturbance=no_disturbance,
                         surface=True, seabed=None, frame=None, current=None, faults=(), out=sys.stdout,
                         err=sys.stderr):
    """Run :class:`JsonPhysics` in this process until SIGINT or SIGTERM.

    Prints ``listening on HOST:PORT`` first, events to ``err``, and a JSON summary (the truth:
    final state and counters) when stopped. Returns 0. The other arguments are
    :class:`JsonPhysics`'s (``bind`` the host, ``port`` its port).

    Parameters
    ----------
    vehicle : Vehicle
    bind : str
    port : int
    eta0 : array_like, shape (6,)
    disturbance : callable
    surface : bool
    seabed : float, optional
    frame : str, optional
    current : tuple, optional
    faults : sequence of dict, optional
    out, err : file
    """
    def log(text):
        print(f"auvtrack serve: {text}", file=err, flush=True)

    physics = JsonPhysics(vehicle, (bind, port), eta0=eta0, disturbance=disturbance, surface=surface,
                          seabed=seabed, frame=frame, current=current, faults=faults, log=log)
    stop = {"flag": False}

    def on_signal(signum, frame_):
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"listening on {bind}:{physics.port} (ArduPilot JSON physics, vehicle {vehicle.name}, "
          f"ArduSub frame {physics.frame.frame}): run sim_vehicle.py -v ArduSub -f {physics.frame.frame} "
          "--model JSON", file=out, flush=True)
    try:
        summary = physics.serve(lambda: stop["flag"])
    finally:
        physics.close()
        for s, h in old.items():
            signal.signal(s, h)
    print("stopped: " + json.dumps(summary), file=out, flush=True)
    return 0
