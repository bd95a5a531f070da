"""A worker that flies runs keeps the memory it frees (experiments/workers.py)."""

import json
import subprocess
import sys

import pytest

# Allocates and fills a run's worth of arrays (six of 2 MB, alive together, as a run's record and
# its signals are), frees them, twenty times, and counts the page faults.
_CHILD = """
import json, resource, sys
import numpy as np
from auvtrack.experiments.workers import retain_freed_memory
taken = retain_freed_memory() if sys.argv[1] == "retain" else None
def run():
    arrays = [np.ones(1 << 18) for _ in range(6)]
    del arrays
run()                                                   # once first: the heap grows to hold it
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    run()
print(json.dumps({"taken": taken, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


def _faults(mode):
    out = subprocess.run([sys.executable, "-c", _CHILD, mode], capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_worker_reuses_freed_pages():
    plain, kept = _faults("plain"), _faults("retain")
    assert kept["taken"] is True
    pages = 20 * 6 * (2 << 20) // 4096                # every array on fresh pages: 61,440 faults
    assert plain["faults"] > pages // 2, plain        # glibc's default: fresh pages for each array
    assert kept["faults"] < pages // 100, kept        # kept: the same pages again
