"""Optional compilation of the model and control-law kernels with numba.

The physics (:mod:`.kinematics`, :mod:`.dynamics`) and the control law are written once, as
functions of plain arrays, floats and named tuples that both CPython and numba's ``nopython``
mode run. :func:`njit` compiles them when numba is installed (``pip install "auvtrack[fast]"``)
and leaves them as ordinary Python functions when it is not, or when the environment sets
``NUMBA_DISABLE_JIT=1`` (numba's own switch, which the tests use to check that both give the
same numbers). Compiled code is cached on disk next to the sources (``cache=True``), so a
process pays the compilation once per installation, not once per run.

Compiled kernels raise exceptions with fixed messages only (a numba restriction); the blocks
that call them check their inputs first and name the block and the index in their own errors.
"""

import os
from typing import NamedTuple

import numpy as np

__all__ = ["njit", "JIT_ENABLED", "mat_vec", "mat_mat", "BlockKernel"]

try:
    import numba as _numba
except ImportError:  # the pure-Python fallback: same functions, slower
    _numba = None

#: True when the kernels are compiled (numba importable and not disabled).
JIT_ENABLED = _numba is not None and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def njit(fn):
    """Compile ``fn`` in numba's nopython mode (cached on disk), or return it unchanged.

    ``error_model="numpy"``: a division by zero gives inf or NaN as in NumPy instead of
    raising, so the compiled and the Python kernels agree on every input.
    """
    if _numba is None:
        return fn
    return _numba.njit(cache=True, error_model="numpy")(fn)


def _mat_vec_loops(A, x):
    n, m = A.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += A[i, j] * x[j]
        out[i] = acc
    return out


def _mat_vec_numpy(A, x):
    return A @ x


def _mat_mat_loops(A, B):
    out = np.empty((A.shape[0], B.shape[1]))
    for j in range(B.shape[1]):
        out[:, j] = _mat_vec_loops(A, B[:, j])
    return out


def _mat_mat_numpy(A, B):
    return A @ B


#: ``mat_vec(A, x) = A @ x``. Compiled, a plain loop: BLAS costs about a microsecond a call on
#: the 3x3 and 6x6 matrices of a vehicle model, the loop a few nanoseconds. In Python, NumPy.
mat_vec = njit(_mat_vec_loops) if JIT_ENABLED else _mat_vec_numpy
_mat_vec_loops = mat_vec if JIT_ENABLED else _mat_vec_loops   # what _mat_mat_loops calls, compiled
#: ``mat_mat(A, B) = A @ B``, the same way.
mat_mat = njit(_mat_mat_loops) if JIT_ENABLED else _mat_mat_numpy


class BlockKernel(NamedTuple):
    """A sampled block's functions in compilable form, for :func:`auvtrack.stepper.fused_response`.

    The block's own ``outfcn`` and ``updfcn`` call these same functions (after checking their
    inputs), so a diagram composed from kernels computes what the diagram of blocks does.
    Each function takes ``(t, x, u, params)`` with ``params`` the tuple below.

    Attributes
    ----------
    output : callable
        ``output(t, x, u, params) -> y``; with ``params`` None, a source's ``output(t) -> y``.
    update : callable or None
        ``update(t, x, u, params) -> x_next``; None for a block without states.
    params : tuple or None
        The block's constant arrays and numbers.
    output_update : callable or None
        ``output_update(t, x, u, params) -> (y, x_next)`` in one evaluation, for a block whose
        output and update share their work (the controller); None otherwise.
    """

    output: object
    update: object
    params: tuple
    output_update: object = None
