"""External disturbance ``tau_d(t)`` as a source block."""

import numpy as np

from ..core.block import Block, BlockKernel
from ..core.signals import check_finite, signal_labels
from ..plant.disturbances import no_disturbance, paper_disturbance

__all__ = ["disturbance", "paper_disturbance", "no_disturbance"]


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
