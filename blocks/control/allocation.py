"""Thrust allocation: generalised force to thruster commands, ``u = B^+ tau_c`` (eq. 80).

Beside the paper's pseudo-inverse (clipped, or scaled to keep the wrench's direction), a
constrained allocation, ``saturation="constrained"``:

    min_u  ||W_tau (B_h u - tau_c)||^2 + eps ||u||^2     subject to  u_min <= u <= u_max

with ``B_h = B diag(health)``: a failed (or stuck) thruster's column is zero and its command
held at 0, a weakened one's column scaled, a reversed one's negated. Whenever the minimum-norm
exact solution (the pseudo-inverse of ``B_h``; of ``B``, eq. 80, when all are healthy) is within
the limits it is the answer, as it is; otherwise the bounded least-squares problem is solved by
:func:`auvtrack.core.box_qp.box_qp`. Without ``fault_aware`` the allocator assumes every thruster
is healthy; with it, it reads ``health[0..n-1]`` from the thrusters block.
"""

from typing import NamedTuple

import numpy as np

from ...core.block import kernel_block
from ...core.box_qp import box_qp
from ...core.jit import mat_vec, njit
from ...core.signals import signal_labels
from ...plant.propulsion import clip_thrust, thrust_limits

__all__ = ["allocator", "allocation_matrix", "saturate", "SATURATIONS", "Saturation", "AllocatorParams",
           "ConstrainedAllocatorParams", "constrained_allocation"]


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


class ConstrainedAllocatorParams(NamedTuple):
    """The constrained allocator's kernel constants."""

    B: np.ndarray           # 6 x n
    B_pinv: np.ndarray      # n x 6, eq. (80)
    u_min: np.ndarray       # limits (N)
    u_max: np.ndarray
    w_tau: np.ndarray       # (6,) weights of the wrench error
    eps: float              # weight of the thrust norm


@njit
def _spd_solve(G, b):
    # G y = b by Cholesky for a symmetric positive semi-definite G; an empty array if G is
    # (numerically) singular: a 6 x 6 in a few hundred flops, where cond() costs an SVD
    m = b.size
    L = np.zeros((m, m))
    tiny = 1e-12 * max(1.0, np.trace(G))
    for i in range(m):
        for j in range(i + 1):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if acc <= tiny:
                    return np.zeros(0)
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    y = np.empty(m)
    for i in range(m):                       # L z = b, then L^T y = z
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, m):
            acc -= L[k, i] * y[k]
        y[i] = acc / L[i, i]
    return y


# called, not inlined: the allocator blocks' two kernels and a direct call share one compile
@njit(inline="never")
def constrained_allocation(tau_c, health, p):
    """The constrained allocation of ``tau_c`` (N, N m) with thruster ``health`` (module text).

    Returns
    -------
    u : ndarray, shape (n,)
        Thruster commands (N), within the limits; 0 for a thruster of health 0.
    """
    n = health.size
    healthy = True
    for j in range(n):
        if health[j] != 1.0:
            healthy = False
    if healthy:
        u = mat_vec(p.B_pinv, tau_c)                              # (80)
    else:
        Bh = p.B * health.reshape(1, n)
        y = _spd_solve(Bh @ Bh.T, tau_c)
        u = Bh.T @ y if y.size else np.full(n, np.inf)          # inf: do not span 6 DOF, go to the QP
    inside = True
    for j in range(n):
        if u[j] < p.u_min[j] or u[j] > p.u_max[j] or (health[j] == 0.0 and u[j] != 0.0):
            inside = False
    if inside:
        return u
    Bw = (p.B * health.reshape(1, n)) * p.w_tau.reshape(6, 1)
    H = Bw.T @ Bw + p.eps * np.eye(n)
    f = Bw.T @ (p.w_tau * tau_c)
    lo, hi = p.u_min.copy(), p.u_max.copy()
    for j in range(n):
        if health[j] == 0.0:
            lo[j], hi[j] = 0.0, 0.0
    return box_qp(H, f, lo, hi)


@njit
def _allocate_constrained(t, x, tau_c, p):
    return constrained_allocation(tau_c, np.ones(p.B.shape[1]), p)


@njit
def _allocate_fault_aware(t, x, inp, p):
    return constrained_allocation(inp[:6], inp[6:], p)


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
    "constrained": Saturation(None, _allocate_constrained,
                              "bounded least squares: the smallest wrench error within the limits"),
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
    sat = _saturation(mode).saturate
    if sat is None:
        raise ValueError(f"saturation {mode!r} allocates a wrench, it does not saturate a thrust vector: use "
                         "allocator(vehicle, saturation=...) or constrained_allocation()")
    return sat(np.asarray(u, dtype=float), np.asarray(u_min, dtype=float), np.asarray(u_max, dtype=float))


def allocator(vehicle, dt=0, name="allocator", weights=None, saturation="clip", fault_aware=False, dynamics=False,
              tau_weights=None, eps=1e-6):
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
    saturation : {"clip", "scale", "none", "constrained"}, optional
        See :func:`saturate`; ``"constrained"``: the bounded least squares of the module text.
    fault_aware : bool, optional
        ``"constrained"`` only: also read ``health[0..n-1]`` (the thrusters block's).
    dynamics : bool, optional
        Allocate within the vehicle file's ``[thruster_model]`` limits (asymmetric), as the
        thrusters block with ``dynamics=True`` applies them.
    tau_weights : array_like, shape (6,), optional
        ``W_tau`` (default ones); ``"constrained"`` only.
    eps : float, optional
        Weight of ``||u||^2``; ``"constrained"`` only.

    Returns
    -------
    Block
        Input ``tau_c[0..5]`` (N, N m) (and ``health``); output ``u[0..n-1]`` (N); feedthrough,
        no states. Its ``parameters``: ``vehicle``, ``B_pinv``, ``saturation``, ``fault_aware``.
    """
    if saturation == "constrained" or fault_aware:
        return _constrained_allocator(vehicle, dt, name, weights, saturation, fault_aware, dynamics, tau_weights,
                                      eps)
    allocate = _saturation(saturation).allocate
    B_pinv = vehicle.B_pinv if weights is None else allocation_matrix(vehicle.B, weights)
    params = AllocatorParams(B_pinv, vehicle.u_min, vehicle.u_max)
    return kernel_block(allocate, None, params, inputs=signal_labels("tau_c", 6),
                        outputs=signal_labels("u", vehicle.n_thrusters), dt=dt, name=name, direct_feedthrough=True,
                        finite_input="input tau_c",
                        parameters={"vehicle": vehicle, "B_pinv": B_pinv, "saturation": saturation})


def _constrained_allocator(vehicle, dt, name, weights, saturation, fault_aware, dynamics, tau_weights, eps):
    if saturation != "constrained":
        raise ValueError(f"fault_aware=True needs saturation='constrained' (got {saturation!r})")
    if weights is not None:
        raise ValueError("saturation='constrained' weighs the wrench error (tau_weights=), not the thrusters")
    n = vehicle.n_thrusters
    u_min, u_max = thrust_limits(vehicle, dynamics)
    w = np.ones(6) if tau_weights is None else np.asarray(tau_weights, dtype=float)
    if w.shape != (6,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"tau_weights must be 6 positive numbers (got {tau_weights!r})")
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a positive number (got {eps!r})")
    params = ConstrainedAllocatorParams(np.asarray(vehicle.B, float), np.asarray(vehicle.B_pinv, float), u_min,
                                        u_max, w, float(eps))
    allocate = _allocate_fault_aware if fault_aware else _allocate_constrained
    inputs = signal_labels("tau_c", 6) + (signal_labels("health", n) if fault_aware else [])
    return kernel_block(allocate, None, params, inputs=inputs, outputs=signal_labels("u", n), dt=dt, name=name,
                        direct_feedthrough=True,
                        finite_input="input [tau_c, health]" if fault_aware else "input tau_c",
                        parameters={"vehicle": vehicle, "B_pinv": vehicle.B_pinv, "saturation": saturation,
                                    "fault_aware": fault_aware})
