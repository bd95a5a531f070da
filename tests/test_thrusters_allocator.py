import control as ct
import numpy as np
import pytest

import auvtrack
from auvtrack.core import signal_labels


@pytest.mark.parametrize("which", ["odin", "bluerov"])
@pytest.mark.parametrize("mode", ["clip", "scale"])
def test_saturation_keeps_every_thruster_within_limits(which, mode, request, rng):
    v = request.getfixturevalue(which)
    alloc = auvtrack.allocator(v, saturation=mode)
    for _ in range(200):
        tau_c = rng.normal(scale=3 * v.u_max[0], size=6)
        u = alloc.output(0, [], tau_c)
        assert np.all(u <= v.u_max + 1e-12) and np.all(u >= v.u_min - 1e-12)


def test_scale_keeps_wrench_direction_clip_does_not(odin):
    tau_c = np.array([400.0, -100, 300, 20, -10, 80])  # far beyond what 8 x 150 N can give
    for mode in ("scale", "clip"):
        u = auvtrack.allocator(odin, saturation=mode).output(0, [], tau_c)
        tau = odin.B @ u
        cos = tau @ tau_c / np.linalg.norm(tau) / np.linalg.norm(tau_c)
        if mode == "scale":
            assert cos == pytest.approx(1.0, abs=1e-12)
            assert np.isclose(np.abs(u).max(), 150.0)  # as large as possible
        else:
            assert cos < 0.999


def test_unsaturated_allocation_is_exact(odin, rng):
    alloc = auvtrack.allocator(odin)
    tau_c = rng.normal(scale=10, size=6)
    np.testing.assert_allclose(odin.B @ alloc.output(0, [], tau_c), tau_c, atol=1e-12)


def test_weights_shift_effort_and_keep_the_wrench(odin):
    tau_c = np.array([50.0, 0, 0, 0, 0, 0])
    u1 = auvtrack.allocator(odin).output(0, [], tau_c)
    w = np.ones(8)
    w[0] = 10.0
    u2 = auvtrack.allocator(odin, weights=w).output(0, [], tau_c)
    np.testing.assert_allclose(odin.B @ u2, tau_c, atol=1e-12)
    assert abs(u2[0]) < abs(u1[0])
    with pytest.raises(ValueError, match="weights"):
        auvtrack.allocator(odin, weights=[1, 2])
    with pytest.raises(ValueError, match="saturation"):
        auvtrack.allocator(odin, saturation="magic")


def test_thrusters_saturate_and_map_by_B(odin, rng):
    th = auvtrack.thrusters(odin)
    u = rng.uniform(-300, 300, 8)
    np.testing.assert_allclose(th.output(0, [], u), odin.B @ np.clip(u, -150, 150))


def test_thruster_lag_sampled_equals_continuous(odin):
    T, dt = 0.2, 0.01
    t = np.arange(0, 2 + dt / 2, dt)
    U = np.tile(np.linspace(-200, 200, 8)[:, None], (1, t.size))
    d = ct.input_output_response(auvtrack.thrusters(odin, dt=dt, time_constant=T), t, U, np.zeros(8))
    c = ct.input_output_response(auvtrack.thrusters(odin, time_constant=T), t, U, np.zeros(8),
                                 solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-10))
    analytic = np.clip(U[:, :1], -150, 150) * (1 - np.exp(-t / T))
    np.testing.assert_allclose(d.states, analytic, atol=1e-9)
    np.testing.assert_allclose(c.states, analytic, atol=1e-6)


def test_thrusters_and_plant_interconnect_by_name(odin):
    dt = 0.01
    sys = ct.interconnect([auvtrack.thrusters(odin, dt=dt), auvtrack.auv_plant(odin, dt=dt)],
                          inplist=signal_labels("u", 8) + signal_labels("tau_d", 6),
                          outlist=["eta", "nu"])
    assert sys.ninputs == 14 and sys.noutputs == 12 and sys.nstates == 12
    t = np.arange(0, 1 + dt / 2, dt)
    U = np.zeros((14, t.size))
    U[4:8] = 10.0  # four vertical thrusters push down
    res = ct.input_output_response(sys, t, U, np.zeros(12))
    assert res.outputs[2, -1] > 0.01  # it dives


def test_nan_command_is_reported(odin):
    with pytest.raises(ValueError, match="allocator.*tau_c"):
        auvtrack.allocator(odin).output(0, [], np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="thrusters.*input u"):
        auvtrack.thrusters(odin).output(0, [], np.full(8, np.inf))


def test_paper_disturbance_block():
    d = auvtrack.disturbance(dt=0.01)
    np.testing.assert_allclose(d.output(0.0, [], []), [4, 0, 2, 5, 4, 5])
    t = 7.3
    np.testing.assert_allclose(d.output(t, [], [])[2], 2 + 4 * np.sin(0.1 * t))
    with pytest.raises(ValueError, match="6 numbers"):
        auvtrack.disturbance(lambda t: [1, 2]).output(0, [], [])


def test_thrust_wrench_is_B_times_the_clipped_commands(odin, rng):
    from auvtrack.plant.propulsion import clip_thrust, thrust_wrench

    for _ in range(20):
        u = rng.normal(size=odin.B.shape[1]) * 200          # beyond the 150 N limits, often
        clipped = np.clip(u, odin.u_min, odin.u_max)
        np.testing.assert_array_equal(clip_thrust(u, odin.u_min, odin.u_max), clipped)
        np.testing.assert_allclose(thrust_wrench(odin.B, u, odin.u_min, odin.u_max), odin.B @ clipped,
                                   rtol=1e-13, atol=1e-11)
    u = np.full(odin.B.shape[1], 10.0)
    u[2] = np.nan
    assert np.isnan(clip_thrust(u, odin.u_min, odin.u_max)[2])          # a NaN is not clipped away
