import control as ct
import numpy as np
import pytest

import auvtrack
from auvtrack.experiment import build_loop
from auvtrack.plant import signal_labels
from auvtrack.stepper import (AlgebraicLoopError, continuous_response, fused_response, has_feedthrough,
                              sampled_response)


def _compare(sys, T, U, X0):
    a = ct.input_output_response(sys, T, U, X0)
    b = sampled_response(sys, T, U, X0)
    np.testing.assert_allclose(b.outputs, a.outputs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
    assert b.output_labels == a.output_labels and b.state_labels == a.state_labels
    return a, b


def test_paper_loop_equals_input_output_response(odin):
    Ts = 0.01
    built = build_loop("helix", "anitsmc", dt=Ts)
    loop, x0 = built.system, built.x0
    a, _ = _compare(loop, np.arange(0, 1.0 + Ts / 2, Ts), 0, x0)
    f = fused_response(loop, np.arange(0, 1.0 + Ts / 2, Ts), x0)
    np.testing.assert_allclose(f.states, a.states, rtol=0, atol=1e-9)
    np.testing.assert_allclose(f.outputs, a.outputs, rtol=0, atol=1e-9)


def test_pure_feedthrough_chain_with_external_input(odin):
    dt = 0.05
    gain = ct.nlsys(None, lambda t, x, u, p: 2 * u, inputs=signal_labels("tau_c", 6), outputs=signal_labels("w", 6),
                    dt=dt, name="gain")  # no direct_feedthrough attribute: probed
    alloc = auvtrack.allocator(odin, dt=dt)
    acc = ct.nlsys(lambda t, x, u, p: x + u, lambda t, x, u, p: x, inputs=signal_labels("u", 8),
                   outputs=signal_labels("acc", 8), states=8, dt=dt, name="acc")
    sys = ct.interconnect([gain, alloc, acc], inplist=["tau_c"], outlist=["w", "u", "acc"])
    T = np.arange(0, 2 + dt / 2, dt)
    U = np.vstack([np.sin(T * (i + 1)) * 30 for i in range(6)])
    _compare(sys, T, U, 0)


def test_block_whose_output_depends_on_its_input_and_state():
    dt = 0.1
    # y = x + 3u, x+ = 0.9 x + u; fed by a source and feeding a second such block
    mk = lambda name, i, o: ct.nlsys(lambda t, x, u, p: 0.9 * x + u, lambda t, x, u, p: x + 3 * u,
                                     inputs=[i], outputs=[o], states=1, dt=dt, name=name)
    src = ct.nlsys(None, lambda t, x, u, p: np.array([np.cos(t)]), inputs=0, outputs=["a"], dt=dt, name="src")
    sys = ct.interconnect([mk("second", "b", "c"), mk("first", "a", "b"), src], inplist=[], outlist=["a", "b", "c"])
    _compare(sys, np.arange(0, 3 + dt / 2, dt), 0, [0.5, -0.2])


def test_algebraic_loop_is_refused():
    dt = 0.1
    # a = 0.5 b + r and b = a + 1, both direct feedthrough: python-control builds the
    # interconnection (and would iterate to a fixed point); the stepper refuses it
    f = ct.nlsys(None, lambda t, x, u, p: np.array([0.5 * u[0] + u[1]]), inputs=["b", "r"], outputs=["a"], dt=dt, name="f")
    g = ct.nlsys(None, lambda t, x, u, p: np.array([u[0] + 1]), inputs=["a"], outputs=["b"], dt=dt, name="g")
    sys = ct.interconnect([f, g], inplist=["r"], outlist=["a"])
    with pytest.raises(AlgebraicLoopError, match=r"algebraic loop among blocks \['f', 'g'\]"):
        sampled_response(sys, np.arange(0, 1, dt), 1.0, 0)


def test_feedback_through_a_strictly_proper_block_is_fine():
    dt = 0.1
    G = ct.ss([[0.9, 0.1], [0, 0.8]], [[0], [1]], [[1, 0]], [[0]], dt, inputs="e", outputs="y", name="G")
    S = ct.summing_junction(["r", "-y"], "e", dt=dt, name="sum")
    sys = ct.interconnect([G, S], inplist=["r"], outlist=["y", "e"])
    T = np.arange(0, 5 + dt / 2, dt)
    _compare(sys, T, np.sin(T), [0.1, 0.2])


def test_has_feedthrough():
    dt = 0.1
    assert has_feedthrough(ct.nlsys(None, lambda t, x, u, p: u, inputs=1, outputs=1, dt=dt))
    assert not has_feedthrough(ct.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x, inputs=1, outputs=1, states=1, dt=dt))


def test_refuses_continuous_and_wrong_spacing(odin):
    with pytest.raises(ValueError, match="not sampled"):
        sampled_response(auvtrack.auv_plant(odin), [0, 1], 0, 0)
    with pytest.raises(ValueError, match="sample time"):
        sampled_response(auvtrack.auv_plant(odin, dt=0.1), [0, 0.2, 0.4], 0, 0)


def test_continuous_response_equals_input_output_response(odin):
    built = build_loop("line", "apism", dt=0)
    loop, x0 = built.system, built.x0
    T = np.linspace(0, 2, 21)
    kw = dict(rtol=1e-9, atol=1e-11)
    a = ct.input_output_response(loop, T, 0, x0, solve_ivp_kwargs=kw)
    b = continuous_response(loop, T, x0, **kw)
    np.testing.assert_allclose(b.states, a.states, atol=1e-7)


def test_fused_path_refuses_external_inputs_and_gains(odin):
    dt = 0.1
    G = ct.ss([[0.9]], [[1]], [[1]], [[0]], dt, inputs="e", outputs="y", name="G")
    S = ct.summing_junction(["r", "-y"], "e", dt=dt, name="sum")
    with pytest.raises(ValueError, match="without external inputs"):
        fused_response(ct.interconnect([G, S], inplist=["r"], outlist=["y"]), np.arange(0, 1, dt), 0)
    src = ct.nlsys(None, lambda t, x, u, p: np.array([1.0]), inputs=0, outputs=["r"], dt=dt, name="src")
    with pytest.raises(ValueError, match="gain 1"):
        fused_response(ct.interconnect([G, src], connections=[["G.e", "-src.r"]], inplist=[], outlist=["G.y"]),
                       np.arange(0, 1, dt), 0)


def test_fused_path_with_outputs_that_read_block_inputs():
    dt = 0.1
    src = ct.nlsys(None, lambda t, x, u, p: np.array([np.sin(t)]), inputs=0, outputs=["a"], dt=dt, name="src")
    acc = ct.nlsys(lambda t, x, u, p: x + u, lambda t, x, u, p: 2 * x, inputs=["a"], outputs=["b"], states=1, dt=dt, name="acc")
    sys = ct.interconnect([src, acc], inplist=[], outlist=["acc.a", "b"])  # an input as an output
    T = np.arange(0, 2 + dt / 2, dt)
    a = ct.input_output_response(sys, T, 0, [0.3])
    f = fused_response(sys, T, [0.3])
    np.testing.assert_allclose(f.outputs, a.outputs, atol=1e-12)
