import control as ct
import numpy as np
import pytest

import auvtrack
from auvtrack.core import signal_labels
from auvtrack.experiments import run
from auvtrack.sim import simulate


def test_closed_loop_wires_fig_2_by_name(odin):
    Ts = 0.01
    loop = auvtrack.closed_loop(odin, auvtrack.anitsmc(odin.scaled(0.8), dt=Ts), auvtrack.reference.line(dt=Ts), dt=Ts)
    assert loop.ninputs == 0
    assert [b.name for b in loop.syslist] == ["reference", "controller", "allocator", "thrusters", "plant",
                                              "disturbance"]
    for sig in ("eta", "nu", "eta_d", "tau_c", "u", "tau", "tau_d"):
        assert f"{sig}[0]" in loop.output_labels
    # every input of every block is driven: the connect map has a 1 in each row
    assert np.all(loop.connect_map.sum(axis=1) == 1)


def test_hand_built_interconnect_equals_closed_loop(odin):
    Ts = 0.01
    nom = odin.scaled(0.8)
    ref = auvtrack.reference.line(dt=Ts)
    blocks = [ref, auvtrack.anitsmc(nom, dt=Ts), auvtrack.allocator(odin, dt=Ts), auvtrack.thrusters(odin, dt=Ts),
              auvtrack.auv_plant(odin, dt=Ts), auvtrack.disturbance(dt=Ts)]
    by_hand = ct.interconnect(blocks, inplist=[], outlist=["eta", "nu"])
    loop = auvtrack.closed_loop(odin, auvtrack.anitsmc(nom, dt=Ts), auvtrack.reference.line(dt=Ts), dt=Ts)
    eta0 = np.array([0.5, 1.1, 1, 0.2, 0, 0.5])
    xc0 = auvtrack.controller_state0(blocks[1].parameters["law"], eta0, np.zeros(6),
                                     *ref.parameters["trajectory"](0)[:2])
    x0 = np.r_[xc0, eta0, np.zeros(6)]
    T = np.arange(0, 1 + Ts / 2, Ts)
    a = simulate(by_hand, T, 0, x0, method="stepper")
    b = simulate(loop, T, 0, auvtrack.initial_state(loop, plant=np.r_[eta0, np.zeros(6)], controller=xc0),
                 method="stepper")
    np.testing.assert_array_equal(a.outputs, b.outputs[:12])


def test_a_block_can_be_replaced(odin):
    Ts = 0.01
    lag = auvtrack.thrusters(odin, dt=Ts, time_constant=0.1)
    loop = auvtrack.closed_loop(odin, auvtrack.apism(odin.scaled(0.8), dt=Ts), auvtrack.reference.line(dt=Ts),
                                dt=Ts, thrusters=lag)
    assert any(s.startswith("thrusters_thrust") or "thrust[" in s for s in loop.state_labels)


def test_mixed_timebases_are_refused(odin):
    with pytest.raises(ValueError, match="same dt"):
        auvtrack.closed_loop(odin, auvtrack.anitsmc(odin, dt=0.01), auvtrack.reference.line(dt=0), dt=0.01)


def test_missing_signal_is_named(odin):
    Ts = 0.01
    with pytest.raises(ValueError, match="eta_d_ddot"):
        bad = ct.nlsys(None, lambda t, x, u, p: np.zeros(12), inputs=0,
                       outputs=signal_labels("eta_d", 6) + signal_labels("eta_d_dot", 6), dt=Ts, name="reference")
        auvtrack.closed_loop(odin, auvtrack.anitsmc(odin, dt=Ts), bad, dt=Ts)


def test_initial_state_checks_names_and_sizes(odin):
    loop = auvtrack.closed_loop(odin, auvtrack.anitsmc(odin, dt=0.01), auvtrack.reference.line(dt=0.01), dt=0.01)
    with pytest.raises(ValueError, match="no block named"):
        auvtrack.initial_state(loop, vehicle=np.zeros(12))
    with pytest.raises(ValueError, match="12 states"):
        auvtrack.initial_state(loop, plant=np.zeros(6))


def test_continuous_and_sampled_loops_agree_to_first_order_in_Ts():
    # APISM is Lipschitz, so the ZOH loop approaches the continuous one as O(Ts): the 1 kHz loop
    # must be about 10 times closer than the 100 Hz loop, and both close in absolute terms.
    T = 8.0
    c = run("line", "apism", dt=0.0, duration=T, rtol=1e-8, atol=1e-10)
    diffs = []
    for Ts in (0.01, 0.001):
        s = run("line", "apism", dt=Ts, duration=T, method="fused")
        step = int(round(0.01 / Ts))
        diffs.append(np.abs(s.signals["eta"][:, ::step] - c.signals["eta"]).max())
    assert diffs[0] < 2e-2                      # 100 Hz: within 2 cm / 0.02 rad of continuous time
    assert diffs[1] < 0.2 * diffs[0]            # first-order convergence in Ts


def test_the_paper_disturbance_as_sinusoids():
    # the campaigns' disturbance block, its terms as parameters, against the paper's function
    from auvtrack.blocks.environment.disturbances import sinusoidal_disturbance
    from auvtrack.plant.disturbances import paper_disturbance, paper_sinusoids, sinusoids_output

    p, empty = paper_sinusoids(), np.zeros(0)
    for t in np.linspace(0.0, 200.0, 401):
        np.testing.assert_allclose(sinusoids_output(t, empty, empty, p), paper_disturbance(t), rtol=0, atol=1e-13)
        np.testing.assert_allclose(sinusoids_output(t, empty, empty, paper_sinusoids(2.0, 0.5, 0.0)),
                                   2.0 * paper_disturbance(0.5 * t), rtol=0, atol=1e-13)
    block = sinusoidal_disturbance(paper_sinusoids(phase=0.3), dt=0.01)
    assert block.kernel.params.phase[0] == 0.3 and block.ninputs == 0 and not block.direct_feedthrough
    with pytest.raises(ValueError, match="finite"):
        paper_sinusoids(scale=float("nan"))
