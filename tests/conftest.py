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
