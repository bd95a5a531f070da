"""Flying a controller at a point of its gain space over a campaign's draws, and scoring each run.

A :class:`TunableCase` is a campaign case (:class:`~auvtrack.experiments.campaign.cases.Case`:
one scenario and one controller, its compiled loop loaded once per process) whose gains are a
point of the controller's gain space (its descriptor's, :func:`~auvtrack.get_controller`);
changing the point changes the
kernel parameters handed to the same compiled loop, never the loop. Draw ``d`` of a case is the
campaign's draw ``d`` of its factors, the same for every controller of the spec: the
comparison is paired.

:class:`Pool` flies tasks (a case, a point, its draws) on forked worker processes, each process
loading a case's compiled loop once (from numba's disk cache after its first compilation).
"""

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ...blocks import get_controller
from ..campaign.cases import Case
from ..workers import worker_initializer

__all__ = ["Cost", "TunableCase", "run_metrics", "fly_draws", "Pool", "METRICS"]

#: The per-run metrics (:func:`run_metrics`) and their units.
METRICS = {
    "pos_rms_m": "m",
    "pos_max_m": "m",
    "iae_m_s": "m s",
    "itae_m_s2": "m s^2",
    "settle_s": "s",
    "effort_N2_s": "N^2 s",
    "thrust_tv_N_per_s": "N/s",
    "sat_share": "",
}


@dataclass(frozen=True)
class Cost:
    """The cost a run scores, the same for every controller.

    ``cost = ITAE + thrust_variation_weight * TV`` with ``ITAE = int_{after_s}^T t ||e_p(t)|| dt``
    (m s^2), the position error's norm weighted by time after the first ``after_s`` seconds, and
    ``TV`` the thrusters' total variation per second after ``after_s``, ``sum_j sum_k
    |u_j[k+1] - u_j[k]| / (T - after_s)`` (N/s). A run that diverges, or whose thrusters sit at
    a limit for more than ``saturation_share`` of the samples after ``after_s``, scores
    ``penalty`` instead.

    Attributes
    ----------
    after_s : float
        (s).
    thrust_variation_weight : float
        (m s^3/N).
    saturation_share : float
        In [0, 1].
    penalty : float
        (m s^2).
    """

    after_s: float = 10.0
    thrust_variation_weight: float = 0.01
    saturation_share: float = 0.5
    penalty: float = 1.0e4

    def __post_init__(self):
        for key in ("after_s", "thrust_variation_weight", "penalty"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"cost.{key}: a finite number >= 0 (got {v!r})")
        v = self.saturation_share
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:
            raise ValueError(f"cost.saturation_share: a share in [0, 1] (got {v!r})")

    def of(self, row):
        """The cost of a run's row (``run_metrics`` and its ``status``)."""
        if row.get("status") != "ok" or not row["sat_share"] <= self.saturation_share:
            return float(self.penalty)
        value = row["itae_m_s2"] + self.thrust_variation_weight * row["thrust_tv_N_per_s"]
        return float(value) if math.isfinite(value) else float(self.penalty)


def run_metrics(record, after_s=10.0, success_band=0.05):
    """The benchmark's metrics of one run (:data:`METRICS`).

    With ``e_p`` the position error's norm (m) at the samples ``t_k`` (step ``dt``), the
    integrals are sums over the samples times ``dt``: ``pos_rms_m`` and ``pos_max_m`` over
    ``t >= after_s``; ``iae_m_s = sum ||e_p|| dt`` over the run; ``itae_m_s2 = sum t ||e_p|| dt``
    over ``t >= after_s``; ``settle_s``, the time after which ``||e_p|| < success_band`` for
    good (inf: never); ``effort_N2_s = sum_k sum_j u_j^2 dt``; ``thrust_tv_N_per_s`` as in
    :class:`Cost`; ``sat_share``, the share of samples after ``after_s`` with a thruster at a
    limit.

    Parameters
    ----------
    record : Run
    after_s, success_band : float
        (s), (m).

    Returns
    -------
    dict
    """
    t, sig = record.t, record.signals
    dt = float(t[1] - t[0])
    pos = np.linalg.norm(sig["eta"][:3] - sig["eta_d"][:3], axis=0)
    after = t >= after_s - 1e-9
    u = sig["u"]
    at_limit = np.any((u >= record.u_max[:, None] - 1e-9) | (u <= record.u_min[:, None] + 1e-9), axis=0)
    above = np.flatnonzero(pos >= success_band)
    settle = float(t[0]) if above.size == 0 else (math.inf if above[-1] == t.size - 1 else float(t[above[-1] + 1]))
    span = float(t[-1] - after_s)
    tv = np.abs(np.diff(u, axis=1))[:, after[1:]].sum()
    return {
        "pos_rms_m": float(np.sqrt(np.mean(pos[after] ** 2))) if after.any() else math.nan,
        "pos_max_m": float(pos[after].max()) if after.any() else math.nan,
        "iae_m_s": float(pos.sum() * dt),
        "itae_m_s2": float((t[after] * pos[after]).sum() * dt),
        "settle_s": settle,
        "effort_N2_s": float((u**2).sum() * dt),
        "thrust_tv_N_per_s": float(tv / span) if span > 0 else math.nan,
        "sat_share": float(at_limit[after].mean()) if after.any() else 0.0,
    }


class TunableCase(Case):
    """A campaign case flown at a point of its controller's gain space.

    Parameters
    ----------
    spec : CampaignSpec
        Its ``gains`` are not read: the point sets the gains.
    scenario, controller : str
    """

    point = None

    def set_point(self, point):
        """Fly the next runs at ``point`` (``{parameter: value}``; None: the default gains)."""
        self.point = None if point is None else get_controller(self.controller).check_point(point)

    def gains_now(self):
        """The controller's gains at the current point, for the case's nominal model."""
        return get_controller(self.controller).gains_at(self.point, self.nominal, self.base.gains)

    def build(self, scenario, values, draw=0, wire=True):
        """The case's loop for one draw, with the gains of the current point."""
        self.gains = self.gains_now()
        return super().build(scenario, values, draw, wire)

    def run_number(self, draw):
        """The spec's run number of this case's draw ``draw``."""
        cases = self.spec.cases
        return draw * len(cases) + cases.index((self.base.name, self.controller))


_CASES = {}


def tunable_case(spec, scenario, controller):
    """The process's :class:`TunableCase` of a spec's scenario and controller, built once."""
    key = (spec.to_toml(), scenario, controller)
    if key not in _CASES:
        _CASES[key] = TunableCase(spec, scenario, controller)
    return _CASES[key]


def fly_draws(spec, scenario, controller, point, draws, cost, series=False):
    """Fly draws of a case at a point; a row per run (a task of :class:`Pool`).

    Parameters
    ----------
    spec : CampaignSpec
    scenario, controller : str
    point : dict or None
        A point of the controller's gain space; None: its default gains.
    draws : sequence of int
    cost : Cost
    series : bool, optional
        Also return each run's ``t``, ``eta`` and ``eta_d`` (for figures).

    Returns
    -------
    list of dict
        ``draw``, ``run``, ``status``, ``message``, the factor values, :data:`METRICS`, ``cost``
        and ``success`` (settled in the spec's ``success_band`` by its ``success_by``); with
        ``series``, ``t``, ``eta``, ``eta_d`` too.
    """
    case = tunable_case(spec, scenario, controller)
    case.set_point(point)
    rows = []
    for draw in draws:
        row, record = case.fly(case.run_number(draw), full=False)
        out = {"scenario": scenario, "controller": controller, "draw": int(draw), "run": int(row["run"]),
               "status": row["status"], "message": row.get("message", ""),
               **{f.name: row[f.name] for f in spec.factors}}
        if row["status"] == "ok":
            out.update(run_metrics(record, cost.after_s, spec.success_band))
        else:
            out.update({k: math.nan for k in METRICS})
        out["cost"] = cost.of(out)
        out["success"] = bool(out["status"] == "ok" and out["settle_s"] <= spec.success_by + 1e-9)
        if series and record is not None:
            out.update(t=record.t, eta=record.signals["eta"], eta_d=record.signals["eta_d"])
        rows.append(out)
    return rows


def structure_of(spec, scenario, controller):
    """What fixes a case's compiled loop (its diagram's blocks, shapes and kernels), built without compiling."""
    return TunableCase(spec, scenario, controller, compile=False).signature


def _load(spec, scenario, controller):
    tunable_case(spec, scenario, controller)
    return scenario, controller


class Pool:
    """Tasks of :func:`fly_draws` on ``workers`` forked processes (1: in this process).

    Use as a context manager; :meth:`load` compiles (or loads) cases on the workers in parallel,
    :meth:`map` flies tasks and yields their rows in the order of the tasks.
    """

    def __init__(self, workers=1):
        self.workers = max(1, int(workers))
        self.pool = None

    def __enter__(self):
        if self.workers > 1:
            self.pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("fork"),
                                            initializer=worker_initializer)
        return self

    def __exit__(self, *exc):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
        return False

    def load(self, tasks):
        """Compile or load the cases of ``tasks`` (``(spec, scenario, controller)``), one task each,
        so that later tasks find them in numba's cache; yields each as it is ready.

        Cases of one structure (the same blocks, shapes and kernels: one compiled loop, such as
        ANITSMC's and APISM's, or one controller's default and tuned entries) are compiled once:
        the first of each structure on the workers in parallel, then the others, which load it.
        """
        if self.pool is None:
            for task in tasks:
                yield _load(*task)
            return
        firsts, rest, seen = [], [], set()
        for task in tasks:
            shape = structure_of(*task)
            (rest if shape in seen else firsts).append(task)
            seen.add(shape)
        for batch in (firsts, rest):
            for fut in [self.pool.submit(_load, *task) for task in batch]:
                yield fut.result()

    def map(self, tasks):
        """Rows of each task (the arguments of :func:`fly_draws`), in order, as they finish."""
        if self.pool is None:
            for task in tasks:
                yield fly_draws(*task)
            return
        for fut in [self.pool.submit(fly_draws, *task) for task in tasks]:
            yield fut.result()


def split(draws, parts):
    """``draws`` in at most ``parts`` contiguous chunks of near-equal size."""
    draws = list(draws)
    parts = max(1, min(int(parts), len(draws)))
    return [list(c) for c in np.array_split(np.array(draws, dtype=int), parts) if len(c)]
