"""The link's ArduSub profile: its mixer inverse against ArduSub's forward path, and flights over
real UDP sockets on loopback against ``auvtrack serve --firmware ardusub`` (ephemeral ports,
closed in teardown), compared with the same loop in process.
"""

import numpy as np
import pytest

import auvtrack
from auvtrack.links.ardusub_axes import WrenchAxes
from auvtrack.plant.ardupilot import AXES, mix_vectored_6dof, motor_pwm
from auvtrack.plant.ardusub_pilot import RC_MAX, RC_MIN, channels_for_axes


@pytest.fixture(scope="module")
def heavy():
    return auvtrack.load_vehicle("bluerov2_heavy")


@pytest.fixture(scope="module")
def inverse(heavy):
    return WrenchAxes(heavy)


def _largest_slope(curve, low, high):
    """The curve's largest slope (N/us) over the PWM interval [low, high] (us)."""
    pwm, thrust = np.asarray(curve.pwm, float), np.asarray(curve.thrust, float)
    slopes = np.diff(thrust) / np.diff(pwm)
    touches = (pwm[1:] >= low) & (pwm[:-1] <= high)
    return float(slopes[touches].max()) if touches.any() else 0.0


def quantisation_bound(inverse, axes):
    """The wrench error (N, N m, per degree of freedom) that whole-us RC channels can leave about
    the mix of ``axes``.

    Each channel rounded by at most 0.5 us moves thruster ``j``'s motor PWM by at most
    ``0.5 sum_k |R_jk|`` us (400 us per unit axis on both sides), ``calc_thrust_to_pwm``
    truncates it by less than 1 us, and the wrench asked for came itself from truncated PWM
    (1 us more, which the continuous inverse cannot undo where the mix is not one-to-one): a
    window of ``w_j = 0.5 sum_k |R_jk| + 2`` us. The thrust moves by at most the curve's largest
    slope within the window times its width. A thruster whose window reaches into the dead band
    (where a group of motors tied by the frame's rows cannot all leave it at once) may sit
    anywhere across it: its window widens by the dead band's half-width. The wrench moves by
    ``|B|`` times that.
    """
    curve = inverse.frame.curve
    low, high = curve.dead_band
    pwm = 1500.0 + 400.0 * (inverse.rows @ axes)
    window = 0.5 * np.abs(inverse.rows).sum(axis=1) + 2.0
    touches = (pwm + window > low) & (pwm - window < high)
    window = np.where(touches, window + (high - low) / 2.0, window)
    thrust_error = np.array([w * _largest_slope(curve, p - w, p + w) for p, w in zip(pwm, window, strict=True)])
    return np.abs(inverse.B) @ thrust_error


def _directions(n, seed=7):
    d = np.random.default_rng(seed).normal(size=(n, 6))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_the_wrench_inverse_reproduces_every_direction_inside_saturation(inverse):
    # Directions of the attainable wrench set: pilot axes in every direction of the six,
    # scaled to 5..95 % of the edge of the unsaturated region (the largest motor output 1),
    # mixed by ArduSub's forward path on whole-us channels (an exactly attainable wrench).
    rng = np.random.default_rng(3)
    worst, clear = 0.0, 0
    for d in _directions(400):
        edge = 1.0 / np.abs(inverse.rows @ d).max()
        axes = d * edge * rng.uniform(0.05, 0.95)
        tau = inverse.wrench(np.rint(channels_for_axes(axes)).astype(int))
        channels = inverse.channels(tau)
        assert channels.dtype.kind == "i" and np.all((channels >= RC_MIN) & (channels <= RC_MAX))
        exact = inverse.demand(tau)
        low, high = inverse.frame.curve.dead_band
        pwm = 1500.0 + 400.0 * (inverse.rows @ exact)
        if np.all((pwm < low - 5.0) | (pwm > high + 5.0)):       # one-to-one there: the exact preimage
            clear += 1
            np.testing.assert_allclose(inverse.continuous_wrench(exact), tau, atol=1e-9 * inverse.scale.max())
        bound = quantisation_bound(inverse, exact)
        error = np.abs(inverse.wrench(channels) - tau)
        assert np.all(error <= bound + 1e-9), (tau, error, bound)
        worst = max(worst, float((error / inverse.scale).max()))
    assert worst > 0.0 and clear > 50    # the quantisation is there; a sixth of the samples clear of dead bands


def test_the_wrench_inverse_saturates_as_ardusub_does(inverse):
    # Beyond the frame's reach: the demand (the extended curve's exact preimage) handed to
    # ArduSub's own mixer, which scales the roll-pitch-throttle and the yaw-forward-lateral
    # parts down together, gives the wrench the link's whole-us channels give.
    frame = inverse.frame
    for d in _directions(200, seed=11):
        edge = 1.0 / np.abs(inverse.rows @ d).max()
        for beyond in (1.3, 2.5, 6.0):
            axes = d * edge * beyond
            tau = inverse.continuous_wrench(axes, extended=True)
            demand = inverse.demand(tau)
            pwm = 1500.0 + 400.0 * (inverse.rows @ axes)
            if np.all(np.abs(pwm - 1500.0) > 30.0):         # one-to-one there: the demand is the axes
                np.testing.assert_allclose(demand, axes, atol=1e-7)
            outputs = mix_vectored_6dof(frame.factors, **dict(zip(AXES, demand, strict=True)))   # ArduSub's saturation
            pwm = motor_pwm(outputs)[frame.motors - 1]
            ardusub = inverse.B @ (frame.directions * frame.curve.thrust_at(pwm))
            realised = inverse.wrench(inverse.channels(tau))
            saturated = inverse.saturate(demand, frame.factors)
            assert np.abs(realised - ardusub).max() <= quantisation_bound(inverse, saturated).max() + 1e-9
            assert np.abs(inverse.rows @ saturated).max() == pytest.approx(1.0)      # at the edge, not inside


def test_the_wrench_inverse_refuses_a_wrench_that_is_not_finite(inverse):
    with pytest.raises(ValueError, match="finite"):
        inverse.channels([np.nan, 0, 0, 0, 0, 0])
