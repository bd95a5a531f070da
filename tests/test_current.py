"""Ocean current: the relative-velocity plant (Fossen 2021, sec. 10.3) against still water to the
bit, the drift to the current's velocity, and the energy balance in the current's frame."""

import dataclasses

import numpy as np
import pytest

import auvtrack
from auvtrack.blocks.environment.ocean_current import current
from auvtrack.plant import auv_plant, state_derivative
from auvtrack.plant.dynamics import damping
from auvtrack.plant.kinematics import J1


def _acceleration_in_current(vehicle, eta, nu, v_c):
    # nu_dot = M^-1 current_force_balance(...), no thrust, no disturbance: through the model's
    # whole right-hand side, the one signature test_zero_current also compiles
    return state_derivative(vehicle.model, np.r_[eta, nu], np.zeros(6), np.zeros(6), None, v_c)[6:]


def _neutral(vehicle):
    # weight = buoyancy, centres together: g(eta) = 0, no potential energy
    return dataclasses.replace(vehicle, buoyancy=vehicle.mass * vehicle.g, r_G=np.zeros(3), r_B=np.zeros(3))


def test_zero_current_is_still_water_to_the_bit(odin, rng):
    for _ in range(20):
        x = np.concatenate((rng.normal(size=3), rng.uniform(-1, 1, 3), rng.normal(size=6)))
        tau, tau_d = rng.normal(scale=40, size=6), rng.normal(scale=4, size=6)
        a = state_derivative(odin.model, x, tau, tau_d)
        b = state_derivative(odin.model, x, tau, tau_d, None, np.zeros(3))
        assert np.array_equal(a, b)
    plant, wet = auv_plant(odin, 0.01), auv_plant(odin, 0.01, current=True)
    x = rng.normal(size=12)
    u = rng.normal(size=12)
    assert np.array_equal(plant.updfcn(0, x, u, {}), wet.updfcn(0, x, np.r_[u, 0, 0, 0], {}))


def test_moving_with_the_water_feels_no_water(odin, rng):
    # a body at rest in the current's frame (nu = [R^T v_c; 0]) feels no damping and no added-mass
    # force: its acceleration is that of the rigid body alone, here zero (neutral, no thrust)
    v = _neutral(odin)
    for _ in range(10):
        eta = np.r_[0, 0, 0, rng.uniform(-0.5, 0.5, 3)]
        v_c = rng.normal(scale=0.5, size=3)
        nu = np.r_[J1(*eta[3:]).T @ v_c, 0, 0, 0]
        nu_dot = _acceleration_in_current(v, eta, nu, v_c)
        np.testing.assert_allclose(nu_dot, 0, atol=1e-12)


def test_a_drifting_vehicle_takes_the_current_s_velocity(odin):
    v = _neutral(odin)
    loop = auvtrack.simulate
    plant = auv_plant(v, 0.05, current=True)
    T = np.arange(0, 120, 0.05)
    U = np.zeros((15, T.size))
    U[12:15] = np.array([[0.3], [-0.2], [0.05]])
    r = loop(plant, T, U, np.zeros(12), method="fused")   # the compiled loop of this plant: test_quaternion
    eta, nu = r.states[:6, -1], r.states[6:, -1]
    np.testing.assert_allclose(J1(*eta[3:]) @ nu[:3], [0.3, -0.2, 0.05], atol=1e-4)


def test_energy_in_the_current_s_frame_only_decays(odin, rng):
    # d/dt (1/2 nu_r^T M nu_r) = -nu_r^T D(nu_r) nu_r, with no thrust, no restoring forces and a
    # constant current: the water only takes energy out of the relative motion
    v = _neutral(odin)
    for _ in range(20):
        eta = np.r_[rng.normal(size=3), rng.uniform(-0.6, 0.6, 3)]
        nu = rng.normal(scale=0.5, size=6)
        v_c = rng.normal(scale=0.5, size=3)
        R = J1(*eta[3:])
        c = np.r_[R.T @ v_c, 0, 0, 0]
        nu_r = nu - c
        nu_dot = _acceleration_in_current(v, eta, nu, v_c)
        c_dot = np.r_[np.cross(R.T @ v_c, nu[3:]), 0, 0, 0]                # d/dt R^T v_c = -w x R^T v_c
        power = nu_r @ v.M @ (nu_dot - c_dot)
        assert power == pytest.approx(-nu_r @ (damping(nu_r, v.D_lin, v.D_quad) * nu_r), abs=1e-9)
        assert power <= 1e-12


def test_a_gauss_markov_current_is_seeded_and_stays_near_its_mean():
    block = current(dt=1.0, speed=0.3, direction_deg=90, gauss_markov=True, seed=4)
    T = np.arange(0, 3000.0, 1.0)
    a = auvtrack.simulate(block, T, 0, block.initial_state(), method="stepper")
    b = auvtrack.simulate(block, T, 0, block.initial_state(), method="stepper")
    assert np.array_equal(a.outputs, b.outputs)
    speed = np.hypot(a.outputs[0], a.outputs[1])
    assert 0.2 < speed.mean() < 0.4 and 0.01 < speed.std() < 0.08
    assert np.degrees(np.arctan2(a.outputs[1], a.outputs[0])).mean() == pytest.approx(90, abs=5)


@pytest.mark.slow
def test_a_cross_current_in_the_closed_loop_is_compiled_and_felt():
    # the paper's line across 0.3 m/s (the "line_current" extension): the compiled loop, the
    # current a logged signal, and the vehicle is pushed (it tracks, with more thrust sideways)
    from auvtrack.experiments import run
    still, wet = run("line", "apism", duration=20.0), run("line_current", "apism", duration=20.0)
    assert wet.method == "compiled"
    np.testing.assert_allclose(wet.signals["v_c"][:, -1], [0.3 * np.cos(np.radians(135)),
                                                           0.3 * np.sin(np.radians(135)), 0.0], atol=1e-12)
    assert np.abs(wet.signals["tau"] - still.signals["tau"]).max() > 5.0


def test_a_current_needs_a_plant_that_feels_it(odin):
    ctrl = auvtrack.anitsmc(odin.scaled(0.8), dt=0.01)
    with pytest.raises(ValueError, match="has no v_c inputs"):
        auvtrack.closed_loop(odin, ctrl, auvtrack.reference.line(dt=0.01), 0.01, plant=auv_plant(odin, 0.01),
                             current=current(dt=0.01, speed=0.3))
    loop = auvtrack.closed_loop(odin, ctrl, auvtrack.reference.line(dt=0.01), 0.01,
                                plant=auv_plant(odin, 0.01, current=True))      # still water by default
    assert "v_c[0]" in loop.output_labels and any(b.name == "current" for b in loop.syslist)
