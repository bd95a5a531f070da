"""The campaign rows of ``auvtrack bench``: the example campaign (the paper's line, ANITSMC and
APISM, 100 s at 100 Hz each) on Dask and on a plain ``concurrent.futures`` process pool, side by
side, in one process and on every core; the client's peak memory per run; and the command run
again on a finished campaign against flying it (:func:`resume_bench`).

Each measurement runs in a fresh Python process of its own (as a user's ``auvtrack campaign``
does), so its wall time includes starting the workers and loading the compiled loop from the
cache, and its peak resident memory is the client's alone.
"""

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..experiments.campaign import example_spec

__all__ = ["campaign_bench", "resume_bench", "RUNS_PER_S_TARGET", "NOTHING_TO_FLY_TARGET_S"]

#: The paper's runs per second on every core of a 2-core machine, at least (1,000 runs in 10 s):
#: tuning and the benchmark fly campaigns by the hundred.
RUNS_PER_S_TARGET = 100.0
#: Wall time (s) of ``auvtrack campaign`` run again on a finished campaign, at most: as ``make``
#: on a target that is up to date, it flies nothing and imports nothing that flies.
NOTHING_TO_FLY_TARGET_S = 2.0

_CHILD = """
import json, resource, sys, time
from auvtrack.experiments.campaign import example_spec, run
import dataclasses
runs, workers, executor, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
spec = dataclasses.replace(example_spec(), runs=runs)
start = time.perf_counter()
table = run(spec, out, workers=workers, executor=executor, progress=False, keep_series=False, log=lambda s: None)
wall = time.perf_counter() - start
assert len(table) == runs and (table["status"] == "ok").all(), table["status"].value_counts()
try:      # this process's own peak: ru_maxrss keeps the forking parent's across exec (Linux)
    with open("/proc/self/status") as f:
        peak_mb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:")) / 1024
except OSError:
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"wall_s": wall, "maxrss_mb": peak_mb}))
"""


def _measure(runs, workers, executor):
    with tempfile.TemporaryDirectory(prefix="auvtrack-bench-") as out:
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(runs), str(workers), executor, out],
                              capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"campaign bench ({executor}, {workers} workers) failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def campaign_bench(runs=1000, repeats=3, workers=None, stream=sys.stdout):
    """Measure the campaign rows; print them; return them as a dict.

    Parameters
    ----------
    runs : int
        Runs per campaign (the issue's figure: 1,000).
    repeats : int
        Campaigns per configuration; the medians are reported.
    workers : int, optional
        Workers of the parallel rows (default: one per core).

    Returns
    -------
    dict
    """
    workers = workers or os.cpu_count() or 1
    spec = dataclasses.replace(example_spec(), runs=runs)
    print(f"  campaign: {runs} runs of {spec.scenarios[0]} ({', '.join(spec.controllers)}), "
          f"median of {repeats}, each in a fresh process ...", file=stream, flush=True)
    _measure(min(runs, 20), 1, "inprocess")                  # the loops compiled into the cache first
    rows = {}
    configs = [("dask", workers), ("processes", workers), ("inprocess", 1)]
    for executor, n in configs:
        results = [_measure(runs, n, executor) for _ in range(repeats)]
        wall = statistics.median(r["wall_s"] for r in results)
        rows[f"{executor}_{n}"] = {"executor": executor, "workers": n, "walls_s": [r["wall_s"] for r in results],
                                   "median_wall_s": wall, "runs_per_s": runs / wall,
                                   "runs_per_s_per_worker": runs / wall / n,
                                   "maxrss_mb": statistics.median(r["maxrss_mb"] for r in results)}
    small = max(1, runs // 5)
    light = _measure(small, workers, "dask")
    heavy = rows[f"dask_{workers}"]["maxrss_mb"]
    per_run_kb = max(0.0, (heavy - light["maxrss_mb"]) * 1024 / (runs - small)) if runs > small else 0.0
    at_100k = light["maxrss_mb"] + per_run_kb * (100_000 - small) / 1024
    single = rows["inprocess_1"]["runs_per_s"]
    parallel = rows[f"dask_{workers}"]["runs_per_s"]
    best = max(rows.values(), key=lambda r: r["runs_per_s"])
    summary = {
        "runs": runs, "workers": workers, "rows": rows,
        "parallel_efficiency": parallel / (workers * single),
        "dask_over_processes": rows[f"dask_{workers}"]["median_wall_s"] / rows[f"processes_{workers}"]["median_wall_s"],
        "meets_target": best["runs_per_s"] >= RUNS_PER_S_TARGET,
        "client_maxrss_mb": heavy, "client_per_run_kb": per_run_kb, "client_maxrss_100k_mb_estimate": at_100k,
    }
    print(f"\n| campaign ({runs} runs) | median wall (s) | runs/s | runs/s per worker | ms per run per worker | "
          "client peak RSS (MB) |", file=stream)
    print("|---|---|---|---|---|---|", file=stream)
    for _name, r in rows.items():
        print(f"| {r['executor']}, {r['workers']} worker{'s' if r['workers'] > 1 else ''} | {r['median_wall_s']:.1f} | "
              f"{r['runs_per_s']:.1f} | {r['runs_per_s_per_worker']:.1f} | {1e3 / r['runs_per_s_per_worker']:.1f} | "
              f"{r['maxrss_mb']:.0f} |", file=stream)
    print(f"  parallel efficiency, 1 -> {workers} workers (dask against in-process): "
          f"{summary['parallel_efficiency'] * 100:.0f}%; "
          f"dask / process pool wall: {summary['dask_over_processes']:.2f}", file=stream)
    print(f"  target: {RUNS_PER_S_TARGET:g} runs/s ({runs} runs in {runs / RUNS_PER_S_TARGET:g} s): "
          f"{'met' if best['runs_per_s'] >= RUNS_PER_S_TARGET else 'missed'}, best {best['runs_per_s']:.1f} runs/s "
          f"({best['executor']})", file=stream)
    print(f"  client memory: {light['maxrss_mb']:.0f} MB at {small} runs, {heavy:.0f} MB at {runs}: "
          f"{per_run_kb:.2f} kB per run, about {at_100k:.0f} MB for 100,000 runs", file=stream)
    summary["resume"] = resume_bench(repeats=repeats, stream=stream)
    return summary


def _command():
    """``auvtrack``, as a user types it: the console script beside this Python, else ``python -m``."""
    script = Path(sys.executable).with_name("auvtrack")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "auvtrack"]


def _timed(args):
    start = time.perf_counter()
    proc = subprocess.run(_command() + args, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"auvtrack {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return wall, proc.stdout


def resume_bench(runs=60, repeats=5, stream=sys.stdout):
    """Time ``auvtrack campaign SPEC --out DIR`` on a finished campaign (nothing left to fly)
    against the same command flying the campaign into a new folder, each in a fresh process as
    a user types it (one worker per core, the report drawn); print both medians and their ratio.

    Parameters
    ----------
    runs : int
        Runs of the example campaign (the issue's figure: 60).
    repeats : int
        Commands of each kind; the medians are reported.

    Returns
    -------
    dict
        ``fly_walls_s`` and ``again_walls_s`` (s), their medians, the ratio, the load average
        before and after, and whether the no-op resume met :data:`NOTHING_TO_FLY_TARGET_S`.
    """
    spec = dataclasses.replace(example_spec(), runs=runs)
    print(f"  campaign run again when finished: {runs} runs of {spec.scenarios[0]}, `auvtrack campaign SPEC --out "
          f"DIR`, median of {repeats}, each in a fresh process ...", file=stream, flush=True)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="auvtrack-bench-resume-") as tmp:
        path = Path(tmp) / "spec.toml"
        path.write_text(spec.to_toml())
        fly, again = [], []
        for i in range(repeats):
            out = str(Path(tmp) / f"out{i}")
            fly.append(_timed(["campaign", str(path), "--out", out])[0])
            wall, said = _timed(["campaign", str(path), "--out", out])
            if "every one there already" not in said:
                raise RuntimeError(f"the campaign run again flew or drew something: {said[-1000:]}")
            again.append(wall)
    fly_s, again_s = statistics.median(fly), statistics.median(again)
    result = {"runs": runs, "fly_walls_s": fly, "again_walls_s": again, "fly_median_s": fly_s,
              "again_median_s": again_s, "ratio": again_s / fly_s, "load_before": load_before,
              "load_after": os.getloadavg()[0], "meets_target": again_s < NOTHING_TO_FLY_TARGET_S}
    print(f"\n| auvtrack campaign, {runs} runs | median wall (s) | against flying them |", file=stream)
    print("|---|---|---|", file=stream)
    print(f"| flown into a new folder (and the report drawn) | {fly_s:.2f} | 1 |", file=stream)
    print(f"| run again, nothing left to fly | {again_s:.2f} | {result['ratio']:.3f} |", file=stream)
    print(f"  target: under {NOTHING_TO_FLY_TARGET_S:g} s: {'met' if result['meets_target'] else 'missed'}; "
          f"load average {load_before:.1f} before, {result['load_after']:.1f} after", file=stream)
    return result
