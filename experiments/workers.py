"""How a worker process that flies runs (of a campaign, a tuning trial, the benchmark) starts.

A run allocates several megabytes of arrays (the compiled loop's record of every step, the
signals its metrics read) and frees them. glibc's allocator gives large freed blocks back to the
kernel (it trims the heap, or unmaps a block it mapped on its own), so the next run's arrays
come on fresh pages, each a page fault. A worker keeps what it frees instead
(:func:`retain_freed_memory`): the next run's arrays reuse the same pages (docs/guide/speed.md).

Only processes auvtrack starts for flying runs do this (its process pools and its own Dask
``LocalCluster``), never the caller's process or the workers of someone else's cluster.
"""

import ctypes
import signal

__all__ = ["retain_freed_memory", "worker_initializer", "retain_freed_memory_plugin", "MMAP_THRESHOLD_BYTES",
           "TRIM_THRESHOLD_BYTES"]

#: Arrays up to this size come from the process's heap, not fresh pages (glibc's largest
#: allowed value on a 64-bit machine, 32 MiB).
MMAP_THRESHOLD_BYTES = 32 << 20
#: Free memory the heap may keep for reuse before it is returned to the kernel.
TRIM_THRESHOLD_BYTES = 64 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3     # glibc's <malloc.h>


def retain_freed_memory():
    """Make this process's allocator keep freed memory for reuse (glibc's ``mallopt``).

    Sets ``M_MMAP_THRESHOLD`` to :data:`MMAP_THRESHOLD_BYTES` and ``M_TRIM_THRESHOLD`` to
    :data:`TRIM_THRESHOLD_BYTES`, which also overrides a ``MALLOC_TRIM_THRESHOLD_`` that Dask's
    nannies set for their workers. Elsewhere (macOS, Windows, musl) nothing changes.

    Returns
    -------
    bool
        Whether both settings were taken.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    mapped = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES))
    trimmed = bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))    # each on its own, whatever the other did
    return mapped and trimmed


def worker_initializer():
    """A process pool's ``initializer``: the worker ignores Ctrl-C (the client stops the work
    between tasks) and keeps freed memory (:func:`retain_freed_memory`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    retain_freed_memory()


def retain_freed_memory_plugin():
    """A Dask worker plugin that runs :func:`retain_freed_memory` on every worker of a cluster,
    on those started later (a replaced worker) too (``Client.register_plugin``).

    Returns
    -------
    distributed.WorkerPlugin
    """
    from distributed.diagnostics.plugin import WorkerPlugin  # an optional dependency: imported when used

    class RetainFreedMemory(WorkerPlugin):
        name = "auvtrack-retain-freed-memory"
        idempotent = True

        def setup(self, worker):
            retain_freed_memory()

    return RetainFreedMemory()
