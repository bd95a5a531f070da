"""The fixed-step integrators, each written once: classic fourth-order Runge-Kutta (scipy's
``rk_step`` pattern) and the forward-Euler update of a digital controller's states.

``f(t, x, args, out)`` writes ``x_dot`` into ``out``; the stages are evaluated at
``t, t + h/2, t + h/2, t + h``, so a time-varying right-hand side keeps fourth order. The plant
(compiled, with its model and held inputs as ``args``), the first-order demo and any block of
a user call the same function: :func:`rk4` runs it compiled when ``f`` is a numba function and
as Python otherwise.
"""

import numpy as np

from .jit import JIT_ENABLED, njit

__all__ = ["rk4", "rk4_step", "euler_step", "RK4_C", "RK4_A"]

#: The classic tableau (Butcher, 2016, eq. 235a): stage times ``t + C[j] h``, stage ``j`` from
#: ``x + A[j] h k[j-1]``; the step is ``x + h (k1 + 2 k2 + 2 k3 + k4) / 6``.
RK4_C = (0.0, 0.5, 0.5, 1.0)
RK4_A = (0.0, 0.5, 0.5, 1.0)


@njit
def rk4_step(f, t, x, h, substeps, args, out):
    """Advance ``x_dot = f(t, x)`` from ``t`` by ``h`` in ``substeps`` RK4 steps.

    Parameters
    ----------
    f : callable
        ``f(t, x, args, out)``: writes ``x_dot`` (same shape as ``x``) into ``out``.
    t : float
        Start time (s).
    x : ndarray, shape (n,)
    h : float
        Total step (s).
    substeps : int
    args : tuple
        Passed to ``f`` unchanged (a model, inputs held over the step).
    out : ndarray, shape (n,)
        Where ``x(t + h)`` is written; must not be ``x``.

    Returns
    -------
    out : ndarray, shape (n,)
    """
    n = x.size
    out[:] = x
    dt = h / substeps
    work = np.empty((5, n))                # k1..k4 and the stage: one allocation
    k, stage = work[:4], work[4]
    for s in range(substeps):
        ts = t + s * dt
        stage[:] = out
        for j in range(4):                 # one call site: compiled once, not four times
            f(ts + RK4_C[j] * dt, stage, args, k[j])
            if j < 3:
                a = RK4_A[j + 1] * dt
                for i in range(n):
                    stage[i] = out[i] + a * k[j, i]
        for i in range(n):                 # the weights 1, 2, 2, 1 over 6
            out[i] = out[i] + (dt / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return out


def rk4(f, t, x, h, substeps=1, args=()):
    """:func:`rk4_step` from Python: compiled when ``f`` is a compiled (numba) function.

    Parameters
    ----------
    f : callable
        ``f(t, x, args, out)`` writing ``x_dot`` into ``out``.
    t, h : float
        Start time and step (s).
    x : array_like, shape (n,)
    substeps : int, optional
    args : tuple, optional

    Returns
    -------
    ndarray, shape (n,)
        ``x(t + h)``.
    """
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    step = rk4_step if JIT_ENABLED and hasattr(f, "py_func") else getattr(rk4_step, "py_func", rk4_step)
    return step(f, float(t), x, float(h), int(substeps), args, out)


@njit
def euler_step(x, x_dot, h, out=None):
    """``x + h x_dot``: one forward-Euler step (a digital controller's states over a sample).

    Parameters
    ----------
    x, x_dot : ndarray, shape (n,)
    h : float
        Step (s).
    out : ndarray, shape (n,), optional
        Where to write the result; may be ``x`` or ``x_dot`` itself (each entry is read
        before it is written).

    Returns
    -------
    ndarray, shape (n,)
    """
    if out is None:
        return x + h * x_dot
    for i in range(x.size):
        out[i] = x[i] + h * x_dot[i]
    return out
