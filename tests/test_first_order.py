import control as ct
import numpy as np
import pytest

from auvtrack.blocks.control.first_order import anitsmc_first_order, convergence_time, first_order_plant
from auvtrack.sim import simulate

ALPHA, P1, P2, B = 0.5, 5, 3, 2.0


def f_hat(x):
    return -x + 0.5 * np.sin(x)


def _loop(Ts, f_true, h0=(1e-9,) * 3, rho=(1e-9,) * 3, boundary_layer=None, on_manifold=False):
    ref = ct.nlsys(None, lambda t, x, u, p: np.array([np.sin(t), np.cos(t)]), inputs=0,
                   outputs=["x_d", "x_d_dot"], dt=Ts, name="reference")
    ctrl = anitsmc_first_order(f_hat, B, alpha=ALPHA, p1=P1, p2=P2, rho=rho, h0=h0,
                               boundary_layer=boundary_layer, on_manifold=on_manifold, dt=Ts)
    plant = first_order_plant(f_true, B, dt=Ts, substeps=2)
    return ctrl, ct.interconnect([ref, ctrl, plant], inplist=[], outlist=["x", "x_d", "u"])


def test_error_reaches_zero_in_the_time_of_eq_25():
    Ts, x0 = 1e-3, 1.0
    ctrl, loop = _loop(Ts, lambda t, x: f_hat(x), on_manifold=True)   # exact model, no disturbance
    e0 = x0 - 0.0                                            # the reference starts at sin(0) = 0
    xc0 = ctrl.initial_state([x0], ([0.0],))                 # on the manifold, s(0) = 0: t_s = 0
    assert xc0[0] == -ALPHA * e0 ** (P1 / P2)
    t = np.arange(0, 2.0 + Ts / 2, Ts)
    res = simulate(loop, t, 0, np.r_[xc0, x0], method="stepper")
    e = res.outputs[0] - res.outputs[1]
    t_f = convergence_time(e0, ALPHA, P1, P2)               # eq. (25): 1.25 s here
    assert t_f == pytest.approx(ALPHA / (1 - 3 / 5))
    # eq. (24) on the manifold: e^(2/3) falls linearly to zero at t_f
    pred = np.clip(abs(e0) ** (2 / 3) - (1 - P2 / P1) / ALPHA * t, 0, None) ** 1.5
    before = t < 0.9 * t_f
    np.testing.assert_allclose(e[before], pred[before], atol=5e-3)
    hit = t[np.argmax(np.abs(e) < 1e-3 * abs(e0))]
    # within a tolerance set by the sample time (the discrete finite-time term leaves a floor)
    assert 0.97 * t_f < hit < t_f + 20 * Ts
    assert np.abs(e[t > t_f + 0.2]).max() < 2e-3


def test_adaptation_rejects_an_unknown_disturbance():
    Ts = 1e-3

    def f_true(t, x):
        return f_hat(x) + 0.3 * x + 0.5 * np.sin(3 * t)   # f~ and d(t)

    ctrl, loop = _loop(Ts, f_true, h0=(0.01, 0.01, 0.01), rho=(20.0, 20.0, 20.0), boundary_layer=0.02)
    t = np.arange(0, 10.0 + Ts / 2, Ts)
    res = simulate(loop, t, 0, np.r_[ctrl.initial_state(), 1.0], method="stepper")
    e = res.outputs[0] - res.outputs[1]
    h = res.states[1:4]
    assert np.all(np.diff(h, axis=1) >= 0)                   # (11)-(13) only grow
    assert h[0, -1] > 0.1                                   # and did adapt
    assert np.abs(e[t > 6]).max() < 0.02


def test_bad_parameters():
    with pytest.raises(ValueError, match="p1/p2"):
        anitsmc_first_order(f_hat, 1.0, p1=7, p2=3)
    with pytest.raises(ValueError, match="b must be"):
        anitsmc_first_order(f_hat, 0.0)
    with pytest.raises(ValueError, match="odd"):
        anitsmc_first_order(f_hat, 1.0, p1=4)
