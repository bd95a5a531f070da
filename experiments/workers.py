"""How a worker process that flies runs (of a campaign, a tuning trial, the benchmark) starts.

A run allocates about 12 MB of arrays and frees them: the compiled loop's record of every
step and the signals its metrics read. glibc's allocator hands each array of more than
128 KiB to the kernel as fresh pages (``mmap``) and gives them back when it is freed, so every
run paid some 3,000 page faults, a fifth of its time. A worker keeps what it frees instead
(:func:`retain_freed_memory`): the next run's arrays reuse the same pages.

Only processes auvtrack starts for flying runs do this (its process pools and its own Dask
``LocalCluster``), never the caller's process or the workers of someone else's cluster.
"""

import ctypes
import signal

__all__ = ["retain_freed_memory", "start_worker", "retain_freed_memory_plugin", "MMAP_THRESHOLD_BYTES",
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
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(_M_TRIM_THRESHOLD,
                                                                                  TRIM_THRESHOLD_BYTES))


def start_worker():
    """A process pool's initializer: the worker ignores Ctrl-C (the client stops the work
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
