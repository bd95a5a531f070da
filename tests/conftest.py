import os

# One BLAS thread per test process: the tests run in parallel (pytest-xdist), and OpenBLAS's
# threads on the filters' small matrices spin on cores the other workers need (a closed-loop
# EKF test took 5.8 s of CPU in 3.0 s). Set before numpy loads; the processes the tests start
# inherit it. A value set in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# auvtrack is imported by the fixtures that use it, not here: xdist's controller process loads
# this file before it starts the workers and never runs a test, and importing auvtrack (with
# python-control, scipy and numba) there kept the workers from starting for 2.5 s.


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker more than cores (at most ``--maxprocesses``). About a tenth of
    the tests' time is waiting (on sockets, ground stations, subprocesses and the wall clock),
    and a spare worker runs another test meanwhile. Measured cold on 2 cores, 3 workers were
    the fastest of 2, 3 and 4 (by 5-10%: beyond them each worker's own compiles cost more)."""
    return (os.cpu_count() or 1) + 1


# Files whose tests mostly wait (on ground stations, Dask workers, subprocesses, the wall
# clock) go first: xdist hands tests out in collection order, and a 14 s ground-station session
# started last would leave the other workers idle at the end; started first, its waits overlap
# the computing tests. The order within a file is kept.
WAITING_FIRST = ("test_ground_stations.py", "test_campaign.py", "test_compiled.py", "test_sitl.py", "test_cli.py",
                 "test_endpoint_faults.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(WAITING_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))      # stable: each file's order kept


@pytest.fixture(scope="session")
def odin():
    import auvtrack

    return auvtrack.load_vehicle("odin")


@pytest.fixture(scope="session")
def bluerov():
    import auvtrack

    return auvtrack.load_vehicle("bluerov2_heavy")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def endpoint():
    """``endpoint(**options)`` starts a vehicle endpoint serving on loopback in a thread
    (:class:`loopback.Running`), closed in teardown."""
    eps = []

    from loopback import Running

    def make(**kw):
        e = Running(**kw)
        eps.append(e)
        return e
    yield make
    for e in eps:
        e.close()
