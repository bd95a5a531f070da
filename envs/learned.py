"""The learned policies shipped with auvtrack, as controllers of the registry.

A policy file (``auvtrack/envs/policies/*.toml``) holds a :class:`~auvtrack.envs.LinearPolicy`
trained on one task of :data:`~auvtrack.envs.TASKS` with ``action="wrench"``, with its
provenance: the task, the learner and its budget and seed, and its held-out return. Each is a
:class:`~auvtrack.blocks.control.descriptor.Controller` without a gain space (it is flown as it
was trained, never tuned), whose factory builds :func:`~auvtrack.envs.policy_controller`'s block,
with the signals of every controller, so that ``closed_loop``, campaigns, ``sitl``, the benchmark
and the onboard autopilot fly it by its name (``auvtrack.blocks.control.registry.LEARNED``).

:data:`STATION_BLUEROV2` (``learned_station_bluerov2``) is the tutorial's policy
(docs/tutorials/learn_station_keeping.py) at its full budget: the BlueROV2 Heavy's station
keeping in currents (``auvtrack/BlueROV2Heavy-StationKeeping-v0``), trained by augmented random
search; the benchmark flies it on ``station_bluerov2_current``. ``python -m auvtrack.envs.learned``
trains it again and rewrites its file (the same numbers: the training is seeded).
"""

import time
import tomllib
from pathlib import Path

import numpy as np

from ..blocks.control.descriptor import Controller
from ..experiments.campaign.spec import _toml_value
from ..plant import load_vehicle
from . import ENV_IDS
from .policy import LinearPolicy, policy_controller
from .search import evaluate, random_search
from .tasks import TASKS
from .vector import AuvTrackVectorEnv

__all__ = ["POLICIES", "STATION_FILE", "STATION_TRAINING", "HELD_OUT_SEEDS", "read_policy", "write_policy",
           "learned_controller", "train_policy", "STATION_BLUEROV2"]

#: The folder of the shipped policy files.
POLICIES = Path(__file__).resolve().parent / "policies"
#: The BlueROV2 Heavy station keeper's file.
STATION_FILE = POLICIES / "bluerov2_heavy_station.toml"
#: The BlueROV2 Heavy station keeper's training: the tutorial's task and learner at its full budget.
STATION_TRAINING = {"vehicle": "bluerov2_heavy", "task": "StationKeeping", "iterations": 40, "directions": 8,
                    "top": 4, "step": 0.01, "noise": 0.01, "seed": 0}
#: The draws a policy's held-out return is measured on (seeds the training never draws: it
#: draws below 2**31 from its own generator, these are the tutorial's).
HELD_OUT_SEEDS = tuple(range(10_000, 10_016))
_ARRAYS = ("W", "b", "mean", "std")


def write_policy(path, policy, provenance, vehicle, dt, thruster_dynamics):
    """Write a wrench policy and its provenance to a TOML file (floats written exactly).

    Parameters
    ----------
    path : str or Path
    policy : LinearPolicy
        Trained with ``action="wrench"``.
    provenance : dict
        Plain values (numbers, strings, lists): how it was made.
    vehicle : str
        The shipped vehicle it was trained on.
    dt : float
        The task's sample time (s), at which it acts.
    thruster_dynamics : bool
        The task's thruster model (its limits set the wrench of a unit action).
    """
    lines = ["# A linear policy of auvtrack.envs: a = clip(W (obs - mean) / std + b, -1, 1), the observation of",
             "# docs/guide/learning.md, a body wrench a * wrench_scale (auvtrack.envs.learned reads it).", "",
             "[provenance]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in provenance.items()]
    lines += ["", "[policy]", f"vehicle = {_toml_value(vehicle)}", f"dt = {_toml_value(float(dt))}",
              f"thruster_dynamics = {_toml_value(bool(thruster_dynamics))}"]
    for name in _ARRAYS:
        a = np.asarray(getattr(policy, name), float)
        if a.ndim == 2:                      # a matrix: a row a line
            lines += [f"{name} = ["] + [f"    {_toml_value(row)}," for row in a.tolist()] + ["]"]
        else:
            lines.append(f"{name} = {_toml_value(a.tolist())}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_policy(path):
    """A policy file's policy, what it flies and its provenance.

    Parameters
    ----------
    path : str or Path
        A file :func:`write_policy` wrote.

    Returns
    -------
    policy : LinearPolicy
    flies : dict
        ``vehicle``, ``dt`` (s), ``thruster_dynamics``.
    provenance : dict

    Raises
    ------
    ValueError
        Naming the file and the field: unreadable, a field missing, arrays of the wrong shape or
        not finite, a standard deviation that is not positive.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        table = data["policy"]
        arrays = {name: np.asarray(table[name], float) for name in _ARRAYS}
        flies = {"vehicle": str(table["vehicle"]), "dt": float(table["dt"]),
                 "thruster_dynamics": bool(table["thruster_dynamics"])}
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a policy file of auvtrack.envs ({type(exc).__name__}: {exc}); write one with "
                         f"auvtrack.envs.learned.write_policy") from None
    n_action, n_obs = arrays["W"].shape if arrays["W"].ndim == 2 else (0, 0)
    shapes = {"W": (n_action, n_obs), "b": (n_action,), "mean": (n_obs,), "std": (n_obs,)}
    for name, a in arrays.items():
        if a.shape != shapes[name] or a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: field 'policy.{name}': finite numbers of shape {shapes[name]} (got shape "
                             f"{a.shape})")
    if not np.all(arrays["std"] > 0) or not flies["dt"] > 0:
        raise ValueError(f"{path}: field 'policy.std' must be > 0 and 'policy.dt' > 0")
    return LinearPolicy(**arrays), flies, dict(data.get("provenance", {}))


def learned_controller(name, path):
    """A policy file as a controller of the registry: no gain space, flown as trained.

    Its factory, ``factory(vehicle_nominal, gains=None, dt=0, name="controller")``, builds
    :func:`~auvtrack.envs.policy_controller`'s block (inputs ``eta, nu, eta_d, eta_d_dot,
    eta_d_ddot``, output ``tau_c``) with the thrust limits of the vehicle it was trained on. It
    refuses gains (there are none to give), a sample time other than the policy's (it acts once
    a sample) and a vehicle with another thruster layout; the nominal model itself is not used (the
    policy has none).

    Parameters
    ----------
    name : str
        Its name in the registry.
    path : str or Path
        Its policy file, read when the first block is built.

    Returns
    -------
    Controller
    """
    cache = {}

    def factory(vehicle_nominal, gains=None, dt=0, name="controller"):
        if "policy" not in cache:
            cache["policy"] = read_policy(path)
        policy, flies, _ = cache["policy"]
        where = f"controller {controller.name}"
        if gains is not None:
            raise ValueError(f"{where}: a learned policy has no gains (got {type(gains).__name__}); it flies as "
                             f"trained")
        if not dt or abs(float(dt) - flies["dt"]) > 1e-12:
            raise ValueError(f"{where}: the policy acts every {flies['dt']:g} s, as trained; fly it with dt = "
                             f"{flies['dt']:g} (got {dt!r})")
        trained = load_vehicle(flies["vehicle"])
        B = getattr(vehicle_nominal, "B", None)
        if B is None or np.shape(B) != np.shape(trained.B) or not np.allclose(B, trained.B, rtol=0, atol=1e-9):
            raise ValueError(f"{where}: trained on the {flies['vehicle']} (its thruster layout); it cannot fly "
                             f"{getattr(vehicle_nominal, 'name', vehicle_nominal)!r}")
        return policy_controller(policy, trained, flies["dt"], thruster_dynamics=flies["thruster_dynamics"],
                                 name=name)

    controller = Controller(name, factory, summary=f"a learned policy ({Path(path).name}), flown as trained")
    return controller


def train_policy(vehicle="bluerov2_heavy", task="StationKeeping", progress=None, **search):
    """Train a wrench policy by :func:`~auvtrack.envs.random_search` and measure it on held-out draws.

    Parameters
    ----------
    vehicle, task : str
        A key of :data:`~auvtrack.envs.TASKS`.
    progress : callable, optional
        As :func:`~auvtrack.envs.random_search`'s.
    **search
        :func:`~auvtrack.envs.random_search`'s budget: ``iterations``, ``directions``, ``top``,
        ``step``, ``noise``, ``seed``.

    Returns
    -------
    policy : LinearPolicy
    provenance : dict
        The task, the learner's settings, the training's wall time (s) and the median return
        on :data:`HELD_OUT_SEEDS` of the policy and of commanding nothing.
    """
    start = time.perf_counter()
    policy, history = random_search(vehicle=vehicle, task=task, action="wrench", progress=progress, **search)
    wall = time.perf_counter() - start
    held_out = AuvTrackVectorEnv(len(HELD_OUT_SEEDS), vehicle=vehicle, task=task, action="wrench")
    zero = LinearPolicy.zeros(*policy.W.shape)
    provenance = {"task": ENV_IDS[vehicle, task], "action": "wrench",
                  "learner": "auvtrack.envs.random_search (augmented random search, V2-t)", **search,
                  "train_s": round(wall, 1), "last_iteration_mean_return": history[-1],
                  "held_out_seeds": list(HELD_OUT_SEEDS),
                  "held_out_median_return": float(np.median(evaluate(policy, held_out, HELD_OUT_SEEDS))),
                  "zero_policy_median_return": float(np.median(evaluate(zero, held_out, HELD_OUT_SEEDS)))}
    return policy, provenance


#: The BlueROV2 Heavy's station keeping in currents, learned (module docstring).
STATION_BLUEROV2 = learned_controller("learned_station_bluerov2", STATION_FILE)


def main():
    """Train :data:`STATION_BLUEROV2`'s policy again (:data:`STATION_TRAINING`) and rewrite its file."""
    settings = dict(STATION_TRAINING)
    vehicle, task = settings.pop("vehicle"), settings.pop("task")

    def progress(it, mean_return, seconds):
        print(f"iteration {it:3d}: mean return {mean_return:10.1f}   ({seconds:.0f} s)", flush=True)

    policy, provenance = train_policy(vehicle, task, progress=progress, **settings)
    spec, path = TASKS[vehicle, task], STATION_FILE
    write_policy(path, policy, provenance, vehicle, spec.dt, spec.thruster_dynamics)
    print(f"wrote {path}: held-out median return {provenance['held_out_median_return']:.1f} "
          f"(commanding nothing {provenance['zero_policy_median_return']:.1f})")


if __name__ == "__main__":
    main()
