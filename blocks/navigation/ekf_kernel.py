"""The model-based EKF's kernel: :func:`~auvtrack.blocks.navigation.estimators.estimator` ``(kind="ekf")``'s
update and output in compiled form, for the compiled loop.

The same filter as the block's Python path: the same process model (one Euler step of the
controller's nominal model, :func:`~auvtrack.plant.state_derivative`, with the acceleration
bias when augmented), its forward-difference Jacobian (:func:`process_jacobian`, which the
Python path calls too), the same per-group chi-square gate with its reset, the same wrapped angle
residuals and state layout. filterpy's ``ExtendedKalmanFilter`` update (Joseph form) and
prediction, which numba cannot compile, are :mod:`auvtrack.blocks.navigation.kalman`'s here; the
tests check the two step by step to 1e-9.
"""

from typing import NamedTuple

import numpy as np

from ...core.angles import wrapped
from ...core.jit import mat_mat, mat_vec, njit, spd_inverse
from ...plant.dynamics import Model, state_derivative
from .kalman import joseph_update

__all__ = ["EkfParams", "ekf_kernel_output", "ekf_kernel_update", "process_jacobian"]


class EkfParams(NamedTuple):
    """The EKF's kernel constants."""

    dt: float                    # s
    model: Model                 # the controller's nominal model
    B: np.ndarray                # (6, n) thrust configuration
    u_min: np.ndarray            # (n,) N
    u_max: np.ndarray            # (n,) N
    nx: int                      # 12, or 18 with the acceleration bias
    Q: np.ndarray                # (nx, nx) process noise per sample
    R_diag: np.ndarray           # (12,) measurement noise variances (inf: not measured)
    group_channels: np.ndarray   # (G, 12) int: each sensor group's channels, padded with -1
    group_size: np.ndarray       # (G,) int
    gated: bool                  # whether the groups are gated at all
    thresholds: np.ndarray       # (G,) the chi-square gate of each group
    gate_reset: int              # consecutive rejections after which a sample is taken anyway


@njit(inline="never")
def _predicted(x, tau, p):
    # one Euler step of the nominal model; the bias, when there is one, a random walk
    xdot = state_derivative(p.model, x[:12], tau, np.zeros(6))
    out = x.copy()
    for i in range(12):
        out[i] += p.dt * (xdot[i] + (x[6 + i] if i >= 6 and p.nx > 12 else 0.0))
    return out


@njit(inline="never")
def process_jacobian(x, tau, p):
    """The one-step prediction of ``x`` under the wrench ``tau`` (N, N m) and its forward-difference
    Jacobian ``F[:, i] = (f(x + h_i e_i) - f(x)) / h_i``, ``h_i = 1e-6 max(1, |x_i|)``:
    ``(x_next, F)``, for the kernel and the block's Python path.
    """
    nx = x.size
    fx0 = _predicted(x, tau, p)
    F = np.empty((nx, nx))
    for i in range(nx):
        h = 1e-6 * max(1.0, abs(x[i]))
        xp = x.copy()
        xp[i] += h
        F[:, i] = (_predicted(xp, tau, p) - fx0) / h
    return fx0, F


@njit
def _accepted_channels(z, x, P, gate_state, p):
    """The channels this step's update reads, after the gate (``gate_state`` updated in place:
    ``[streak (G), rejected (G), missing]``).
    """
    G = p.group_size.size
    idx = np.empty(12, dtype=np.int64)
    m = 0
    for gi in range(G):
        n = p.group_size[gi]
        ch = p.group_channels[gi, :n]
        present = 0
        for c in ch:
            present += np.isfinite(z[c])
        if present < n:
            gate_state[2 * G] += 1.0 if present > 0 else 0.0     # partly present: dropped whole
            continue
        if p.gated and gate_state[gi] < p.gate_reset:
            y = np.empty(n)
            S = np.empty((n, n))
            for a in range(n):
                y[a] = z[ch[a]] - x[ch[a]]
                if 3 <= ch[a] <= 5:
                    y[a] = wrapped(y[a])
                for b in range(n):
                    S[a, b] = P[ch[a], ch[b]] + (p.R_diag[ch[a]] if a == b else 0.0)
            if not y @ mat_vec(spd_inverse(S), y) <= p.thresholds[gi]:
                gate_state[G + gi] += 1.0
                gate_state[gi] += 1.0
                continue
        gate_state[gi] = 0.0
        idx[m:m + n] = ch
        m += n
    return idx[:m]


@njit(inline="never")
def ekf_kernel_update(t, xs, u, p):
    """The filter's next state: step ``k``'s measurements update the prior, then the nominal
    model predicts to ``k + 1`` with step ``k``'s commanded thrust. Inputs ``[eta_m, nu_m, u]``.
    """
    nx = p.nx
    n_filter = nx + nx * nx
    x = xs[:nx].copy()
    P = xs[nx:n_filter].copy().reshape(nx, nx)
    gate_state = xs[n_filter:].copy()
    z = u[:12]
    idx = _accepted_channels(z, x, P, gate_state, p)
    m = idx.size
    if m:
        H = np.zeros((m, nx))
        R = np.zeros((m, m))
        y = np.empty(m)
        for j in range(m):
            H[j, idx[j]] = 1.0
            R[j, j] = p.R_diag[idx[j]]
            y[j] = z[idx[j]] - x[idx[j]]
            if 3 <= idx[j] <= 5:
                y[j] = wrapped(y[j])
        _, dx, P = joseph_update(P, H, R, y, np.inf)         # the groups were gated above
        x = x + dx
    n_u = p.u_min.size
    tau = mat_vec(p.B, np.minimum(np.maximum(u[12:12 + n_u], p.u_min), p.u_max))
    fx0, F = process_jacobian(x, tau, p)
    P = mat_mat(mat_mat(F, P), F.T) + p.Q
    out = np.empty(xs.size)
    out[:nx] = fx0
    out[nx:n_filter] = (0.5 * (P + P.T)).ravel()
    out[n_filter:] = gate_state
    return out


@njit
def ekf_kernel_output(t, xs, u, p):
    """``[eta_hat, nu_hat]``: the estimate's first 12 states."""
    return xs[:12].copy()
