"""Thrusters as a block: saturation, optional first-order lag, and ``tau = B u`` (eq. 79).

Beyond the paper: the measured behaviour of a vehicle's thrusters (its file's
``[thruster_model]``: asymmetric forward and reverse limits, a dead band, a rate limit, a lag),
and faults, as data, each from a time on (:data:`FAULT_KINDS`). Thrusters are numbered from 1 in
the vehicle file's order (T1, T2, ...), in faults as in the file. Each sample the command ``u``
goes through

    dead band -> limits -> rate limit and lag (the thruster's state) -> fault -> tau = B f

and :func:`thruster_health`, a monitor of the same schedule, tells the diagram each
thruster's ``health``: the factor a fault leaves of its thrust (1 healthy, ``gain`` weakened, 0
failed or stuck, -1 reversed), for a fault-aware allocator, if the diagram wires it there. (A
block of its own: as an output of the thrusters, which feed through from ``u``, it would close
an algebraic loop allocator -> thrusters -> allocator.)
"""

from typing import NamedTuple

import numpy as np

from ..core.block import Block, BlockKernel
from ..core.jit import mat_vec, njit
from ..core.signals import check_finite, signal_labels

__all__ = ["thrusters", "clip_thrust", "thrust_wrench", "ThrusterParams", "FaultyThrusterParams", "FAULT_KINDS",
           "parse_faults", "thruster_health", "thrust_limits"]

#: Fault kinds, their code in the kernel, and the health each leaves.
FAULT_KINDS = {"failed": 0, "weakened": 1, "stuck": 2, "reversed": 3}


class ThrusterParams(NamedTuple):
    """The sampled thrusters' kernel constants."""

    B: np.ndarray          # thruster configuration matrix, 6 x n
    u_min: np.ndarray      # thrust limits (N)
    u_max: np.ndarray
    lag_step: float        # exact ZOH factor of the lag over one sample, 1 - exp(-dt / T); 0 without a lag


@njit
def clip_thrust(u, u_min, u_max, out=None):
    """Each thruster's command clipped to its limits: ``min(max(u, u_min), u_max)`` (N)."""
    if out is None:
        out = np.empty(u.size)
    for j in range(u.size):
        out[j] = min(max(u[j], u_min[j]), u_max[j])
    return out


@njit
def thrust_wrench(B, u, u_min, u_max, out=None):
    """``tau = B sat(u)`` (eq. 79): the generalised force of clipped thrust commands (N, N m)."""
    if out is None:
        out = np.empty(B.shape[0])
    out[:] = 0.0
    for j in range(u.size):                 # column by column: no array for sat(u)
        f = min(max(u[j], u_min[j]), u_max[j])
        for i in range(B.shape[0]):
            out[i] += B[i, j] * f
    return out


class FaultyThrusterParams(NamedTuple):
    """The kernel constants of thrusters with measured dynamics or faults."""

    B: np.ndarray              # 6 x n
    u_min: np.ndarray          # limits (N)
    u_max: np.ndarray
    dead_band: float           # |u| below this gives no thrust (N)
    lag_step: float            # 1 - exp(-dt / T); 1 without a lag
    rate_step: float           # largest change of thrust per sample (N); inf without a rate limit
    fault_thruster: np.ndarray  # (k,) int, 0-based
    fault_at: np.ndarray       # (k,) onset (s)
    fault_kind: np.ndarray     # (k,) int, FAULT_KINDS
    fault_value: np.ndarray    # (k,) gain (weakened) or thrust (stuck, N)


def parse_faults(faults, n):
    """A fault schedule as data -> arrays ``(thruster, at, kind, value)``; ``ValueError`` naming
    the entry if one is malformed.

    Parameters
    ----------
    faults : sequence of dict
        ``{"thruster": j, "at": t, "kind": k, ...}``: ``j`` in 1..n as in the vehicle file, ``t``
        the onset (s), ``k`` a key of :data:`FAULT_KINDS`; ``"gain"`` in [0, 1] for weakened,
        ``"value"`` (N) for stuck.
    n : int
        Thrusters.
    """
    rows = []
    for i, f in enumerate(faults):
        where = f"faults[{i}]"
        if not isinstance(f, dict):
            raise ValueError(f"{where}: give a dict like {{'thruster': 3, 'at': 30.0, 'kind': 'failed'}} (got {f!r})")
        unknown = set(f) - {"thruster", "at", "kind", "gain", "value"}
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; valid are thruster, at, kind, gain, value")
        j, at, kind = f.get("thruster"), f.get("at", 0.0), f.get("kind")
        if not isinstance(j, (int, np.integer)) or not 1 <= j <= n:
            raise ValueError(f"{where}.thruster: a thruster number 1..{n}, as in the vehicle file (got {j!r})")
        if kind not in FAULT_KINDS:
            raise ValueError(f"{where}.kind: one of {sorted(FAULT_KINDS)} (got {kind!r})")
        if not (isinstance(at, (int, float)) and np.isfinite(at) and at >= 0):
            raise ValueError(f"{where}.at: the onset time, a finite number of seconds >= 0 (got {at!r})")
        value = 0.0
        if kind == "weakened":
            value = f.get("gain")
            if not (isinstance(value, (int, float)) and 0 <= value <= 1):
                raise ValueError(f"{where}.gain: the share of thrust left, 0..1 (got {value!r})")
        elif kind == "stuck":
            value = f.get("value")
            if not (isinstance(value, (int, float)) and np.isfinite(value)):
                raise ValueError(f"{where}.value: the thrust it is stuck at (N) (got {value!r})")
        rows.append((j - 1, float(at), FAULT_KINDS[kind], float(value)))
    return (np.array([r[0] for r in rows], dtype=np.int64), np.array([r[1] for r in rows], dtype=float),
            np.array([r[2] for r in rows], dtype=np.int64), np.array([r[3] for r in rows], dtype=float))


@njit
def _faulted(t, f, p, out):
    # the delivered thrust after the faults that have begun by t; later entries win
    out[:] = f
    for k in range(p.fault_at.size):
        if t >= p.fault_at[k]:
            j, kind = p.fault_thruster[k], p.fault_kind[k]
            if kind == 0:
                out[j] = 0.0
            elif kind == 1:
                out[j] = p.fault_value[k] * f[j]
            elif kind == 2:
                out[j] = p.fault_value[k]
            else:
                out[j] = -f[j]
    return out


@njit
def _health(t, p, n):
    h = np.ones(n)
    for k in range(p.fault_at.size):
        if t >= p.fault_at[k]:
            j, kind = p.fault_thruster[k], p.fault_kind[k]
            h[j] = 0.0 if kind in (0, 2) else (p.fault_value[k] if kind == 1 else -1.0)
    return h


@njit
def _commanded(u, p):
    # dead band, then limits
    out = np.empty(u.size)
    for j in range(u.size):
        v = 0.0 if abs(u[j]) < p.dead_band else u[j]
        out[j] = min(max(v, p.u_min[j]), p.u_max[j])
    return out


@njit
def _faulty_tau(t, f, p):
    return mat_vec(p.B, _faulted(t, f, p, np.empty(f.size)))


@njit
def _faulty_direct_tau(t, x, u, p):
    return _faulty_tau(t, _commanded(u, p), p)


@njit
def _faulty_state_tau(t, x, u, p):
    return _faulty_tau(t, x, p)


@njit
def _faulty_update(t, x, u, p):
    target = _commanded(u, p)
    out = np.empty(x.size)
    for j in range(x.size):
        step = p.lag_step * (target[j] - x[j])
        out[j] = x[j] + min(max(step, -p.rate_step), p.rate_step)
    return out


@njit
def _direct_output(t, x, u, p):
    return thrust_wrench(p.B, u, p.u_min, p.u_max)


@njit
def _lag_output(t, x, u, p):
    return mat_vec(p.B, x)                                        # tau = B f


@njit
def _lag_update(t, x, u, p):
    return x + p.lag_step * (clip_thrust(u, p.u_min, p.u_max) - x)      # exact ZOH step of the lag


def thrusters(vehicle, dt=0, time_constant=None, name="thrusters", dynamics=False, faults=()):
    """The vehicle's thrusters: thrust commands in, generalised force out.

    ``tau = B sat(u)`` (eq. 79, with each thruster clipped to ``[u_min, u_max]``); with a
    ``time_constant`` the delivered thrust ``f`` lags the command,
    ``f_dot = (sat(u) - f) / time_constant``, and ``tau = B f``.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float, optional
        0 for a continuous block, else the sample time (s). The sampled lag is the exact
        discretisation of the first-order lag under zero-order hold.
    time_constant : float, optional
        Thruster time constant (s). None: no lag, no states (pure feedthrough).
    name : str, optional
    dynamics : bool, optional
        Use the vehicle file's ``[thruster_model]``: its limits instead of ``u_min``/``u_max``,
        its dead band, rate limit and lag (each only if given; ``time_constant`` overrides the
        file's). Sampled blocks only.
    faults : sequence of dict, optional
        Faults as data (``parse_faults``), e.g.
        ``[{"thruster": 3, "at": 30.0, "kind": "failed"}]``. Sampled blocks only.

    Returns
    -------
    Block
        Input ``u[0..n-1]`` (N); output ``tau[0..5]`` (N, N m); with a lag or
        a rate limit, states ``thrust[0..n-1]`` (N, before faults) and no feedthrough, else no
        states and feedthrough. Its ``parameters``: ``vehicle``, ``time_constant``, ``faults``,
        ``dynamics``.
    """
    if dynamics or faults:
        return _measured_thrusters(vehicle, dt, time_constant, name, dynamics, faults)
    n = vehicle.n_thrusters
    inputs, outputs = signal_labels("u", n), signal_labels("tau", 6)
    parameters = {"vehicle": vehicle, "time_constant": time_constant}

    if time_constant is None:
        params = ThrusterParams(vehicle.B, vehicle.u_min, vehicle.u_max, 0.0)

        def output(t, x, u, _):
            check_finite(name, "input u", u)
            return _direct_output(t, x, u, params)
        return Block(None, output, inputs=inputs, outputs=outputs, dt=dt, name=name, direct_feedthrough=True,
                     kernel=BlockKernel(_direct_output, None, params) if dt else None, parameters=parameters)

    T = float(time_constant)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {time_constant!r})")
    # sampled: the exact discretisation of the lag under zero-order hold, f += a (sat(u) - f)
    params = ThrusterParams(vehicle.B, vehicle.u_min, vehicle.u_max, 1.0 - np.exp(-dt / T) if dt else 0.0)
    if dt == 0:
        def update(t, x, u, _):
            check_finite(name, "input u", u)
            return (clip_thrust(u, params.u_min, params.u_max) - x) / T
    else:
        def update(t, x, u, _):
            check_finite(name, "input u", u)
            return _lag_update(t, x, u, params)

    def output(t, x, u, _):
        return _lag_output(t, x, u, params)

    return Block(update, output, inputs=inputs, outputs=outputs, states=signal_labels("thrust", n), dt=dt,
                 name=name, direct_feedthrough=False,
                 kernel=BlockKernel(_lag_output, _lag_update, params) if dt else None, parameters=parameters)


def thrust_limits(vehicle, dynamics=False):
    """``(u_min, u_max)`` (N, arrays): the vehicle's, or with ``dynamics`` its file's
    ``[thruster_model]`` limits where it gives them, as the thrusters and the allocator apply them.
    """
    n = vehicle.n_thrusters
    model = vehicle.thruster_model if dynamics else {}
    u_min = np.full(n, model["u_min"]) if "u_min" in model else np.asarray(vehicle.u_min, float)
    u_max = np.full(n, model["u_max"]) if "u_max" in model else np.asarray(vehicle.u_max, float)
    return u_min, u_max


def _fault_params(vehicle, dt, time_constant, dynamics, faults):
    n = vehicle.n_thrusters
    model = vehicle.thruster_model if dynamics else {}
    u_min, u_max = thrust_limits(vehicle, dynamics)
    T = time_constant if time_constant is not None else model.get("time_constant")
    if T is not None and not (np.isfinite(T) and T > 0):
        raise ValueError(f"time_constant must be a positive number of seconds (got {T!r})")
    rate = model.get("rate_limit")
    params = FaultyThrusterParams(vehicle.B, np.asarray(u_min, float), np.asarray(u_max, float),
                                  float(model.get("dead_band", 0.0)), 1.0 - np.exp(-dt / T) if T else 1.0,
                                  rate * dt if rate else np.inf, *parse_faults(faults, n))
    return params, T, rate


def _measured_thrusters(vehicle, dt, time_constant, name, dynamics, faults):
    # thrusters(..., dynamics=True and/or faults=...): the FaultyThrusterParams kernels
    if not dt:
        raise ValueError("thruster dynamics and faults need a sampled block (dt > 0)")
    n = vehicle.n_thrusters
    params, T, rate = _fault_params(vehicle, dt, time_constant, dynamics, faults)
    stateful = T is not None or rate is not None
    parameters = {"vehicle": vehicle, "time_constant": T, "faults": tuple(faults), "dynamics": dynamics}
    output_kernel = _faulty_state_tau if stateful else _faulty_direct_tau
    empty = np.zeros(0)

    def output(t, x, u, _):
        u = np.asarray(u, dtype=float)
        if not stateful:
            check_finite(name, "input u", u)
            x = empty
        return output_kernel(t, np.asarray(x, dtype=float), u, params)

    if not stateful:
        return Block(None, output, inputs=signal_labels("u", n), outputs=signal_labels("tau", 6), dt=dt, name=name,
                     direct_feedthrough=True, kernel=BlockKernel(_faulty_direct_tau, None, params),
                     parameters=parameters)

    def update(t, x, u, _):
        check_finite(name, "input u", u)
        return _faulty_update(t, x, u, params)

    return Block(update, output, inputs=signal_labels("u", n), outputs=signal_labels("tau", 6),
                 states=signal_labels("thrust", n), dt=dt, name=name, direct_feedthrough=False,
                 kernel=BlockKernel(_faulty_state_tau, _faulty_update, params), parameters=parameters)


@njit
def _health_output(t, x, u, p):
    return _health(t, p, p.B.shape[1])


def thruster_health(vehicle, dt, faults=(), name="thruster_health"):
    """The thrusters' fault monitor: each thruster's health from the fault schedule.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float
        Sample time (s).
    faults : sequence of dict
        The schedule given to :func:`thrusters` (``parse_faults``).
    name : str, optional

    Returns
    -------
    Block
        No inputs; output ``health[0..n-1]``: 1 healthy, the gain of a weakened thruster, 0
        failed or stuck, -1 reversed. A kernel for the compiled loop.
    """
    if not dt:
        raise ValueError("the thruster health monitor needs a sampled block (dt > 0)")
    params, _, _ = _fault_params(vehicle, dt, None, False, faults)

    empty = np.zeros(0)

    def output(t, x, u, _):
        return _health_output(t, empty, empty, params)

    return Block(None, output, inputs=0, outputs=signal_labels("health", vehicle.n_thrusters), dt=dt, name=name,
                 direct_feedthrough=False, kernel=BlockKernel(_health_output, None, params),
                 parameters={"vehicle": vehicle, "faults": tuple(faults)})
