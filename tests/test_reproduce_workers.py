"""``auvtrack reproduce``'s worker processes: spawned with BLAS on one thread, the user's
setting kept, the parent's environment as it was; the runs handed to them one diagram at a time."""

import concurrent.futures as cf
import multiprocessing
import os

from auvtrack.apps.reproduce import (
    NAVIGATION_FAULT_RUNS,
    NOISY_RUNS,
    OUTLIER_REFERENCE_RUNS,
    PAPER_RUNS,
    WORKER_ENVIRONMENT,
    _diagram,
    _interleaved,
    _worker_environment,
)


def _started_workers_read(monkeypatch, **preset):
    for k in WORKER_ENVIRONMENT:
        monkeypatch.delenv(k, raising=False)
    for k, v in preset.items():
        monkeypatch.setenv(k, v)
    with cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        with _worker_environment():
            futures = {k: pool.submit(os.getenv, k) for k in WORKER_ENVIRONMENT}
        return {k: f.result(timeout=60) for k, f in futures.items()}


def test_the_workers_run_blas_on_one_thread_and_the_parent_is_left_as_it_was(monkeypatch):
    assert _started_workers_read(monkeypatch) == {k: "1" for k in WORKER_ENVIRONMENT}
    assert not any(k in os.environ for k in WORKER_ENVIRONMENT)


def test_a_thread_count_the_user_set_is_kept(monkeypatch):
    seen = _started_workers_read(monkeypatch, OPENBLAS_NUM_THREADS="2")
    assert seen["OPENBLAS_NUM_THREADS"] == "2" and seen["OMP_NUM_THREADS"] == "1"
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2"


def test_the_workers_start_on_different_diagrams():
    # the line's DVL dropout and fix outlier are other scenarios but the same diagram as the noisy
    # line (the faults are the sensors' parameters); a stuck sensor adds states, so a diagram of its own
    specs = list(PAPER_RUNS + NOISY_RUNS + NAVIGATION_FAULT_RUNS + OUTLIER_REFERENCE_RUNS)
    ins_line = next(s for s in NOISY_RUNS if s.scenario == "line" and s.estimator == "ins")
    dropout, outlier, stuck = NAVIGATION_FAULT_RUNS
    assert _diagram(dropout) == _diagram(outlier) == _diagram(ins_line) != _diagram(stuck)
    assert _diagram(PAPER_RUNS[0]) == _diagram(PAPER_RUNS[1]) != _diagram(PAPER_RUNS[2])   # the controllers share one
    order = _interleaved(specs)
    assert sorted(order, key=specs.index) == specs
    diagrams = {_diagram(s) for s in specs}
    assert len({_diagram(s) for s in order[:len(diagrams)]}) == len(diagrams)       # each diagram once, first
