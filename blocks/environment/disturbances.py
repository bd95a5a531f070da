"""External disturbance ``tau_d(t)`` as a source block."""

import numpy as np

from ...core.block import Block, BlockKernel, kernel_block
from ...core.signals import check_finite, signal_labels
from ...plant.disturbances import Sinusoids, no_disturbance, paper_disturbance, sinusoids_output

__all__ = ["disturbance", "sinusoidal_disturbance", "paper_disturbance", "no_disturbance"]


def disturbance(func=paper_disturbance, dt=0, name="disturbance"):
    """A source block whose output ``tau_d[0..5]`` is ``func(t)``.

    Parameters
    ----------
    func : callable, optional
        ``func(t) -> array of shape (6,)`` (N, N m); defaults to
        :func:`~auvtrack.plant.paper_disturbance`.
    dt : float, optional
        0 (continuous) or the sample time (s): a sampled block holds ``func(t_k)``.
    name : str, optional

    Returns
    -------
    Block
        No inputs; output ``tau_d[0..5]``. Sampled, with a ``kernel`` when ``func`` is a
        compiled (numba) function, as :func:`paper_disturbance` and :func:`no_disturbance`
        are; a plain Python function runs in the Python paths (``simulate(method="fused")``),
        and ``method="compiled"`` names this block as the one without a kernel.
    """
    if not callable(func):
        raise ValueError(f"func must be a callable func(t) -> 6 numbers (got {func!r})")

    def output(t, x, u, params):
        tau_d = np.asarray(func(t), dtype=float)
        if tau_d.shape != (6,):
            raise ValueError(f"block '{name}': func(t) must return 6 numbers (got shape {tau_d.shape})")
        check_finite(name, "output tau_d", tau_d)
        return tau_d

    compiled = dt and hasattr(func, "py_func")               # a numba dispatcher: a compiled func(t)
    return Block(None, output, inputs=0, outputs=signal_labels("tau_d", 6), dt=dt, name=name,
                 direct_feedthrough=False, kernel=BlockKernel(func, None, None) if compiled else None,
                 parameters={"func": func})


def sinusoidal_disturbance(sinusoids, dt=0, name="disturbance"):
    """A source block ``tau_d,i(t) = bias_i + amplitude_i sin(omega_i t + phase_i)``.

    Unlike :func:`disturbance`, whose function's constants are fixed when it is compiled, the
    sinusoids are the kernel's parameters, so one compiled loop serves every amplitude,
    frequency and phase (the campaigns' disturbance factors).

    Parameters
    ----------
    sinusoids : Sinusoids
        E.g. :func:`~auvtrack.plant.disturbances.paper_sinusoids` (the paper's, varied).
    dt : float, optional
        0 (continuous) or the sample time (s).
    name : str, optional

    Returns
    -------
    Block
        No inputs; output ``tau_d[0..5]``; a kernel when sampled.
    """
    if not isinstance(sinusoids, Sinusoids):
        raise ValueError(f"sinusoids must be a Sinusoids (got {type(sinusoids).__name__})")
    p = Sinusoids(*(np.array(a, dtype=float).reshape(6) for a in sinusoids))
    for field, values in zip(Sinusoids._fields, p, strict=True):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"block '{name}': sinusoids.{field} must be finite (got {values})")
    return kernel_block(sinusoids_output, None, p, inputs=0, outputs=signal_labels("tau_d", 6), dt=dt, name=name,
                        direct_feedthrough=False, parameters={"sinusoids": p})
