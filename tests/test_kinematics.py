import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvtrack.plant import (
    J1,
    J2,
    THETA_MARGIN,
    J,
    J_dot,
    J_dot_times,
    J_inv,
    J_inv_times,
    J_times,
    KinematicSingularityError,
    skew,
)


def random_eta(rng):
    eta = rng.uniform(-np.pi, np.pi, 6)
    eta[4] = rng.uniform(-1.4, 1.4)
    return eta


def test_J1_is_the_ZYX_rotation(rng):
    for _ in range(50):
        phi, theta, psi = random_eta(rng)[3:]
        R = J1(phi, theta, psi)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
        np.testing.assert_allclose(R, ref, atol=1e-14)


def test_J2_maps_body_rates_to_euler_rates(rng):
    # Euler-angle rates from a finite difference of the attitude of R(t) = R0 expm(S(w) t)
    from scipy.linalg import expm

    phi, theta, psi = 0.3, -0.4, 1.1
    w = np.array([0.2, -0.1, 0.3])
    h = 1e-6
    R0 = J1(phi, theta, psi)
    angles = [Rotation.from_matrix(R0 @ expm(skew(w) * s)).as_euler("ZYX")[::-1] for s in (-h, h)]
    rates = (angles[1] - angles[0]) / (2 * h)
    np.testing.assert_allclose(J2(phi, theta) @ w, rates, rtol=1e-6)


def test_J_inv_is_the_inverse(rng):
    for _ in range(20):
        eta = random_eta(rng)
        np.testing.assert_allclose(J_inv(eta) @ J(eta), np.eye(6), atol=1e-12)


def test_J_dot_matches_central_difference_along_motion(rng):
    for _ in range(20):
        eta, nu = random_eta(rng), rng.normal(size=6)
        h = 1e-6
        eta_dot = J(eta) @ nu
        fd = (J(eta + h * eta_dot) - J(eta - h * eta_dot)) / (2 * h)
        np.testing.assert_allclose(J_dot(eta, nu), fd, atol=1e-7)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2, np.pi / 2 - 0.5 * THETA_MARGIN,
                                   -np.pi / 2 + 0.9 * THETA_MARGIN])
def test_singular_pitch_is_refused(theta):
    eta = np.array([0, 0, 0, 0.1, theta, 0.2])
    for f in (lambda: J(eta), lambda: J_inv(eta), lambda: J_dot(eta, np.ones(6)), lambda: J_times(eta, np.ones(6)),
              lambda: J_inv_times(eta, np.ones(6)), lambda: J_dot_times(eta, np.ones(6), np.ones(6))):
        with pytest.raises(KinematicSingularityError, match="theta"):
            f()


def test_pitch_just_outside_margin_is_finite():
    eta = np.array([0, 0, 0, 0.1, np.pi / 2 - 2 * THETA_MARGIN, 0.2])
    assert np.all(np.isfinite(J(eta)))


def test_nan_pitch_is_refused():
    with pytest.raises(ValueError, match="finite"):
        J(np.array([0, 0, 0, 0, np.nan, 0]))


def test_the_products_equal_the_matrices_times_the_vector(rng):
    # J_times and friends apply the matrices' entries without forming them: the loop's path
    for _ in range(50):
        eta, nu, v = random_eta(rng), rng.normal(size=6), rng.normal(size=6)
        np.testing.assert_allclose(J_times(eta, v), J(eta) @ v, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(J_inv_times(eta, v), J_inv(eta) @ v, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(J_dot_times(eta, nu, v), J_dot(eta, nu) @ v, rtol=1e-12, atol=1e-12)


def test_out_receives_the_result_and_the_inputs_are_untouched(rng):
    eta, nu, v = random_eta(rng), rng.normal(size=6), rng.normal(size=6)
    before = (eta.copy(), nu.copy(), v.copy())
    for f, want in ((lambda o: J_times(eta, v, o), J(eta) @ v), (lambda o: J_inv_times(eta, v, o), J_inv(eta) @ v),
                    (lambda o: J_dot_times(eta, nu, v, o), J_dot(eta, nu) @ v)):
        out = np.full(6, np.nan)
        f(out)
        np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-12)
    M = np.full((6, 6), np.nan)
    J(eta, M)
    np.testing.assert_array_equal(M, J(eta))                 # the zero blocks are written too
    R = np.full((3, 3), np.nan)
    np.testing.assert_array_equal(J1(*eta[3:], R), R)
    np.testing.assert_array_equal(R, J1(*eta[3:]))
    for a, b in zip(before, (eta, nu, v), strict=True):
        np.testing.assert_array_equal(a, b)
