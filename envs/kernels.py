"""The environments' compiled step: N vehicles advanced by one environment step in one call.

Each vehicle's sample is the benchmark's: the action becomes thrust commands (normalised per
thruster, or a body wrench through the allocation's clipped pseudo-inverse, eq. 80), the
thrusters (:mod:`auvtrack.plant.propulsion`: dead band, limits, rate limit and lag, faults)
give ``tau``, and the 6-DOF plant (eqs. 27, 29, in a current) advances by RK4. These kernels
call the plant's, the thrusters' and the allocator's own kernels; they only add the batch
around them, the reference, the observation, the cost and the envelope. They live here, not
in ``core``/``plant``/``blocks``, so that editing them does not recompile those.

:func:`step_range` steps a range of vehicles, compiled without the GIL: the single environment
calls it on its one vehicle, the vector environment from a thread per core on disjoint ranges,
so a vehicle's numbers do not depend on which one steps it (one compiled function). It is called
through :func:`step_vehicles`, which compiles it with the plant's right-hand side inlined
(``auvtrack.core.jit.inlining_into_loops``, as the compiled closed loop inlines it): its 8
evaluations per sample (4 RK4 stages, 2 substeps for the BlueROV2) then pay no call with the
model's arrays, the same floats in the same order.
"""

import math
from typing import NamedTuple

import numpy as np

from ..blocks.control.allocation import AllocatorParams, _allocate_clip
from ..blocks.guidance.reference import _helix_at, _line_at
from ..core import jit
from ..plant.disturbances import Sinusoids, sinusoids_output
from ..plant.dynamics import Model
from ..plant.kinematics import _apply_transposed, _attitude, _rotation
from ..plant.plant_block import PlantParams, _plant_update_current
from ..plant.propulsion import FaultyThrusterParams, _faulty_direct_tau, _faulty_state_tau, _faulty_update

__all__ = ["ReferenceParams", "StepParams", "Batch", "observe", "reference_at", "step_range", "step_vehicles",
           "observe_batch",
           "OBS_FIXED", "REFERENCE_KINDS"]

njit = jit.njit
if jit.JIT_ENABLED:
    import numba

    def _nogil_njit(fn):
        # auvtrack.core.jit.njit's compile (cached, stamped with this file and the kernel packages'
        # digest), without the GIL, so that threads run it at once on disjoint vehicles
        setattr(fn, jit._MARK, True)
        return numba.njit(cache=True, error_model="numpy", nogil=True)(fn)
else:
    def _nogil_njit(fn):
        return fn

#: The references a task tracks, by kernel code.
REFERENCE_KINDS = {"station": 0, "line": 1, "helix": 2, "mission": 3}
#: Observation entries before the last action (see :func:`observe`).
OBS_FIXED = 27


class ReferenceParams(NamedTuple):
    """A task's reference: its kind (:data:`REFERENCE_KINDS`) and the constants of each kind."""

    kind: int
    pose: np.ndarray          # (6,) station: the pose held (m, rad)
    line: np.ndarray          # (3, 3) line: start (m), velocity (m/s), attitude (rad)
    helix: np.ndarray         # (5,) helix: radius (m), rate (rad/s), climb (m/s), start depth (m), pitch (rad)
    times: np.ndarray         # (k,) mission: the time each waypoint is reached (s), increasing
    waypoints: np.ndarray     # (k, 6) mission: the poses (m, rad), flown straight at constant speed


class StepParams(NamedTuple):
    """The constants of a task's step, shared by its vehicles."""

    B: np.ndarray             # (6, n) thruster configuration
    B_pinv: np.ndarray        # (n, 6) allocation (eq. 80)
    u_min: np.ndarray         # (n,) thrust limits (N), the thruster model's when it is used
    u_max: np.ndarray
    dead_band: float          # (N)
    lag_step: float           # 1 - exp(-dt/T); 1 without a lag
    rate_step: float          # largest thrust change per sample (N); inf without a rate limit
    stateful: bool            # the thrusters have a state (a lag or a rate limit)
    damping_coupled: bool     # the vehicle's damping matrices have couplings
    dt: float                 # the plant's sample (s)
    substeps: int             # RK4 steps per sample
    frame_skip: int           # samples per environment step
    wrench_mode: bool         # actions are a body wrench (else thrust per thruster)
    wrench_scale: np.ndarray  # (6,) the wrench of a unit action (N, N m)
    preview: np.ndarray       # (2,) how far ahead the observation's reference samples are (s)
    w_position: float         # reward weights (guide: "Reward")
    w_variation: float
    w_effort: float
    time_weighted: bool
    after_s: float
    span_s: float
    terminal_penalty: float
    max_error: float          # the envelope: position error (m), speeds (m/s, rad/s), depth (m), pitch (rad)
    max_speed: float
    max_rate: float
    min_depth: float
    max_pitch: float
    max_steps: int
    obs_low: np.ndarray       # (d,) the observation's bounds
    obs_high: np.ndarray


class Batch(NamedTuple):
    """The vehicles' arrays, one row each (what a reset draws, and the state a step advances)."""

    x: np.ndarray             # (N, 12) [eta, nu]
    thrust: np.ndarray        # (N, n) the thrusters' state (N)
    sample: np.ndarray        # (N,) int: plant samples since the reset
    steps: np.ndarray         # (N,) int: environment steps since the reset
    prev_u: np.ndarray        # (N, n) the last thrust command (N)
    last_action: np.ndarray   # (N, a) the last action
    M: np.ndarray             # (N, 6, 6) the plant's model, per vehicle (Model's fields)
    M_inv: np.ndarray
    D_lin: np.ndarray         # (N, 6)
    D_quad: np.ndarray
    weight: np.ndarray        # (N,)
    buoyancy: np.ndarray
    r_G: np.ndarray           # (N, 3)
    r_B: np.ndarray
    M_A: np.ndarray           # (N, 6, 6)
    D_L: np.ndarray
    D_Q: np.ndarray
    bias: np.ndarray          # (N, 6) the disturbance's sinusoids
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    v_c: np.ndarray           # (N, 3) the current (NED, m/s)
    fault_thruster: np.ndarray  # (N, 1) int, 0-based
    fault_at: np.ndarray      # (N, 1) onset (s); inf: no fault
    fault_kind: np.ndarray    # (N, 1) int
    fault_value: np.ndarray   # (N, 1)


@njit
def reference_at(rp, t, out):
    """``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` of the task's reference at ``t`` (s) into ``out`` (3, 6)."""
    if rp.kind == 1:
        out[:] = _line_at(t, rp.line[0], rp.line[1], rp.line[2])
    elif rp.kind == 2:
        h = rp.helix
        out[:] = _helix_at(t, h[0], h[1], h[2], h[3], h[4])
    elif rp.kind == 3:
        out[:] = 0.0
        T, W = rp.times, rp.waypoints
        k = T.size
        if t <= T[0]:
            out[0] = W[0]
        elif t >= T[k - 1]:
            out[0] = W[k - 1]
        else:
            j = 0
            while T[j + 1] < t:
                j += 1
            s = (t - T[j]) / (T[j + 1] - T[j])
            for i in range(6):
                out[0, i] = W[j, i] + s * (W[j + 1, i] - W[j, i])
                out[1, i] = (W[j + 1, i] - W[j, i]) / (T[j + 1] - T[j])
    else:
        out[:] = 0.0
        out[0] = rp.pose
    return out


@njit
def observe(eta, nu, r, last_action, preview, low, high, out):
    """The observation (float32) of a vehicle at ``[eta, nu]`` tracking ``r`` (3, 6), into ``out``.

    Layout (the guide's table): ``0:3`` the position error ``R^T (p_d - p)`` in the body frame
    (m); ``3:6``, ``6:9`` the sines and cosines of the Euler-angle errors ``Theta_d - Theta``;
    ``9:12`` the down axis in the body frame, ``R^T e_z`` (roll and pitch, continuous);
    ``12:18`` ``nu`` (m/s, rad/s); ``18:21`` the reference's velocity in the body frame,
    ``R^T p_d_dot`` (m/s); ``21:24``, ``24:27`` the position errors to the reference ``preview``
    seconds ahead, ``p_d + s p_d_dot + s^2/2 p_d_ddot`` (m, body frame: the reference's next
    samples from its derivatives, exact on a line); then the last action. Each entry is
    clipped to ``[low, high]``.
    """
    att = _attitude(eta[3], eta[4], eta[5])
    R = _rotation(att)
    v = np.empty(3)
    w = np.empty(3)
    obs = np.empty(out.size)
    for i in range(3):
        v[i] = r[0, i] - eta[i]
    _apply_transposed(R, v, w)
    obs[0:3] = w
    for i in range(3):
        e = r[0, 3 + i] - eta[3 + i]
        obs[3 + i] = math.sin(e)
        obs[6 + i] = math.cos(e)
        v[i] = 1.0 if i == 2 else 0.0
    _apply_transposed(R, v, w)
    obs[9:12] = w
    obs[12:18] = nu
    _apply_transposed(R, r[1, :3], w)
    obs[18:21] = w
    for k in range(2):
        s = preview[k]
        for i in range(3):
            v[i] = r[0, i] + s * r[1, i] + 0.5 * s * s * r[2, i] - eta[i]
        _apply_transposed(R, v, w)
        obs[21 + 3 * k:24 + 3 * k] = w
    obs[OBS_FIXED:] = last_action
    for i in range(out.size):
        out[i] = np.float32(min(max(obs[i], low[i]), high[i]))
    return out


@njit
def _commands(a, p, out):
    # the thrust commands (N) of an action in [-1, 1]: per thruster, or a wrench allocated (80)
    if p.wrench_mode:
        tau_c = np.empty(6)
        for i in range(6):
            tau_c[i] = a[i] * p.wrench_scale[i]
        out[:] = _allocate_clip(0.0, out, tau_c, AllocatorParams(p.B_pinv, p.u_min, p.u_max))
    else:
        for j in range(out.size):
            out[j] = a[j] * p.u_max[j] if a[j] >= 0.0 else -a[j] * p.u_min[j]
    return out


@njit
def _outside(x, r, p):
    # terminated: not finite, or outside the envelope
    for i in range(12):
        if not math.isfinite(x[i]):
            return True
    e = 0.0
    for i in range(3):
        e += (r[0, i] - x[i]) ** 2
    speed = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2)
    rate = math.sqrt(x[9] ** 2 + x[10] ** 2 + x[11] ** 2)
    return (math.sqrt(e) > p.max_error or speed > p.max_speed or rate > p.max_rate or x[2] < p.min_depth
            or abs(x[4]) > p.max_pitch)


@njit
def _advance(i, actions, S, p, rp, obs, reward, terminated, truncated):
    # one environment step of vehicle i: frame_skip plant samples under the action, the cost of each
    n = p.u_min.size
    a = np.empty(actions.shape[1])
    for j in range(a.size):
        a[j] = min(max(actions[i, j], -1.0), 1.0)
    u = _commands(a, p, np.empty(n))
    model = Model(S.M[i], S.M_inv[i], S.D_lin[i], S.D_quad[i], S.weight[i], S.buoyancy[i], S.r_G[i], S.r_B[i],
                  S.M_A[i], S.D_L[i], S.D_Q[i], p.damping_coupled)
    plant = PlantParams(model, p.dt, p.substeps)
    thr = FaultyThrusterParams(p.B, p.u_min, p.u_max, p.dead_band, p.lag_step, p.rate_step, S.fault_thruster[i],
                               S.fault_at[i], S.fault_kind[i], S.fault_value[i])
    water = Sinusoids(S.bias[i], S.amplitude[i], S.omega[i], S.phase[i])
    inputs = np.empty(15)
    r = np.empty((3, 6))
    empty = np.empty(0)
    cost = 0.0
    ended = False
    for _ in range(p.frame_skip):
        k = S.sample[i]
        t = k * p.dt
        if p.stateful:
            tau = _faulty_state_tau(t, S.thrust[i], u, thr)
            S.thrust[i] = _faulty_update(t, S.thrust[i], u, thr)
        else:
            tau = _faulty_direct_tau(t, S.thrust[i], u, thr)
        inputs[:6] = tau
        inputs[6:12] = sinusoids_output(t, empty, empty, water)
        inputs[12:] = S.v_c[i]
        S.x[i] = _plant_update_current(t, S.x[i], inputs, plant)
        t1 = (k + 1) * p.dt
        reference_at(rp, t1, r)
        e = math.sqrt((r[0, 0] - S.x[i, 0]) ** 2 + (r[0, 1] - S.x[i, 1]) ** 2 + (r[0, 2] - S.x[i, 2]) ** 2)
        if t1 >= p.after_s - 1e-9:
            cost += p.w_position * (t1 if p.time_weighted else 1.0) * e * p.dt
        variation = 0.0
        effort = 0.0
        for j in range(n):
            variation += abs(u[j] - S.prev_u[i, j])
            effort += u[j] * u[j]
            S.prev_u[i, j] = u[j]
        if k > 0 and t >= p.after_s - 1e-9:
            cost += p.w_variation * variation / p.span_s
        cost += p.w_effort * effort * p.dt
        S.sample[i] = k + 1
        if _outside(S.x[i], r, p):
            ended = True
            cost += p.terminal_penalty
            break
    S.steps[i] += 1
    S.last_action[i] = a
    reward[i] = -cost
    terminated[i] = ended
    truncated[i] = (not ended) and S.steps[i] >= p.max_steps
    finite = True
    for v in S.x[i]:                     # every component: a NaN would pass the clip of the bounds
        finite = finite and math.isfinite(v)
    if finite:
        observe(S.x[i, :6], S.x[i, 6:], r, a, p.preview, p.obs_low, p.obs_high, obs[i])
    else:
        obs[i] = 0.0


@njit
def _observe_one(i, S, p, rp, obs):
    r = np.empty((3, 6))
    reference_at(rp, S.sample[i] * p.dt, r)
    observe(S.x[i, :6], S.x[i, 6:], r, S.last_action[i], p.preview, p.obs_low, p.obs_high, obs[i])


@njit
def _step_one(i, actions, skip, S, p, rp, obs, reward, terminated, truncated):
    # a vehicle just reset (Gymnasium's next-step autoreset) only observes: reward 0, neither flag
    if skip[i]:
        _observe_one(i, S, p, rp, obs)
        reward[i] = 0.0
        terminated[i] = False
        truncated[i] = False
    else:
        _advance(i, actions, S, p, rp, obs, reward, terminated, truncated)


@_nogil_njit
def step_range(lo, hi, actions, skip, S, p, rp, obs, reward, terminated, truncated):
    """One environment step of vehicles ``lo`` to ``hi - 1``; those in ``skip`` (just reset,
    Gymnasium's next-step autoreset) get their observation, reward 0 and neither flag.

    Compiled without the GIL: threads step disjoint ranges of one batch at once.
    """
    for i in range(lo, hi):
        _step_one(i, actions, skip, S, p, rp, obs, reward, terminated, truncated)


def step_vehicles(lo, hi, actions, skip, S, p, rp, obs, reward, terminated, truncated):
    """:func:`step_range`, compiled (at its first call) with the model's right-hand side inlined.

    Parameters
    ----------
    lo, hi : int
        The vehicles stepped: ``lo`` to ``hi - 1``.
    actions, skip, S, p, rp, obs, reward, terminated, truncated
        As :func:`step_range`'s: the actions (n, a), the vehicles just reset (n,), the
        :class:`Batch`, the :class:`StepParams`, the :class:`ReferenceParams`, and the arrays the
        step writes (observations, rewards, flags).
    """
    with jit.inlining_into_loops():      # thread-local: each thread that may compile it asks
        step_range(lo, hi, actions, skip, S, p, rp, obs, reward, terminated, truncated)


@njit
def observe_batch(S, p, rp, obs):
    """The observation of every vehicle at its state (after a reset)."""
    for i in range(obs.shape[0]):
        _observe_one(i, S, p, rp, obs)
