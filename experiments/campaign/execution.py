"""Running a campaign: its batches of runs as tasks on Dask (a ``LocalCluster`` of single-threaded
worker processes, or an existing cluster), on a plain process pool, or in this process; each
finished batch written at once, so memory holds one batch and an interruption loses at most the
batches in flight.

A batch is a pure function of the spec and its run numbers. A worker that dies mid-task is
replaced and its task run again (by Dask; by a new pool under the processes executor, a few
times, before the campaign stops with :class:`WorkersLost`); the batch is written once, by this
process, when its result arrives, so no run is lost or counted twice. A second Ctrl-C (or any
exception) kills the pool's workers rather than wait for their tasks.
"""

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from ..workers import retain_freed_memory_plugin, worker_initializer
from .cases import case_for, check_cases, fly_runs
from .spec import CampaignSpec, load_spec, parse_spec
from .store import ResultStore, batch_runs
from .uptodate import package_version, recorded_finished, source_digest

__all__ = ["run", "EXECUTORS", "rerun", "WorkersLost"]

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
#: How many times the processes executor starts its pool again after a worker died.
POOL_RESTARTS = 3
#: Tasks (batches) in flight per worker: enough to keep each busy, few enough that an
#: interruption or a dead worker loses little, and that a campaign of many batches does not
#: hold a future for each.
TASKS_PER_WORKER = 2
#: Seconds the Dask client and LocalCluster may take to close (on an interrupt, too).
DASK_CLOSE_TIMEOUT_S = 10


def _as_spec(spec):
    return _as_spec_and_sources(spec)[0]


def _as_spec_and_sources(spec):
    """The spec, and the digests of the sources it was read from (:func:`source_digest`): its
    canonical text's and, if it was given as TOML text or a file, that text's.
    """
    text = None
    if isinstance(spec, (str, Path)) and Path(spec).suffix == ".toml":
        parsed = load_spec(spec)
        with contextlib.suppress(OSError, UnicodeDecodeError):
            text = Path(spec).read_text(encoding="utf-8")
    elif isinstance(spec, str):
        parsed, text = parse_spec(spec), spec
    elif isinstance(spec, dict):
        parsed = parse_spec(spec)
    elif isinstance(spec, CampaignSpec):
        parsed = spec
    else:
        raise ValueError(f"spec: a CampaignSpec, a dict, TOML text or a .toml path (got {type(spec).__name__})")
    sources = {source_digest(parsed.to_toml())} | ({source_digest(text)} if text is not None else set())
    return parsed, sorted(sources - {None})


def _load_cases(spec):
    """Build (and compile, or load from the cache) each case in this process: a worker's first
    task then starts flying at once, and workers forked from here inherit the loops.
    """
    for scenario, controller in spec.cases:
        case_for(spec, scenario, controller)


def _warm(spec):
    """A worker's first task: :func:`_load_cases`; its process id."""
    _load_cases(spec)
    return os.getpid()


def run(spec, out=None, workers=None, scheduler=None, executor="dask", progress=True, keep_series=True,
        log=None, stop=None):
    """Run a campaign; return its table.

    Parameters
    ----------
    spec : CampaignSpec, dict, TOML text or path to a .toml file
    out : str or Path, optional
        Results folder (``ResultStore``): new, empty,
        or this campaign's own. Rerunning with the same spec and ``out`` skips the batches
        already there (each verified against its checksum; a damaged one is flown again). None:
        a temporary folder, removed after.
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
        One row per run, sorted by ``run``. Its ``attrs`` hold ``wall_s`` (this call's wall
        time, s, as in ``campaign.json``), ``runs_flown`` (the runs flown by this call),
        ``series_flown`` (the time series flown again by this call) and ``series`` (``{run:
        path}`` of the time series kept). A call that finds every batch and series there
        already (a finished campaign run again) flies nothing, starts no pool, builds no case
        and leaves ``campaign.json`` as it was, as ``make`` leaves a target that is up to date;
        only a record that :func:`~auvtrack.experiments.campaign.finished` cannot read
        as finished (written by another version, before its files' digests, or for another text
        of the spec) is brought up to date, keeping how the runs were flown.

    Raises
    ------
    ValueError
        Before anything flies: a case that cannot run as the spec asks (e.g. ``method =
        "compiled"`` with a block without a kernel), or an ``out`` that is not this campaign's.
    WorkersLost
        When pool workers died more than ``POOL_RESTARTS`` times; what was written is kept.
    """
    started = time.perf_counter()
    spec, sources = _as_spec_and_sources(spec)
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
    if not (Path(out) / "spec.toml").exists():
        check_cases(spec)                    # a new campaign: refused here, before the folder is touched
    store = ResultStore(out, spec)
    done = store.done()                      # reads and verifies every batch file: once
    for b, why in store.damaged:
        say(f"batch {b}'s file was damaged ({why}): moved to {store.damaged_dir}; flying it again")
    todo = [b for b in range(store.n_batches) if b not in done]
    if len(todo) < store.n_batches:
        say(f"resuming: {store.n_batches - len(todo)} of {store.n_batches} batches are in {store.runs_dir}")
    runs_flown = sum(len(batch_runs(spec, b)) for b in todo)
    previous = store.series_kept()
    series = {}
    with contextlib.ExitStack() as stack:         # the pool's exit sees the exception (a second Ctrl-C)
        pool = None
        if todo:
            check_cases(spec)                # (one already started: checked once there is something to fly)
            bar = _Progress(spec.runs, spec.runs - runs_flown, progress)
            pool = stack.enter_context(_POOLS[executor](spec, workers, scheduler, say))
            try:
                for b, rows in pool.map(_fly_batch, todo):
                    store.write(b, rows)
                    done.add(b)
                    bar.update(len(rows))
                    if stop is not None and stop.is_set():
                        raise KeyboardInterrupt(f"stopped after batch {b}")
            finally:
                bar.close()
        table = store.table(done)
        if keep_series:
            keep = _runs_to_keep(spec, table)
            series = {r: previous[r] for r in keep if r in previous}
            missing = [r for r in keep if r not in series]
            if missing and pool is None:      # nothing else to fly: these few here, not on a cluster
                check_cases(spec)
                pool = stack.enter_context(_InProcess(spec, 1, None, say))
            for r, record in (pool.map(_fly_series, missing) if missing else ()):
                if record is not None:
                    series[r] = store.write_series(r, record)[1]
    wall = round(time.perf_counter() - started, 3)
    series_flown = sum(r not in previous for r in series)
    record = store.manifest()
    flown = bool(runs_flown or series_flown or series != previous or not record)
    if flown or (keep_series and not all(recorded_finished(out, source) for source in sources)):
        # what flew now; or, with nothing flown, the record made current (another version, a spec
        # source not yet recorded) so that the next call finds it finished from the record alone
        # (without its series kept, a campaign is not finished for the command, which keeps them)
        how = dict(wall_s=wall, runs_flown=runs_flown, executor=executor if todo else None,
                   workers=workers if todo else None, scheduler=scheduler if todo else None) if flown \
            else {k: record.get(k) for k in ("wall_s", "runs_flown", "executor", "workers", "scheduler")}
        version = package_version()
        if record.get("auvtrack_version") == version and isinstance(record.get("spec_sources"), list):
            sources = sorted(set(sources) | set(record["spec_sources"]))    # (another version may read them otherwise)
        store.write_manifest(version, len(done), series=series, spec_sources=sources,
                             series_wanted=sorted(keep) if keep_series else None,
                             runs_ok=int((table["status"] == "ok").sum()), **how)
    table.attrs.update(wall_s=wall, runs_flown=runs_flown, series_flown=series_flown,
                       series={r: store.series_path(r) for r in series})
    return table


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
    after the run's end, ranks no run).
    """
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


class WorkersLost(RuntimeError):  # noqa: N818 (the public name campaigns catch)
    """Pool worker processes died (killed, or out of memory) more often than the campaign
    replaces them; the batches written are kept, and the same call resumes.
    """


class _ProcessPool(_InProcess):
    """Tasks on a ``concurrent.futures.ProcessPoolExecutor`` of forked workers, at most
    :data:`TASKS_PER_WORKER` per worker in flight, yielded as they finish. A worker that dies
    breaks the pool: a new one is started and the tasks in flight are run again, up to
    ``POOL_RESTARTS`` times. On an exception (a second Ctrl-C) the workers are killed.
    """

    def __init__(self, spec, workers, scheduler, say):
        self.spec, self.workers, self.say = spec, workers, say
        self.pool = None

    def __enter__(self):
        # forked once this process holds every case's loop, the workers start flying at once
        _load_cases(self.spec)
        self._start()
        return self

    def _processes(self):
        return list((getattr(self.pool, "_processes", None) or {}).values())

    def _kill(self):
        """Kill the pool's workers and reap them (bounded): nothing waits for a task."""
        processes = self._processes()
        for process in processes:
            try:
                process.kill()
            except (OSError, ValueError):
                pass
        self.pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(timeout=5)

    def _start(self):
        self.pool = ProcessPoolExecutor(max_workers=self.workers, initializer=worker_initializer,
                                        mp_context=multiprocessing.get_context("fork"))
        warms = [self.pool.submit(_warm, self.spec) for _ in range(self.workers)]
        try:
            for w in warms:
                w.result(timeout=POOL_WARM_TIMEOUT_S)
        except TimeoutError:
            self._kill()
            raise TimeoutError(f"the {self.workers} worker processes did not load the campaign's loops within "
                               f"{POOL_WARM_TIMEOUT_S} s; nothing was run. Run the campaign again (it resumes), "
                               f"or with --executor inprocess") from None

    def __exit__(self, exc_type, *exc):
        if self.pool is not None:
            if exc_type is None:
                self.pool.shutdown(wait=True)
            else:
                self._kill()
        return False

    def map(self, fn, items):
        pending = list(items)[::-1]               # popped from the end: in order
        in_flight = {}
        restarts = 0
        while pending or in_flight:
            while pending and len(in_flight) < TASKS_PER_WORKER * self.workers:
                item = pending.pop()
                in_flight[self.pool.submit(fn, self.spec, item)] = item
            finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            results = []
            for fut in finished:
                try:
                    results.append((in_flight[fut], fut.result()))
                except BrokenProcessPool:
                    results = None
                    break
            if results is None:                      # a worker died: every task in flight is lost
                restarts += 1
                pending.extend(sorted(in_flight.values(), reverse=True))
                in_flight.clear()
                self._kill()
                if restarts > POOL_RESTARTS:
                    raise WorkersLost(f"worker processes died {restarts} times (killed, or out of memory?); the "
                                      "finished batches are kept: run the campaign again to go on from there, "
                                      "or with fewer --workers") from None
                self.say(f"a worker process died; starting the pool again ({restarts} of {POOL_RESTARTS}) and "
                         f"flying its {len(pending)} unfinished tasks")
                self._start()
                continue
            for fut, (item, result) in zip(finished, results, strict=True):
                del in_flight[fut]
                yield item, result


class _DaskPool(_InProcess):
    """Tasks on Dask: a ``LocalCluster`` of single-threaded worker processes started here, or
    the cluster at ``scheduler``. A task whose worker dies is run again elsewhere (``retries``).
    """

    def __init__(self, spec, workers, scheduler, say):
        self.spec, self.workers, self.scheduler, self.say = spec, workers, scheduler, say
        self.cluster = self.client = None

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            # the workers are forked from this process once it holds every case's compiled loop,
            # so they start flying at once instead of importing and loading for seconds each
            _load_cases(self.spec)
            self.cluster = self._start_cluster(dask, LocalCluster)
            self.client = Client(self.cluster)
            self.client.register_plugin(retain_freed_memory_plugin())   # our own workers only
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

    def _start_cluster(self, dask, LocalCluster):  # noqa: N803 (the class distributed.LocalCluster)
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

    def __exit__(self, exc_type, *exc):
        # bounded, on an interrupt too: a second Ctrl-C must end the campaign within seconds. On
        # an exception the LocalCluster's workers are killed first (their tasks are lost either
        # way, and a worker in a long run would hold the close up), and the closing cluster's
        # complaints about them are not the user's news
        if exc_type is not None and self.cluster is not None:
            logging.getLogger("distributed").setLevel(logging.CRITICAL)
            for nanny in list(getattr(self.cluster, "workers", {}).values()):
                pid = getattr(nanny, "pid", None)
                if pid:
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except OSError:
                        pass
        try:
            self.client.close(timeout=DASK_CLOSE_TIMEOUT_S)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=DASK_CLOSE_TIMEOUT_S)
        return False

    def map(self, fn, items):
        from distributed import as_completed as dask_completed

        pending = list(items)[::-1]
        window = TASKS_PER_WORKER * max(1, sum(self.client.nthreads().values()) if self.cluster is None
                                        else self.workers)
        in_flight = {}

        def submit():
            item = pending.pop()
            fut = self.client.submit(fn, self.spec, item, pure=False, retries=3)
            in_flight[fut.key] = (fut, item)
            return fut

        try:
            running = dask_completed([submit() for _ in range(min(window, len(pending)))])
            for fut in running:
                _, item = in_flight.pop(fut.key)
                result = fut.result()
                fut.release()
                if pending:
                    running.add(submit())
                yield item, result
        except BaseException:
            self.client.cancel([f for f, _ in in_flight.values()])
            raise


_POOLS = {"inprocess": _InProcess, "processes": _ProcessPool, "dask": _DaskPool}
