import numpy as np
import pytest

import auvtrack
from loopback import endpoint  # noqa: F401 - the loopback endpoint fixture, for every test module


@pytest.fixture(scope="session")
def odin():
    return auvtrack.load_vehicle("odin")


@pytest.fixture(scope="session")
def bluerov():
    return auvtrack.load_vehicle("bluerov2_heavy")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
