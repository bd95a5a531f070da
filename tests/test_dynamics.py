import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvtrack.plant import (
    J,
    body_acceleration,
    coriolis,
    coriolis_force,
    damping,
    model_forces,
    restoring,
    state_derivative,
)


def test_coriolis_is_skew_in_effect(odin, bluerov, rng):
    for v in (odin, bluerov):
        for _ in range(50):
            nu = rng.normal(size=6)
            C = coriolis(v.M, nu)
            assert abs(nu @ C @ nu) < 1e-10 * (1 + np.abs(C).max())
            np.testing.assert_allclose(C, -C.T, atol=1e-12)


def test_coriolis_force_is_the_matrix_times_nu(odin, bluerov, rng):
    for v in (odin, bluerov):
        for _ in range(20):
            nu = rng.normal(size=6)
            np.testing.assert_allclose(coriolis_force(v.M, nu), coriolis(v.M, nu) @ nu, rtol=1e-13, atol=1e-12)


def test_coriolis_is_C_RB_plus_C_A(odin, rng):
    nu = rng.normal(size=6)
    np.testing.assert_allclose(coriolis(odin.M, nu), coriolis(odin.M_RB, nu) + coriolis(odin.M_A, nu),
                               atol=1e-12)


def test_rigid_body_coriolis_matches_newton_euler(odin, rng):
    # Fossen's C_RB (eq. 3.46) against the Newton-Euler equations written out for a body with
    # its centre of gravity at r_G: m (v_dot + w x v + w_dot x r + w x (w x r)) = f.
    nu = rng.normal(size=6)
    v, w = nu[:3], nu[3:]
    m, r = odin.mass, odin.r_G
    I_o = odin.inertia
    f = m * (np.cross(w, v) + np.cross(w, np.cross(w, r)))
    mom = np.cross(w, I_o @ w) + m * np.cross(r, np.cross(w, v))
    np.testing.assert_allclose(coriolis(odin.M_RB, nu) @ nu, np.concatenate((f, mom)), atol=1e-10)


def _conservative(v):
    """The vehicle without damping and with restoring forces cancelling (W = B, r_B = r_G)."""
    return dataclasses.replace(v, D_lin=np.zeros(6), D_quad=np.zeros(6),
                               buoyancy=v.mass * v.g, r_B=v.r_G)


@pytest.mark.parametrize("which", ["odin", "bluerov"])
def test_kinetic_energy_conserved_without_damping(which, request):
    v = _conservative(request.getfixturevalue(which))
    x0 = np.concatenate((np.zeros(6), [0.5, -0.3, 0.2, 0.4, -0.2, 0.6]))
    sol = solve_ivp(lambda t, x: state_derivative(v.model, x, np.zeros(6), np.zeros(6)), (0, 20), x0,
                    rtol=1e-11, atol=1e-12, method="DOP853", dense_output=True)
    E = np.array([0.5 * x[6:] @ v.M @ x[6:] for x in sol.sol(np.linspace(0, 20, 200)).T])
    assert np.max(np.abs(E - E[0])) < 1e-8 * E[0]
    # not trivially constant: the velocities really change (Coriolis exchanges energy)
    assert np.ptp(sol.y[6:], axis=1).max() > 0.05


def test_kinetic_energy_decreases_with_damping(odin):
    v = dataclasses.replace(odin, buoyancy=odin.mass * odin.g, r_B=odin.r_G)
    x0 = np.concatenate((np.zeros(6), [0.5, -0.3, 0.2, 0.4, -0.2, 0.6]))
    sol = solve_ivp(lambda t, x: state_derivative(v.model, x, np.zeros(6), np.zeros(6)), (0, 20), x0,
                    rtol=1e-10, atol=1e-12, t_eval=np.linspace(0, 20, 400))
    E = np.array([0.5 * x[6:] @ v.M @ x[6:] for x in sol.y.T])
    assert np.all(np.diff(E) < 0)
    assert E[-1] < 0.05 * E[0]


def test_restoring_upright_is_net_buoyancy_only(odin):
    g = restoring(np.zeros(6), odin.weight, odin.buoyancy, odin.r_G, odin.r_B)
    np.testing.assert_allclose(g, [0, 0, -(odin.weight - odin.buoyancy), 0, 0, 0], atol=1e-12)


def test_restoring_moment_rights_a_bottom_heavy_vehicle(odin):
    # rolled by +phi, the bottom-heavy ODIN feels g4 > 0, i.e. a moment -g4 that rolls it back
    g = restoring(np.array([0, 0, 0, 0.2, 0, 0]), odin.weight, odin.buoyancy, odin.r_G, odin.r_B)
    assert g[3] == pytest.approx(odin.r_G[2] * odin.weight * np.sin(0.2))


def test_disturbance_enters_with_the_sign_of_eq_29(odin):
    # M nu_dot + ... + tau_d = tau: equal tau and tau_d cancel exactly
    x = np.concatenate((np.zeros(6), np.zeros(6)))
    tau = np.array([10.0, -3, 2, 1, 0.5, -1])
    a = state_derivative(odin.model, x, tau, tau)
    b = state_derivative(odin.model, x, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(a, b, atol=1e-12)
    c = state_derivative(odin.model, x, np.zeros(6), tau)
    np.testing.assert_allclose(c[6:] - b[6:], -odin.M_inv @ tau, atol=1e-12)


def test_model_forces_and_state_derivative_are_eq_29_term_by_term(odin, bluerov, rng):
    # the fused kernels (no intermediate arrays) against eq. (29) written with the matrices
    for v in (odin, bluerov):
        for _ in range(20):
            eta, nu = rng.normal(size=6), rng.normal(size=6)
            tau, tau_d = rng.normal(size=6) * 50, rng.normal(size=6) * 5
            n = coriolis(v.M, nu) @ nu + damping(nu, v.D_lin, v.D_quad) * nu + restoring(
                eta, v.weight, v.buoyancy, v.r_G, v.r_B)
            np.testing.assert_allclose(model_forces(v.model, eta, nu), n, rtol=1e-12, atol=1e-9)
            nu_dot = np.linalg.solve(v.M, tau - tau_d - n)
            np.testing.assert_allclose(body_acceleration(v.model, eta, nu, tau, tau_d), nu_dot, rtol=1e-9, atol=1e-9)
            out = np.full(12, np.nan)
            state_derivative(v.model, np.r_[eta, nu], tau, tau_d, out)
            np.testing.assert_allclose(out, np.r_[J(eta) @ nu, nu_dot], rtol=1e-9, atol=1e-9)
