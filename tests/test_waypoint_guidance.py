"""The waypoint guidance (auvtrack.reference.waypoints): its limits, its discrete identities,
the linear reference model it reduces to, the waypoint logic, and a mission flown in the loop."""

import math

import numpy as np
import pytest

import auvtrack
from auvtrack import reference
from auvtrack.blocks.guidance.waypoint_guidance import GUIDANCE_STATES


def fly(block, eta0, steps, vehicle=None):
    """Step the block alone; the vehicle is the reference itself (perfect tracking) unless
    ``vehicle(k, y)`` says where it is. Returns the outputs (steps, 19) and states."""
    x = block.initial_state(np.concatenate((eta0, np.zeros(6))))
    eta = np.asarray(eta0, float)
    Y, X = [], []
    for k in range(steps):
        y = block.outfcn(k * block.dt, x, eta, None)
        Y.append(y)
        X.append(x)
        x = block.updfcn(k * block.dt, x, eta, None)
        eta = y[:6] if vehicle is None else vehicle(k, y)
    return np.array(Y), np.array(X)


def test_speed_and_acceleration_limits_hold_and_the_path_is_straight_from_rest():
    g = reference.waypoints([[20.0, 10.0, 5.0]], speed=0.4, accel=0.05, dt=0.05)
    Y, _ = fly(g, np.zeros(6), 3000)
    v, a = Y[:, 6:9], Y[:, 12:15]
    assert np.linalg.norm(v, axis=1).max() <= 0.4 + 1e-12
    assert np.linalg.norm(a, axis=1).max() <= 0.05 + 1e-12
    assert np.linalg.norm(v, axis=1).max() > 0.399            # the limit is reached, not just respected
    direction = np.array([20.0, 10.0, 5.0]) / np.linalg.norm([20.0, 10.0, 5.0])
    p = Y[:, :3]
    cross = p - np.outer(p @ direction, direction)
    assert np.abs(cross).max() < 1e-9                          # isotropic: the straight line
    np.testing.assert_allclose(p[-1], [20.0, 10.0, 5.0], atol=1e-3)
    assert Y[-1, 18] == 1.0                                    # reached: the index is n


def test_the_outputs_are_each_others_discrete_derivatives():
    g = reference.waypoints([[3.0, -2.0, 1.0], [0.0, 4.0, 2.0]], speed=0.3, accel=0.08, dt=0.1)
    Y, _ = fly(g, np.zeros(6), 800)
    p, v, a = Y[:, :3], Y[:, 6:9], Y[:, 12:15]
    np.testing.assert_allclose(np.diff(p, axis=0), 0.1 * v[1:], atol=1e-12)
    np.testing.assert_allclose(np.diff(v, axis=0), 0.1 * a[1:], atol=1e-12)
    np.testing.assert_allclose(np.diff(Y[:, 5]), 0.1 * Y[1:, 11], atol=1e-12)
    np.testing.assert_allclose(np.diff(Y[:, 11]), 0.1 * Y[1:, 17], atol=1e-12)


def test_without_limits_it_is_the_third_order_reference_model():
    # (s + w)^3 from rest: p(t) = r (1 - e^-wt (1 + wt + (wt)^2 / 2)); Euler at dt: O(dt)
    w, dt, r = 0.8, 1e-3, 0.7
    g = reference.waypoints([[r, 0.0, 0.0]], speed=100.0, accel=100.0, omega=w, yaw=0.0, dt=dt)
    Y, _ = fly(g, np.zeros(6), 10000)
    t = np.arange(10000) * dt
    exact = r * (1 - np.exp(-w * t) * (1 + w * t + (w * t) ** 2 / 2))
    assert np.abs(Y[:, 0] - exact).max() < 2e-3 * r
    assert np.abs(Y[:, 0] - exact).max() > 0                   # (the Euler filter, not the formula)


def test_a_waypoint_is_reached_after_its_hold_time_inside_its_radius():
    pts = [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]
    g = reference.waypoints(pts, radius=0.2, hold=[1.0, 0.0], dt=0.1)
    Y, _ = fly(g, np.zeros(6), 30, vehicle=lambda k, y: np.zeros(6))    # the vehicle waits at waypoint 0
    index = Y[:, 18]
    assert index[9] == 0.0 and index[11] == 1.0                # 1 s inside = 10 steps of 0.1 s
    Y, _ = fly(g, np.array([1.0, 0, 0, 0, 0, 0]), 30, vehicle=lambda k, y: np.array([1.0, 0, 0, 0, 0, 0]))
    assert (Y[:, 18] == 0).all()                               # 1 m away: never reached


def test_the_yaw_is_on_the_vehicles_branch_and_along_the_path_by_default():
    g = reference.waypoints([[0.0, -10.0, 0.0]], dt=0.1)      # due west of the start: bearing -90 deg
    Y, _ = fly(g, np.zeros(6), 2000)
    assert Y[-1, 5] == pytest.approx(-math.pi / 2, abs=1e-3)
    g = reference.waypoints([[1.0, 0.0, 0.0]], yaw=-3.1, dt=0.1)
    eta = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 3.1])
    Y, _ = fly(g, eta, 2000, vehicle=lambda k, y: eta)
    assert Y[-1, 5] == pytest.approx(3.1 + (2 * math.pi - 6.2), abs=1e-6)   # -3.1 seen from 3.1: 0.083 rad on


def test_states_are_named_and_start_at_the_vehicle():
    g = reference.waypoints([[1.0, 2.0, 3.0]], dt=0.1)
    assert list(g.state_labels) == list(GUIDANCE_STATES)
    x0 = g.initial_state(np.array([4.0, 5.0, 6.0, 0.1, 0.2, 0.3] + [0.0] * 6))
    np.testing.assert_array_equal(x0[:3], [4.0, 5.0, 6.0])
    assert x0[9] == 0.3


@pytest.mark.parametrize("kwargs, match", [
    ({"points": [[0, 0]]}, "shape"),
    ({"points": [[0, 0, np.nan]]}, "finite"),
    ({"points": [[0, 0, 1]], "speed": 0.0}, "speed"),
    ({"points": [[0, 0, 1]], "radius": [1.0, 2.0]}, "radius"),
    ({"points": [[0, 0, 1]], "hold": -1.0}, "hold"),
    ({"points": [[0, 0, 1]], "accel": math.inf}, "accel"),
    ({"points": [[0, 0, 1]], "dt": 0}, "dt"),
])
def test_bad_arguments_are_named(kwargs, match):
    kwargs.setdefault("dt", 0.1)
    with pytest.raises(ValueError, match=match):
        reference.waypoints(**kwargs)


def test_a_mission_flown_in_closed_loop_passes_every_waypoint():
    odin = auvtrack.load_vehicle("odin")
    dt = 0.05
    pts = np.array([[2.0, 0.0, 1.0], [2.0, 2.0, 2.0], [0.0, 2.0, 1.5]])
    guidance = reference.waypoints(pts, speed=0.3, radius=0.3, dt=dt)
    loop = auvtrack.closed_loop(odin, auvtrack.anitsmc(odin, dt=dt), guidance, dt=dt, disturbance=None)
    T = np.arange(0, 90.0, dt)
    x0 = auvtrack.initial_state(loop, np.array([0.0, 0.0, 1.0, 0, 0, 0] + [0.0] * 6))
    res = auvtrack.simulate(loop, T, initial_state=x0, method="fused")
    eta = res.outputs[:6]
    for p in pts:
        assert np.linalg.norm(eta[:3] - p[:, None], axis=0).min() < 0.3
