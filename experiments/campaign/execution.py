"""Running a campaign: its batches of runs as tasks on Dask (a ``LocalCluster`` of single-threaded
worker processes, or an existing cluster), on a plain process pool, or in this process; each
finished batch written at once, so memory holds one batch and an interruption loses at most the
batches in flight.

A batch is a pure function of the spec and its run numbers. A worker that dies mid-task is
replaced and its task run again by Dask; the batch is written once, by this process, when its
result arrives, so no run is lost or counted twice.
"""

import importlib.metadata
import logging
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from .cases import case_for, fly_runs
from .spec import CampaignSpec, load_spec, parse_spec
from .store import ResultStore, batch_runs

__all__ = ["run", "EXECUTORS", "rerun"]

#: Where the batches run: "dask" (default), "processes" (``concurrent.futures``), "inprocess".
EXECUTORS = ("dask", "processes", "inprocess")

#: Seconds a LocalCluster's worker may take to start (the nannies' ``death_timeout``), and how
#: many times the cluster is started before the campaign gives up. A forked worker normally
#: starts in a second or two; one seen here hung for good in its first log line (a lock held by
#: another thread at the fork), and the cluster waited for it for ever.
WORKER_START_TIMEOUT_S = 60
CLUSTER_START_ATTEMPTS = 2
#: Seconds the processes executor's workers may take to load (or compile, on a cold cache) the
#: campaign's loops before the campaign gives up: its workers are forked too.
POOL_WARM_TIMEOUT_S = 600


def _as_spec(spec):
    if isinstance(spec, CampaignSpec):
        return spec
    if isinstance(spec, dict):
        return parse_spec(spec)
    if isinstance(spec, (str, Path)) and Path(spec).suffix == ".toml":
        return load_spec(spec)
    if isinstance(spec, str):
        return parse_spec(spec)
    raise ValueError(f"spec: a CampaignSpec, a dict, TOML text or a .toml path (got {type(spec).__name__})")


def _warm(spec):
    """Build (and compile, or load from the cache) each case in this process: a worker's first
    task then starts flying at once."""
    for scenario, controller in spec.cases:
        case_for(spec, scenario, controller)
    return os.getpid()


def run(spec, out=None, workers=None, scheduler=None, executor="dask", progress=True, keep_series=True,
        log=None, stop=None):
    """Run a campaign; return its table.

    Parameters
    ----------
    spec : CampaignSpec, dict, TOML text or path to a .toml file
    out : str or Path, optional
        Results folder (``ResultStore``). Rerunning
        with the same spec and ``out`` skips the batches already there. None: a temporary
        folder, removed after.
    workers : int, optional
        Worker processes (default: one per core); 1 runs in this process.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``); default
        ``$DASK_SCHEDULER_ADDRESS``, else a ``LocalCluster`` is started and stopped.
    executor : {"dask", "processes", "inprocess"}
        :data:`EXECUTORS`.
    progress : bool
        A progress bar on standard error (runs done, runs/s, ETA).
    keep_series : bool
        Save the time series of the spec's worst and chosen runs, flown again on the same
        workers after the campaign (a run is a pure function of the spec and its number).
    log : callable, optional
        ``log(text)`` for the lines a person reads (the dashboard's address, what was
        resumed); default: standard error.
    stop : threading.Event, optional
        Set it (e.g. from a SIGINT handler, as ``auvtrack campaign`` does) to stop after the
        batch being written: ``KeyboardInterrupt`` is raised then, between batches, never
        inside a compiled run, and every batch written is whole.

    Returns
    -------
    pandas.DataFrame
        One row per run, sorted by ``run``.
    """
    spec = _as_spec(spec)
    if executor not in EXECUTORS:
        raise ValueError(f"executor: one of {EXECUTORS} (got {executor!r})")
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers: at least 1 (got {workers})")
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if workers == 1 and scheduler is None:
        executor = "inprocess"
    say = log or (lambda text: print(text, file=sys.stderr, flush=True))
    if out is None:
        with tempfile.TemporaryDirectory(prefix="auvtrack-campaign-") as tmp:
            return run(spec, tmp, workers, scheduler, executor, progress, keep_series, log, stop)
    store = ResultStore(out, spec)
    done = store.done()                      # reads every batch file: once
    todo = [b for b in range(store.n_batches) if b not in done]
    if len(todo) < store.n_batches:
        say(f"resuming: {store.n_batches - len(todo)} of {store.n_batches} batches are in {store.runs_dir}")
    bar = _Progress(spec.runs, spec.runs - sum(len(batch_runs(spec, b)) for b in todo), progress)
    started = time.perf_counter()
    pool = {"inprocess": _InProcess, "processes": _ProcessPool, "dask": _DaskPool}[executor](spec, workers, scheduler,
                                                                                           say)
    with pool:
        try:
            for b, rows in pool.map(_fly_batch, todo):
                store.write(b, rows)
                done.add(b)
                bar.update(len(rows))
                if stop is not None and stop.is_set():
                    raise KeyboardInterrupt(f"stopped after batch {b}")
        finally:
            bar.close()
        wall = time.perf_counter() - started
        table = store.table(done)
        if keep_series:
            for r, record in pool.map(_fly_series, _runs_to_keep(spec, table)):
                if record is not None:
                    store.write_series(r, record)
    store.write_manifest(_version(), len(done), wall_s=round(wall, 3), executor=executor, workers=workers,
                         scheduler=scheduler)
    return table


def _version():
    try:
        return importlib.metadata.version("auvtrack")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _fly_batch(spec, batch):
    return fly_runs(spec, batch_runs(spec, batch))


def _fly_series(spec, run_number):
    return rerun(spec, run_number)[1]


def rerun(spec, run_number):
    """Fly one run of a campaign alone: ``(row, Run)``, the same numbers as in the campaign.

    Parameters
    ----------
    spec : CampaignSpec, dict, TOML text or path to a .toml file
        The campaign.
    run_number : int
        The run to fly, ``0 <= run_number < spec.runs``.
    """
    spec = _as_spec(spec)
    if not 0 <= run_number < spec.runs:
        raise ValueError(f"run {run_number}: the campaign has runs 0..{spec.runs - 1}")
    scenario, controller, _ = spec.case_of(run_number)
    return case_for(spec, scenario, controller).fly(run_number)


def _runs_to_keep(spec, table):
    """The spec's chosen runs and, per case, the ``keep_worst`` worst finished runs by ``keep_by``
    (a settle time that never came is the worst; a metric without a value, e.g. a steady state
    after the run's end, ranks no run)."""
    keep = set(spec.keep_runs)
    if spec.keep_worst and len(table):
        ok = table[table["status"] == "ok"]
        for _, group in ok.groupby(["scenario", "controller"]):
            by = group[spec.keep_by].astype(float)
            if spec.keep_by.startswith("settle"):
                by = by.fillna(float("inf"))
            worst = by.dropna().sort_values(ascending=False, kind="stable").head(spec.keep_worst)
            keep.update(int(r) for r in group.loc[worst.index, "run"])
    return sorted(keep)


class _Progress:
    def __init__(self, total, done, enabled):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", desc="campaign", file=sys.stderr,
                            dynamic_ncols=True, smoothing=0.1)

    def update(self, n):
        if self.bar is not None:
            self.bar.update(n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


class _InProcess:
    """Tasks in this process, in order: ``map(fn, items)`` yields ``(item, fn(spec, item))``."""

    def __init__(self, spec, workers, scheduler, say):
        self.spec = spec

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, fn, items):
        for item in items:
            yield item, fn(self.spec, item)


def _ignore_sigint():
    # a worker of the pool: Ctrl-C is the client's to handle (it stops between batches)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _ProcessPool(_InProcess):
    """Tasks on a ``concurrent.futures.ProcessPoolExecutor``, yielded as they finish."""

    def __init__(self, spec, workers, scheduler, say):
        self.spec, self.workers = spec, workers

    def __enter__(self):
        self.pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_ignore_sigint)
        warms = [self.pool.submit(_warm, self.spec) for _ in range(self.workers)]
        try:
            for w in warms:
                w.result(timeout=POOL_WARM_TIMEOUT_S)
        except TimeoutError:
            hung = list(getattr(self.pool, "_processes", {}).values())
            for process in hung:                               # a hung worker: kill it, and reap it
                process.kill()
            for process in hung:
                process.join(timeout=5)
            self.pool.shutdown(wait=False, cancel_futures=True)
            raise TimeoutError(f"the {self.workers} worker processes did not load the campaign's loops within "
                               f"{POOL_WARM_TIMEOUT_S} s; nothing was run. Run the campaign again (it resumes), "
                               f"or with --executor inprocess") from None
        return self

    def __exit__(self, *exc):
        self.pool.shutdown(wait=True, cancel_futures=True)
        return False

    def map(self, fn, items):
        futures = {self.pool.submit(fn, self.spec, item): item for item in items}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


class _DaskPool(_InProcess):
    """Tasks on Dask: a ``LocalCluster`` of single-threaded worker processes started here, or
    the cluster at ``scheduler``. A task whose worker dies is run again elsewhere (``retries``)."""

    def __init__(self, spec, workers, scheduler, say):
        self.spec, self.workers, self.scheduler, self.say = spec, workers, scheduler, say
        self.cluster = self.client = None

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            # the workers are forked from this process once it holds every case's compiled loop,
            # so they start flying at once instead of importing and loading for seconds each
            _warm(self.spec)
            self.cluster = self._start_cluster(dask, LocalCluster)
            self.client = Client(self.cluster)
            where = f"a LocalCluster of {self.workers} single-threaded workers"
        else:
            try:
                self.client = Client(self.scheduler, timeout="20s")
            except OSError as exc:
                raise ValueError(f"--scheduler {self.scheduler}: no Dask scheduler answers there ({exc})") from None
            where = f"the cluster at {self.scheduler}"
        link = getattr(self.client, "dashboard_link", None)
        self.say(f"campaign {self.spec.name!r} on {where}" + (f"; dashboard: {link}" if link else ""))
        if self.cluster is None:         # a cluster's own workers: each compiles or loads the cases once
            self.client.run(_warm, self.spec)
        return self

    def _start_cluster(self, dask, LocalCluster):
        for attempt in range(1, CLUSTER_START_ATTEMPTS + 1):
            try:
                with dask.config.set({"distributed.worker.multiprocessing-method": "fork"}):
                    return LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", silence_logs=logging.ERROR,
                                        death_timeout=WORKER_START_TIMEOUT_S)
            except TimeoutError:            # the cluster has closed itself and its workers
                self.say(f"a LocalCluster worker did not start within {WORKER_START_TIMEOUT_S} s "
                         f"(attempt {attempt} of {CLUSTER_START_ATTEMPTS})")
        raise TimeoutError(f"the LocalCluster's {self.workers} workers did not start within "
                           f"{WORKER_START_TIMEOUT_S} s, {CLUSTER_START_ATTEMPTS} times; nothing was run. Run the "
                           f"campaign again (it resumes), or with --executor processes")

    def __exit__(self, *exc):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def map(self, fn, items):
        from distributed import as_completed as dask_completed

        items = list(items)
        futures = self.client.map(fn, [self.spec] * len(items), items, pure=False, retries=3)
        item_of = {f.key: item for f, item in zip(futures, items)}
        try:
            for fut in dask_completed(futures):
                yield item_of[fut.key], fut.result()
                fut.release()
        except BaseException:
            self.client.cancel(futures)
            raise
