import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import auvtrack
from auvtrack.core import signal_labels
from auvtrack.plant import restoring, state_derivative


def test_signals(odin):
    p = auvtrack.auv_plant(odin)
    assert p.input_labels == signal_labels("tau", 6) + signal_labels("tau_d", 6)
    assert p.output_labels == signal_labels("eta", 6) + signal_labels("nu", 6)
    assert p.state_labels == p.output_labels
    assert p.isctime() and auvtrack.auv_plant(odin, dt=0.01).isdtime()


def test_linearize_at_rest_equals_hand_jacobian(odin):
    p = auvtrack.auv_plant(odin)
    x0 = np.zeros(12)
    g0 = restoring(np.zeros(6), odin.weight, odin.buoyancy, odin.r_G, odin.r_B)
    u0 = np.concatenate((g0, np.zeros(6)))  # trim: tau = g(0) holds the vehicle at rest
    np.testing.assert_allclose(p._rhs(0, x0, u0), 0, atol=1e-12)
    lin = ct.linearize(p, x0, u0)

    W, B, zg = odin.weight, odin.buoyancy, odin.r_G[2]
    dg = np.zeros((6, 6))        # d g / d eta at rest, by hand from Fossen's g(eta)
    dg[1, 3] = -(W - B)          # sway from roll
    dg[0, 4] = W - B             # surge from pitch
    dg[3, 3] = zg * W            # restoring stiffness in roll  (z_G W - z_B B, z_B = 0)
    dg[4, 4] = zg * W            # ... and in pitch
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)        # kinematics: eta_dot = J(0) nu = nu
    A[6:, :6] = -odin.M_inv @ dg
    A[6:, 6:] = -odin.M_inv @ np.diag(odin.D_lin)
    Bm = np.zeros((12, 12))
    Bm[6:, :6] = odin.M_inv
    Bm[6:, 6:] = -odin.M_inv
    np.testing.assert_allclose(lin.A, A, atol=1e-6)
    np.testing.assert_allclose(lin.B, Bm, atol=1e-6)
    # the roll mode is stable: bottom-heavy
    assert np.all(np.linalg.eigvals(lin.A[np.ix_([3, 9], [3, 9])]).real < 0)


def _input(t):
    return np.array([30 * np.sin(0.5 * t), 20 * np.cos(0.3 * t), 15, 2 * np.sin(t), -3, 4 * np.cos(0.7 * t)])


@pytest.mark.parametrize("which", ["odin", "bluerov"])
def test_sampled_plant_follows_continuous(which, request):
    v = request.getfixturevalue(which)
    dt, T = 0.01, 10.0
    if which == "bluerov":
        scale = 0.1
    else:
        scale = 1.0
    t = np.arange(0, T + dt / 2, dt)
    U = np.array([np.concatenate((scale * _input(tk), 0.1 * scale * _input(tk)[::-1])) for tk in t]).T
    x0 = np.concatenate(([0, 0, 1, 0.1, -0.1, 0.2], np.zeros(6)))
    res = ct.input_output_response(auvtrack.auv_plant(v, dt=dt, substeps=1), t, U, x0)

    # reference: solve_ivp with a tight tolerance, input held over each sample as the sampled block does
    x, ref = x0.copy(), [x0]
    for k in range(t.size - 1):
        u = U[:, k]
        x = solve_ivp(lambda s, xx, u=u: state_derivative(v.model, xx, u[:6], u[6:]), (0, dt), x,
                      method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        ref.append(x)
    ref = np.array(ref).T
    assert np.max(np.abs(res.states - ref)) < 1e-6
    assert np.ptp(ref[:3], axis=1).max() > 0.5  # the input really moves the vehicle


def test_nan_input_is_reported(odin):
    p = auvtrack.auv_plant(odin, dt=0.01)
    u = np.zeros(12)
    u[2] = np.nan
    with pytest.raises(ValueError, match=r"plant.*tau, tau_d.*not finite at index \[2\]"):
        p._rhs(0, np.zeros(12), u)
    with pytest.raises(ValueError, match="state"):
        p._rhs(0, np.full(12, np.inf), np.zeros(12))


def test_plant_refuses_singular_pitch(odin):
    p = auvtrack.auv_plant(odin)
    x = np.zeros(12)
    x[4] = np.pi / 2
    with pytest.raises(auvtrack.KinematicSingularityError):
        p._rhs(0, x, np.zeros(12))


def test_bad_dt_and_substeps(odin):
    with pytest.raises(ValueError, match="dt"):
        auvtrack.auv_plant(odin, dt=-1)
    with pytest.raises(ValueError, match="substeps"):
        auvtrack.auv_plant(odin, dt=0.1, substeps=0)


def test_plant_step_is_the_one_rk4_on_the_state_derivative(odin, rng):
    # plant_step is core.rk4_step on eq. (29): checked against RK4 written out here, with NumPy
    from auvtrack.plant import plant_step

    def f(x, tau, tau_d):
        return state_derivative(odin.model, x, tau, tau_d)

    for substeps in (1, 3):
        x = np.r_[rng.normal(0, 0.5, 6), rng.normal(0, 0.3, 6)]
        tau, tau_d = rng.normal(0, 20, 6), rng.normal(0, 5, 6)
        h = 0.02 / substeps
        want = x.copy()
        for _ in range(substeps):
            k1 = f(want, tau, tau_d)
            k2 = f(want + 0.5 * h * k1, tau, tau_d)
            k3 = f(want + 0.5 * h * k2, tau, tau_d)
            k4 = f(want + h * k3, tau, tau_d)
            want = want + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_allclose(plant_step(odin.model, x, tau, tau_d, 0.02, substeps), want, rtol=1e-14,
                                   atol=1e-14)


def test_rk4_keeps_fourth_order_on_a_time_varying_right_hand_side():
    # x' = cos(t) x: x(t) = exp(sin t). Holding t fixed across the stages (the old first-order
    # plant's RK4) loses the order; the stages at t, t + h/2, t + h keep it: error ~ h^4
    from auvtrack.core import rk4

    def f(t, x, args, out):
        out[0] = np.cos(t) * x[0]
        return out

    errors = []
    for n in (20, 40, 80):
        h, x, t = 2.0 / n, np.array([1.0]), 0.0
        for _ in range(n):
            x = rk4(f, t, x, h)
            t += h
        errors.append(abs(x[0] - np.exp(np.sin(2.0))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.8), orders
