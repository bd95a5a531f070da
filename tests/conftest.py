import numpy as np
import pytest

import auvtrack
from loopback import Running


@pytest.fixture(scope="session")
def odin():
    return auvtrack.load_vehicle("odin")


@pytest.fixture(scope="session")
def bluerov():
    return auvtrack.load_vehicle("bluerov2_heavy")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def endpoint():
    """``endpoint(**options)`` starts a vehicle endpoint serving on loopback in a thread
    (:class:`loopback.Running`), closed in teardown."""
    eps = []

    def make(**kw):
        e = Running(**kw)
        eps.append(e)
        return e
    yield make
    for e in eps:
        e.close()


def pytest_sessionstart(session):
    """With pytest-xdist, compile numba's kernels once, here in the controller, before the
    workers start: each worker would otherwise compile every kernel it meets itself, at the same
    time as the other, on a fresh installation. The workers then load them from the cache."""
    if hasattr(session.config, "workerinput") or not session.config.getoption("numprocesses", None):
        return
    from auvtrack.core.jit import JIT_ENABLED
    from auvtrack.experiments import run

    if not JIT_ENABLED:
        return
    short = dict(duration=0.03, method="fused")
    run("line", "anitsmc", **short)
    run("helix", "apism", **short)
    run("line_current", "anitsmc", **short)
    run("line_fault", "anitsmc", allocation="fault_aware", **short)
    run("helix_bluerov2", "anitsmc", allocation="fault_aware", **short)
    for kind in ("ekf", "ins"):
        run("line", "anitsmc", feedback="kf", estimator_kind=kind, **short)
    plant = auvtrack.auv_plant(auvtrack.load_vehicle("odin"), 0.01, attitude="quaternion")
    auvtrack.simulate(plant, np.arange(0, 0.03, 0.01), np.zeros((12, 3)), plant.initial_state(np.zeros(12)),
                      method="fused")
