"""``auvtrack warm``: after it, a fresh process compiles nothing to run the paper's loop.

A child process started after :func:`auvtrack.apps.warm.warm` must find every kernel of the
warmed entry points in numba's cache. A kernel that the blocks call with other argument types
than the warm group does (numba compiles once per type signature) shows up here as a compile.
"""

import json
import subprocess
import sys

import pytest

from auvtrack.apps.cli import main
from auvtrack.apps.warm import WARM_GROUPS, warm
from auvtrack.core.jit import JIT_ENABLED

_CHILD = r"""
import json
import numpy as np
from numba.core import event

compiled = []

class Compiles(event.Listener):
    # numba:compile is triggered on a cache miss only: a kernel loaded from the cache is silent.
    # The outermost compiles are kept (each triggers numba's own overloads' compiles inside it)
    depth = 0

    def on_start(self, ev):
        if self.depth == 0:
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)
        self.depth += 1

    def on_end(self, ev):
        self.depth -= 1

event.register("numba:compile", Compiles())
import auvtrack
from auvtrack.experiments import run
from auvtrack.hil.endpoint import VehicleEndpoint

run("line", "anitsmc", duration=0.3, method="fused")
run("line", "apism", duration=0.3, method="fused")
for feedback, kind in (("raw", "ekf"), ("kf", "ins"), ("kf", "ekf")):
    run("line", "apism", duration=0.3, feedback=feedback, estimator_kind=kind, seed=4, method="fused")
VehicleEndpoint(auvtrack.load_vehicle("odin"), dt=0.01).close()
auvtrack.allocator(auvtrack.load_vehicle("odin"), dt=0.05, saturation="constrained", fault_aware=True).output(
    0.0, np.zeros(0), np.r_[np.full(6, 100.0), 0.0, np.ones(7)])
plant = auvtrack.auv_plant(auvtrack.load_vehicle("odin"), dt=0.05, attitude="quaternion")
plant.output(0.0, plant.dynamics(0.0, plant.initial_state(np.zeros(12)), np.zeros(12)), np.zeros(12))
print(json.dumps(compiled))
"""


@pytest.mark.slow                                            # on a cold cache it compiles every kernel
@pytest.mark.skipif(not JIT_ENABLED, reason="numba is not installed or its JIT is off: nothing to warm")
def test_after_warm_a_fresh_process_runs_the_loop_and_the_endpoint_without_compiling():
    seconds = warm()                                          # compiles what another test has not yet
    assert sorted(seconds) == sorted(WARM_GROUPS)
    child = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=300)
    assert child.returncode == 0, child.stderr[-2000:]
    assert json.loads(child.stdout.splitlines()[-1]) == []


def test_an_unknown_group_is_refused_naming_the_groups(capsys):
    with pytest.raises(ValueError, match=r"unknown warm group\(s\) \['nope'\]; choose from"):
        warm(["loop", "nope"])
    assert main(["warm", "nope"]) == 2
    assert "choose from " + str(sorted(WARM_GROUPS)) in capsys.readouterr().err
