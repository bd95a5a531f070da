"""Thrust allocation: generalised force to thruster commands, ``u = B^+ tau_c`` (eq. 80)."""

from typing import NamedTuple

import numpy as np

from ..core.block import Block, BlockKernel
from ..core.jit import mat_vec, njit
from ..core.signals import check_finite, signal_labels
from ..plant.propulsion import clip_thrust

__all__ = ["allocator", "allocation_matrix", "saturate", "SATURATIONS", "Saturation", "AllocatorParams"]


def allocation_matrix(B, weights=None):
    """Weighted right pseudo-inverse ``W^-1 B^T (B W^-1 B^T)^-1`` of the 6 x n matrix ``B``.

    With ``weights=None`` (``W = I``) this is the paper's ``B^T (B B^T)^-1`` (eq. 80), the
    minimum-norm allocation. A larger weight makes a thruster work less.

    Parameters
    ----------
    B : ndarray, shape (6, n)
    weights : array_like, shape (n,), optional
        Positive thruster weights.

    Returns
    -------
    B_pinv : ndarray, shape (n, 6)
    """
    n = B.shape[1]
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"weights must be {n} positive finite numbers, one per thruster (got {weights!r})")
    W_inv = np.diag(1.0 / w)
    return W_inv @ B.T @ np.linalg.inv(B @ W_inv @ B.T)


@njit
def _scale(u, lo, hi):
    # Largest factor in (0, 1] that brings every thruster within its limits: the direction of
    # u, and so of the wrench B u, is kept.
    factor = 1.0
    for i in range(u.size):
        if u[i] > hi[i]:
            factor = min(factor, hi[i] / u[i])
        elif u[i] < lo[i]:
            factor = min(factor, lo[i] / u[i])
    return u * factor


@njit
def _no_saturation(u, lo, hi):
    return u.copy()


class AllocatorParams(NamedTuple):
    """The allocator's kernel constants."""

    B_pinv: np.ndarray      # n x 6 allocation matrix (80)
    u_min: np.ndarray       # thrust limits (N)
    u_max: np.ndarray


@njit
def _allocate_clip(t, x, tau_c, p):
    u = mat_vec(p.B_pinv, tau_c)                                # (80)
    return clip_thrust(u, p.u_min, p.u_max, u)


@njit
def _allocate_scale(t, x, tau_c, p):
    return _scale(mat_vec(p.B_pinv, tau_c), p.u_min, p.u_max)


@njit
def _allocate_none(t, x, tau_c, p):
    return mat_vec(p.B_pinv, tau_c)


class Saturation(NamedTuple):
    """One way of bringing thruster commands within their limits."""

    saturate: object        # saturate(u, u_min, u_max) -> u
    allocate: object        # the allocator's kernel: sat(B^+ tau_c)
    description: str


#: Saturation choices of :func:`allocator` and :func:`saturate`, one row each.
SATURATIONS = {
    "clip": Saturation(clip_thrust, _allocate_clip, "each thruster clipped to its limits, as the paper"),
    "scale": Saturation(_scale, _allocate_scale, "the whole vector scaled to fit: the wrench keeps its direction"),
    "none": Saturation(_no_saturation, _allocate_none, "no limits"),
}


def _saturation(mode):
    try:
        return SATURATIONS[mode]
    except KeyError:
        raise ValueError(f"saturation must be one of {sorted(SATURATIONS)} (got {mode!r})") from None


def saturate(u, u_min, u_max, mode="clip"):
    """Bring thruster commands within ``[u_min, u_max]``.

    Parameters
    ----------
    u : ndarray, shape (n,)
    u_min, u_max : ndarray, shape (n,)
        Limits (N); ``u_min < 0 < u_max`` for ``"scale"``.
    mode : {"clip", "scale", "none"}
        ``"clip"`` clips each thruster (the paper); ``"scale"`` multiplies the whole vector by
        the largest factor <= 1 that fits, so ``B u`` keeps its direction; ``"none"`` passes.

    Returns
    -------
    ndarray, shape (n,)
    """
    return _saturation(mode).saturate(np.asarray(u, dtype=float), np.asarray(u_min, dtype=float),
                                      np.asarray(u_max, dtype=float))


def allocator(vehicle, dt=0, name="allocator", weights=None, saturation="clip"):
    """Allocation block: ``tau_c`` in, thruster commands ``u = sat(B^+ tau_c)`` out (eq. 80).

    Parameters
    ----------
    vehicle : Vehicle
        Supplies ``B`` and the thrust limits.
    dt : float, optional
        0 (continuous) or the sample time (s); the block has no state.
    name : str, optional
    weights : array_like, shape (n,), optional
        Thruster weights of the weighted pseudo-inverse (see :func:`allocation_matrix`).
    saturation : {"clip", "scale", "none"}, optional
        See :func:`saturate`.

    Returns
    -------
    Block
        Input ``tau_c[0..5]`` (N, N m); output ``u[0..n-1]`` (N); feedthrough, no states. Its
        ``parameters``: ``vehicle``, ``B_pinv``, ``saturation``.
    """
    allocate = _saturation(saturation).allocate
    B_pinv = vehicle.B_pinv if weights is None else allocation_matrix(vehicle.B, weights)
    params = AllocatorParams(B_pinv, vehicle.u_min, vehicle.u_max)

    def output(t, x, tau_c, _):
        check_finite(name, "input tau_c", tau_c)
        return allocate(t, x, tau_c, params)

    return Block(None, output, inputs=signal_labels("tau_c", 6), outputs=signal_labels("u", vehicle.n_thrusters),
                 dt=dt, name=name, direct_feedthrough=True,
                 kernel=BlockKernel(allocate, None, params) if dt else None,
                 parameters={"vehicle": vehicle, "B_pinv": B_pinv, "saturation": saturation})
