"""A strictly convex quadratic program with box constraints, by a primal active-set method.

    minimise  q(x) = 1/2 x^T H x - f^T x    subject to  lo <= x <= hi,    H symmetric positive definite

This is bounded-variable least squares (Stark & Parker, *Comput. Stat.* 10, 1995) in its
normal-equation form: ``min ||A x - b||^2`` is ``H = A^T A``, ``f = A^T b``. Written here
rather than called from scipy (``scipy.optimize.lsq_linear``, against which it is tested to
1e-8) so that it compiles into a sampled allocator's kernel: for the handful of variables of a
thruster allocation it takes a few microseconds, with no allocation beyond the working arrays.

The method: start from the unconstrained minimiser clipped to the box, the clipped variables
held at their bounds; then repeat (1) minimise over the free variables with the others held,
(2) if that point leaves the box, step towards it until the first variable reaches a bound and
hold that one, (3) else release the held variable whose multiplier has the wrong sign (the one
whose gradient points most into the box), until none has: the KKT point, which for a positive
definite ``H`` is the unique minimiser. Each step lowers ``q``, so the working sets never repeat.
"""

import numpy as np

from .jit import njit

__all__ = ["box_qp"]


@njit
def _solve_free(H, f, x, free):
    # minimise q over the free variables, the others held at x: H_FF x_F = f_F - H_FH x_H
    idx = np.nonzero(free)[0]
    k = idx.size
    out = x.copy()
    if k == 0:
        return out
    M = np.empty((k, k))
    r = np.empty(k)
    for a in range(k):
        i = idx[a]
        r[a] = f[i]
        for j in range(x.size):
            if not free[j]:
                r[a] -= H[i, j] * x[j]
        for c in range(k):
            M[a, c] = H[i, idx[c]]
    sol = np.linalg.solve(M, r)
    for a in range(k):
        out[idx[a]] = sol[a]
    return out


# called, not inlined (core.jit.njit): an iterative solve costs far more than a call, and each
# kernel that inlined it compiled the whole solver again
@njit(inline="never")
def box_qp(H, f, lo, hi, tol=1e-12, max_iter=200):
    """The minimiser of ``1/2 x^T H x - f^T x`` over ``lo <= x <= hi``.

    Parameters
    ----------
    H : ndarray, shape (n, n)
        Symmetric positive definite.
    f : ndarray, shape (n,)
    lo, hi : ndarray, shape (n,)
        Bounds, ``lo <= hi`` (equal, or within 1e-12 relative: the variable is fixed).
    tol : float, optional
        Multiplier tolerance, relative to the gradient's scale.
    max_iter : int, optional

    Returns
    -------
    x : ndarray, shape (n,)
    """
    n = f.size
    x = np.linalg.solve(H, f)
    free = np.ones(n, dtype=np.bool_)
    for j in range(n):                           # clip, and hold what was clipped
        if x[j] <= lo[j]:
            x[j], free[j] = lo[j], False
        elif x[j] >= hi[j]:
            x[j], free[j] = hi[j], False
    scale = 1.0
    for j in range(n):
        scale = max(scale, abs(f[j]))
    for _ in range(max_iter):
        cand = _solve_free(H, f, x, free)
        alpha, block = 1.0, -1
        for j in range(n):                       # the first bound on the way to cand
            if free[j]:
                if cand[j] > hi[j] and cand[j] - x[j] > 0:
                    a = (hi[j] - x[j]) / (cand[j] - x[j])
                    if a < alpha:
                        alpha, block = a, j
                elif cand[j] < lo[j] and cand[j] - x[j] < 0:
                    a = (lo[j] - x[j]) / (cand[j] - x[j])
                    if a < alpha:
                        alpha, block = a, j
        if block >= 0:                           # leave the free ones on the segment, hold the blocker
            for j in range(n):
                if free[j]:
                    x[j] = x[j] + alpha * (cand[j] - x[j])
            x[block] = hi[block] if cand[block] > hi[block] else lo[block]
            free[block] = False
            continue
        x = cand
        worst, release = tol * scale, -1         # KKT: release the held variable with the wrong sign
        for j in range(n):
            if not free[j] and hi[j] - lo[j] > 1e-12 * (1.0 + abs(lo[j]) + abs(hi[j])):   # else fixed
                g = -f[j]
                for c in range(n):
                    g += H[j, c] * x[c]
                wrong = -g if x[j] <= lo[j] else g        # at lo: g >= 0 is right; at hi: g <= 0
                if wrong > worst:
                    worst, release = wrong, j
        if release < 0:
            return x
        free[release] = True
    return x
