"""Compiled Kalman algebra, written once for the filters' kernels.

:func:`joseph_update` is filterpy's ``KalmanFilter.update`` (its Joseph form of the covariance)
on a gated innovation. The inertial filter's kernel
(:mod:`.ins_kernel`) and the model EKF's kernel (:mod:`.ekf_kernel`) call it; filterpy stays the
Python paths' update, and the tests check the kernels against it step by step.
"""

import numpy as np

from ...core.jit import mat_mat, mat_vec, njit, spd_inverse

__all__ = ["joseph_update"]


@njit(inline="never")
def joseph_update(P, H, R, residual, threshold):
    """A Kalman measurement update in Joseph form, if the innovation passes its gate.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The prior covariance.
    H : ndarray, shape (m, n)
        The measurement matrix.
    R : ndarray, shape (m, m)
        The measurement noise covariance.
    residual : ndarray, shape (m,)
        The innovation ``z - h(x)``, in the measurement's units.
    threshold : float
        The gate: the update is made when the normalised innovation squared is at most this
        (``inf``: always; a NaN NIS passes too, since a comparison with NaN is false).

    Returns
    -------
    nis : float
        The normalised innovation squared ``r^T S^-1 r``, ``S = H P H^T + R``.
    dx : ndarray, shape (n,)
        The correction ``K r`` to add to the state (zeros when refused).
    P : ndarray, shape (n, n)
        The posterior ``(I - K H) P (I - K H)^T + K R K^T`` (the prior when refused).
    """
    PHT = mat_mat(P, H.T)
    S_inv = spd_inverse(mat_mat(H, PHT) + R)
    nis = residual @ mat_vec(S_inv, residual)
    if nis > threshold:
        return nis, np.zeros(P.shape[0]), P
    K = mat_mat(PHT, S_inv)
    dx = mat_vec(K, residual)
    I_KH = np.eye(P.shape[0]) - mat_mat(K, H)
    return nis, dx, mat_mat(mat_mat(I_KH, P), I_KH.T) + mat_mat(mat_mat(K, R), K.T)

