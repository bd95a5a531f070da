"""A task's vehicles as arrays: the spaces, the step's constants, and each vehicle's reset.

:class:`TaskSimulation` holds ``N`` vehicles of one task (:class:`~auvtrack.envs.tasks.Task`) in
the arrays the compiled step advances (:class:`~auvtrack.envs.kernels.Batch`). A reset of
vehicle ``i`` draws the task's campaign factors (:class:`~auvtrack.experiments.campaign.factors.Factor`)
from a ``numpy.random.Generator`` (a Gymnasium environment's ``np_random``), in the order of
their names, and writes what they give into row ``i``: the plant's model (the true vehicle's,
``Vehicle.with_model_error``), the disturbance's sinusoids, the current, a thruster fault and
the start. The single and the vector environment both run this class, so that vehicle ``i`` of
a vector environment is the single environment with its seed, bit for bit.
"""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..experiments.campaign.factors import Factor
from ..plant import load_vehicle
from ..plant.disturbances import paper_sinusoids
from ..plant.propulsion import _fault_params, parse_faults, thrust_limits
from .kernels import OBS_FIXED, Batch, StepParams, observe_batch, step_vehicles
from .tasks import RewardWeights, task_reference

__all__ = ["TaskSimulation", "ACTIONS", "SUPPORTED_FACTORS", "observation_bounds", "wrench_scale"]

#: The action spaces: thrust per thruster normalised to its limits, or a body wrench.
ACTIONS = ("thrust", "wrench")
#: The campaign quantities a task's draws may vary (the others need a controller's model or sensors).
SUPPORTED_FACTORS = ("model.", "disturbance.", "initial.", "current.", "fault.")
_POSE = ("x", "y", "z", "roll", "pitch", "yaw")
_TWIST = ("u", "v", "w", "p", "q", "r")

#: The envelope: past any of these an episode terminates.
ENVELOPE = {"max_error": 5.0, "max_speed": 5.0, "max_rate": 10.0, "min_depth": 0.0, "max_pitch": math.radians(80.0)}
#: How far ahead the observation's reference samples are (s).
PREVIEW_S = (0.5, 1.0)


def observation_bounds(n_action):
    """``(low, high)`` of the observation (float32 arrays of ``27 + n_action``; the guide's table).

    Parameters
    ----------
    n_action : int
        The action's size.
    """
    high = np.concatenate((np.full(3, 10.0), np.ones(9), np.full(3, 5.0), np.full(3, 10.0), np.full(3, 5.0),
                           np.full(6, 10.0), np.ones(n_action))).astype(np.float32)
    assert high.size == OBS_FIXED + n_action
    return -high, high


def wrench_scale(B_pinv, u_min, u_max):
    """The wrench of a unit action along each axis: the largest the allocation (eq. 80) delivers
    unclipped, ``min_j limit_j / |B_pinv[j, i]|`` (N, N m).

    Parameters
    ----------
    B_pinv : ndarray, shape (n, 6)
    u_min, u_max : ndarray, shape (n,)
        Thrust limits (N).
    """
    scale = np.empty(6)
    for i in range(6):
        col = B_pinv[:, i]
        limit = np.where(col > 0, u_max, -u_min)
        with np.errstate(divide="ignore"):
            scale[i] = np.min(np.where(np.abs(col) > 1e-12, limit / np.abs(col), np.inf))
    return scale


def _factors(task):
    factors = []
    for name, spec in sorted(task.factors.items()):
        if not name.startswith(SUPPORTED_FACTORS):
            raise ValueError(f"task factor {name!r}: an environment varies {', '.join(SUPPORTED_FACTORS)}* "
                             "(the plant, the water, the start, the thrusters)")
        spec = dict(spec)
        factors.append(Factor(name, spec.pop("dist"), spec))
    return tuple(factors)


class TaskSimulation:
    """``n`` vehicles of a task in arrays (module docstring).

    Parameters
    ----------
    task : Task
    n : int
        Vehicles.
    action : {"thrust", "wrench"}, optional
        Thrust per thruster normalised to its limits (``a = 1`` full forward, ``-1`` full
        reverse), or a body wrench, ``tau_c = a * wrench_scale``, allocated by the clipped
        pseudo-inverse (eq. 80).
    reward : RewardWeights, optional
    frame_skip : int, optional
        Plant samples per environment step, the action held.
    """

    def __init__(self, task, n, action="thrust", reward=None, frame_skip=1):
        if action not in ACTIONS:
            raise ValueError(f"action {action!r}: choose one of {ACTIONS}")
        if int(n) < 1:
            raise ValueError(f"n: at least one vehicle (got {n!r})")
        if int(frame_skip) < 1:
            raise ValueError(f"frame_skip: a positive number of samples (got {frame_skip!r})")
        self.task, self.n, self.action = task, int(n), action
        self.reward = reward or RewardWeights()
        self.vehicle = load_vehicle(task.vehicle)
        self.factors = _factors(task)
        self.pose0, self.reference = task_reference(task.reference, task.trajectory)
        v, dt = self.vehicle, float(task.dt)
        u_min, u_max = thrust_limits(v, task.thruster_dynamics)
        thr, T, rate = _fault_params(v, dt, None, task.thruster_dynamics, ())
        self.n_action = 6 if action == "wrench" else v.n_thrusters
        self.obs_low, self.obs_high = observation_bounds(self.n_action)
        steps = int(round(task.duration / (dt * frame_skip)))
        span = steps * frame_skip * dt - self.reward.after_s
        if steps < 1 or span <= 0:
            raise ValueError(f"task duration {task.duration:g} s: longer than the reward's after_s "
                             f"({self.reward.after_s:g} s) and one step")
        w = self.reward
        self.params = StepParams(
            np.ascontiguousarray(v.B), np.ascontiguousarray(v.B_pinv), np.ascontiguousarray(u_min, float),
            np.ascontiguousarray(u_max, float), thr.dead_band, thr.lag_step, thr.rate_step,
            T is not None or rate is not None, bool(v.model.damping_coupled), dt, int(task.substeps),
            int(frame_skip), action == "wrench", wrench_scale(v.B_pinv, u_min, u_max),
            np.array(PREVIEW_S), float(w.w_position), float(w.w_variation), float(w.w_effort),
            bool(w.time_weighted), float(w.after_s), float(span), float(w.terminal_penalty),
            *map(float, ENVELOPE.values()), steps, self.obs_low.astype(float), self.obs_high.astype(float))
        self.batch = self._allocate()
        self.obs = np.zeros((self.n, self.obs_low.size), np.float32)
        self.rewards = np.zeros(self.n)
        self.terminated = np.zeros(self.n, bool)
        self.truncated = np.zeros(self.n, bool)
        self.draws = [{} for _ in range(self.n)]
        self._no_skip = np.zeros(self.n, bool)
        self._pool, self._pool_size = None, 0

    def _allocate(self):
        N, n, m = self.n, self.vehicle.n_thrusters, self.vehicle.model
        rows = {name: np.zeros((N,) + np.shape(getattr(m, name)) if name in m._fields else ())
                for name in ("M", "M_inv", "D_lin", "D_quad", "weight", "buoyancy", "r_G", "r_B", "M_A")}
        return Batch(np.zeros((N, 12)), np.zeros((N, n)), np.zeros(N, np.int64), np.zeros(N, np.int64),
                     np.zeros((N, n)), np.zeros((N, self.n_action)), rows["M"], rows["M_inv"], rows["D_lin"],
                     rows["D_quad"], rows["weight"], rows["buoyancy"], rows["r_G"], rows["r_B"], rows["M_A"],
                     np.zeros((N, 6, 6)), np.zeros((N, 6, 6)), np.zeros((N, 6)), np.zeros((N, 6)), np.zeros((N, 6)),
                     np.zeros((N, 6)), np.zeros((N, 3)), np.zeros((N, 1), np.int64), np.full((N, 1), np.inf),
                     np.zeros((N, 1), np.int64), np.zeros((N, 1)))

    def reset_vehicle(self, i, rng):
        """Draw vehicle ``i``'s episode with ``rng`` and put it at its start (module docstring).

        Parameters
        ----------
        i : int
        rng : numpy.random.Generator

        Returns
        -------
        dict
            The factors' values drawn (the episode's ``info["draw"]``).
        """
        values = {f.name: f.sample(rng) for f in self.factors}
        task, S, v = self.task, self.batch, self.vehicle
        terms = {t: values[f"model.{t}"] for t in v.MODEL_TERMS if f"model.{t}" in values}
        offset = [values.get(f"model.cg_{axis}", 0.0) for axis in "xyz"]
        plant = v.with_model_error(cg_offset=offset, **terms) if terms or any(offset) else v
        m = plant.model
        for name in ("M", "M_inv", "D_lin", "D_quad", "weight", "buoyancy", "r_G", "r_B", "M_A"):
            getattr(S, name)[i] = getattr(m, name)
        S.D_L[i], S.D_Q[i] = m.D_lin_matrix, m.D_quad_matrix
        water = paper_sinusoids(task.disturbance_scale * values.get("disturbance.amplitude", 1.0),
                                values.get("disturbance.frequency", 1.0),
                                math.radians(values.get("disturbance.phase_deg", 0.0)))
        S.bias[i], S.amplitude[i], S.omega[i], S.phase[i] = water
        speed, direction = values.get("current.speed", 0.0), math.radians(values.get("current.direction_deg", 0.0))
        S.v_c[i] = (speed * math.cos(direction), speed * math.sin(direction), 0.0)
        S.fault_at[i] = np.inf
        if any(k.startswith("fault.") for k in values):
            fault = {"thruster": values.get("fault.thruster", 1), "at": values.get("fault.at", 0.0),
                     "kind": values.get("fault.kind", "failed")}
            if fault["kind"] == "weakened":
                fault["gain"] = values.get("fault.gain", 0.5)
            if fault["kind"] == "stuck":
                fault["value"] = values.get("fault.value", 0.0)
            j, at, kind, value = parse_faults([fault], v.n_thrusters)
            S.fault_thruster[i], S.fault_at[i], S.fault_kind[i], S.fault_value[i] = j, at, kind, value
        x = np.zeros(12)
        x[:6] = self.pose0 + np.asarray(task.start, float)
        x[:3] += [values.get(f"initial.{a}", 0.0) for a in _POSE[:3]]
        x[3:6] += np.radians([values.get(f"initial.{a}", 0.0) for a in _POSE[3:]])
        x[6:9] = [values.get(f"initial.{a}", 0.0) for a in _TWIST[:3]]
        x[9:] = np.radians([values.get(f"initial.{a}", 0.0) for a in _TWIST[3:]])
        S.x[i] = x
        S.thrust[i] = 0.0
        S.sample[i] = S.steps[i] = 0
        S.prev_u[i] = 0.0
        S.last_action[i] = 0.0
        self.draws[i] = values
        return values

    def observe(self):
        """Every vehicle's observation at its state into :attr:`obs` (after resets)."""
        observe_batch(self.batch, self.params, self.reference, self.obs)
        return self.obs

    def step(self, actions, skip=None, threads=1):
        """One environment step of every vehicle (those in ``skip`` only observe).

        Parameters
        ----------
        actions : ndarray, shape (n, n_action)
            In [-1, 1] (clipped).
        skip : ndarray of bool, shape (n,), optional
            The vehicles just reset (next-step autoreset); None: none.
        threads : int, optional
            Threads stepping disjoint ranges of the vehicles at once (the kernel runs without
            the GIL); the numbers are the same for any number.
        """
        actions = np.ascontiguousarray(actions, dtype=float)
        if actions.shape != (self.n, self.n_action):
            raise ValueError(f"actions: shape ({self.n}, {self.n_action}) expected (got {actions.shape})")
        if not np.all(np.isfinite(actions)):
            bad = tuple(np.argwhere(~np.isfinite(actions))[0])
            raise ValueError(f"action {bad} is {actions[bad]!r}: actions must be finite numbers in [-1, 1]; a policy "
                             "gave NaN or inf")
        skip = self._no_skip if skip is None else np.ascontiguousarray(skip, dtype=bool)
        args = (actions, skip, self.batch, self.params, self.reference, self.obs, self.rewards, self.terminated,
                self.truncated)
        threads = max(1, min(int(threads), self.n))
        if threads == 1:
            step_vehicles(0, self.n, *args)
        else:
            if self._pool is None or self._pool_size != threads - 1:
                self.close()
                self._pool = ThreadPoolExecutor(threads - 1, thread_name_prefix="auvtrack-envs")
                self._pool_size = threads - 1
            bounds = np.linspace(0, self.n, threads + 1).astype(int)
            others = [self._pool.submit(step_vehicles, lo, hi, *args)
                      for lo, hi in zip(bounds[1:-1], bounds[2:], strict=True)]
            step_vehicles(0, bounds[1], *args)        # the first range in this thread
            for f in others:
                f.result()
        return self.obs, self.rewards, self.terminated, self.truncated

    def close(self):
        """Stop the stepping threads (they start again when needed)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def time(self, i):
        """Vehicle ``i``'s time since its reset (s)."""
        return float(self.batch.sample[i] * self.params.dt)
