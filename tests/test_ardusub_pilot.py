"""ArduSub's pilot path as pure functions, against ArduPilot's numbers written down from its source.

Sources (ArduPilot, master):
- ``libraries/RC_Channel/RC_Channel.cpp``: ``norm_input`` (no dead zone), ``norm_input_dz``;
  ``RCn_MIN`` 1100, ``RCn_TRIM`` 1500, ``RCn_MAX`` 1900 defaults.
- ``libraries/RC_Channel/RC_Channels.cpp``: ``RC_OVERRIDE_TIME`` default 3.0 s.
- ``ArduSub/radio.cpp`` (``Sub::init_rc_in``): channel 1 pitch, 2 roll, 3 throttle, 4 yaw,
  5 forward, 6 lateral; default dead zones 30, 30, 30, 40, 30, 30 us.
- ``ArduSub/mode_manual.cpp``: ``set_throttle((norm_input + 1) / 2)``; the mixer's
  ``get_throttle_bidirectional`` is ``2 (throttle - 0.5)`` (``AP_Motors_Class.h``).
- ``libraries/AP_Motors/AP_Motors6DOF.cpp``: the SUB_FRAME_VECTORED_6DOF rows,
  ``calc_thrust_to_pwm = 1500 + 400 out``.
- ``libraries/SRV_Channel/SRV_Channel.h``: ``k_motor1..8 = 33..40``, ``k_rcin1..16 = 51..66``.
- ``libraries/SRV_Channel/SRV_Channel_aux.cpp`` (``SRV_Channel::output_ch``): a passthrough output
  writes ``radio_in`` and never asks whether the vehicle is armed.
- ``ArduSub/joystick.cpp`` (``transform_manual_control_to_rc_override``): ``rpyScale = 0.4 gain``,
  ``throttleScale = 0.8 gain JS_THR_GAIN``, ``throttleBase = 1500 - 500 throttleScale``, each
  channel ``constrain_int16(.., 1100, 1900)``; ``ArduSub/Parameters.cpp``: ``JS_GAIN_DEFAULT``
  0.5, ``JS_GAIN_MIN`` 0.25, ``JS_GAIN_MAX`` 1, ``JS_THR_GAIN`` 1.
"""

import numpy as np
import pytest

from auvtrack.plant import load_vehicle
from auvtrack.plant.ardusub_pilot import (
    DEAD_ZONES,
    MOTOR_FUNCTIONS,
    PILOT_CHANNELS,
    RC_OVERRIDE_TIME,
    RCIN_FUNCTIONS,
    channels_for_axes,
    default_functions,
    joystick_gain,
    manual_axes,
    manual_control_channels,
    manual_motor_outputs,
    norm_input,
    norm_input_dz,
    pilot_thrust,
    servo_outputs,
)

# AP_Motors6DOF.cpp, setup_motors, case SUB_FRAME_VECTORED_6DOF, columns
# roll, pitch, yaw, throttle, forward, lateral (add_motor_raw_6dof's order), rows MOT_1..MOT_8
VECTORED_6DOF = np.array([
    [0, 0, 1, 0, -1, 1],
    [0, 0, -1, 0, -1, -1],
    [0, 0, -1, 0, 1, 1],
    [0, 0, 1, 0, 1, -1],
    [1, -1, 0, -1, 0, 0],
    [-1, -1, 0, -1, 0, 0],
    [1, 1, 0, -1, 0, 0],
    [-1, 1, 0, -1, 0, 0],
], float)
# Sub::init_rc_in: RC channel (1-based) -> the factor column it drives
CHANNEL_COLUMN = {1: 1, 2: 0, 3: 3, 4: 2, 5: 4, 6: 5}


@pytest.fixture(scope="module")
def heavy():
    return load_vehicle("bluerov2_heavy")


def neutral(**set_channels):
    ch = np.full(16, 1500.0)
    for name, pwm in set_channels.items():
        ch[int(name[2:]) - 1] = pwm
    return ch


def test_ardupilots_defaults():
    assert RC_OVERRIDE_TIME == 3.0
    assert DEAD_ZONES == (30, 30, 30, 40, 30, 30)
    assert PILOT_CHANNELS == {"pitch": 1, "roll": 2, "throttle": 3, "yaw": 4, "forward": 5, "lateral": 6}
    assert list(MOTOR_FUNCTIONS) == list(range(33, 41)) and list(RCIN_FUNCTIONS) == list(range(51, 67))
    np.testing.assert_array_equal(default_functions(), [33, 34, 35, 36, 37, 38, 39, 40] + [0] * 8)


def test_norm_input_is_rc_channels():
    # (radio_in - trim) / (max - trim) above trim, / (trim - min) below, clipped; no dead zone
    np.testing.assert_allclose(norm_input([1000, 1100, 1300, 1499, 1500, 1501, 1700, 1900, 2100]),
                               [-1, -1, -0.5, -1 / 400, 0, 1 / 400, 0.5, 1, 1])
    # trim off centre: each side has its own span
    np.testing.assert_allclose(norm_input([1250, 1650], rc_trim=1400), [-150 / 300, 250 / 500])
    np.testing.assert_allclose(norm_input([1300, 1700], reverse=True), [0.5, -0.5])
    # a side whose end is not beyond trim gives 0
    np.testing.assert_allclose(norm_input([1300, 1700], rc_min=1500), [0.0, 0.5])
    np.testing.assert_allclose(norm_input([1300, 1700], rc_max=1500), [-0.5, 0.0])


def test_norm_input_dz_is_rc_channels():
    # dz_min = trim - dz, dz_max = trim + dz; (radio_in - dz_max) / (max - dz_max) above
    np.testing.assert_allclose(norm_input_dz([1470, 1485, 1500, 1530, 1630, 1370, 1950], 30),
                               [0, 0, 0, 0, 100 / 370, -100 / 370, 1])


@pytest.mark.parametrize("channel", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("pwm", [1100, 1300, 1650, 1900])
def test_each_channel_alone_drives_its_axis(channel, pwm):
    axes = manual_axes(neutral(**{f"ch{channel}": pwm}))
    expected = np.zeros(6)
    # the throttle's (x + 1) / 2 and 2 (t - 0.5) cancel: throttle is norm_input too
    expected[CHANNEL_COLUMN[channel]] = (pwm - 1500) / 400
    np.testing.assert_allclose(axes, expected, atol=1e-12)


@pytest.mark.parametrize("channel", [1, 2, 3, 4, 5, 6])
def test_each_channel_alone_gives_its_factor_column(heavy, channel):
    # half stick: no motor saturates, so each motor's output is half its factor
    out = manual_motor_outputs(heavy.ardupilot.factors, neutral(**{f"ch{channel}": 1700}))
    np.testing.assert_allclose(out, 0.5 * VECTORED_6DOF[:, CHANNEL_COLUMN[channel]])


def test_saturated_sticks_are_normalised_as_ardusub_does(heavy):
    # forward 1 + lateral 1: motor 2's yaw/forward/lateral part is -2, motor 3's +2: that part / 2
    out = manual_motor_outputs(heavy.ardupilot.factors, neutral(ch5=1900, ch6=1900))
    np.testing.assert_allclose(out, [0, -1, 1, 0, 0, 0, 0, 0])
    # pitch 1 + climb 1: motors 5, 6 get -1 - 1 = -2, so the roll/pitch/throttle part is halved
    out = manual_motor_outputs(heavy.ardupilot.factors, neutral(ch1=1900, ch3=1900))
    np.testing.assert_allclose(out, [0, 0, 0, 0, -1, -1, 0, 0])


@pytest.mark.parametrize("channel", [1, 2, 3, 4, 5, 6])
def test_each_channel_alone_gives_each_thruster_the_curves_thrust(heavy, channel):
    u = pilot_thrust(heavy.ardupilot, neutral(**{f"ch{channel}": 1800}))
    # 3/4 stick: output 0.75 factor, PWM 1500 + 300 factor, thrust from the T200 table
    pwm = 1500 + 300 * VECTORED_6DOF[:, CHANNEL_COLUMN[channel]]
    table = {1800: 27.69, 1500: 0.0, 1200: -21.46}
    # motor k drives thruster k; every thruster pushes against its column for a positive thrust
    np.testing.assert_allclose(u, [-table[int(p)] for p in pwm])


def test_a_channel_between_table_points_is_interpolated(heavy):
    u = pilot_thrust(heavy.ardupilot, neutral(ch5=1725))      # forward 0.5625: PWM 1725 and 1275
    hi = 11.21 + (18.53 - 11.21) * 0.5
    lo = -14.37 + (-8.69 + 14.37) * 0.5
    np.testing.assert_allclose(u[:4], [-lo, -lo, -hi, -hi])


def test_the_wrench_of_each_channel_is_in_its_direction(heavy):
    # forward (ch5) +x, lateral (ch6) +y, throttle (ch3) up (-z), yaw (ch4) +r
    for channel, axis, sign in [(5, 0, 1), (6, 1, 1), (3, 2, -1), (4, 5, 1), (2, 3, 1), (1, 4, 1)]:
        tau = heavy.B @ pilot_thrust(heavy.ardupilot, neutral(**{f"ch{channel}": 1800}))
        assert sign * tau[axis] > 5.0, (channel, tau)


def test_channels_for_axes_inverts_manual_axes():
    rng = np.random.default_rng(3)
    for axes in rng.uniform(-1, 1, (50, 6)):
        ch = channels_for_axes(axes, rc_trim=1490)
        full = np.r_[ch, np.full(10, 1500.0)]
        np.testing.assert_allclose(manual_axes(full, rc_trim=1490), axes, atol=1e-12)
    np.testing.assert_allclose(channels_for_axes([0.5, -0.25, 1, -1, 0, 0.75]),
                               # ch1 pitch, ch2 roll, ch3 throttle, ch4 yaw, ch5 forward, ch6 lateral
                               [1400, 1700, 1100, 1900, 1500, 1800])


def test_passthrough_outputs_take_the_rc_channel(heavy):
    functions = default_functions()
    functions[0] = 51 + 7            # SERVO1_FUNCTION = RCIN8
    functions[4] = 51 + 9            # SERVO5_FUNCTION = RCIN10
    ch = neutral(ch8=1800, ch10=1250)
    out = servo_outputs(manual_motor_outputs(heavy.ardupilot.factors, ch), ch, functions)
    assert out[0] == 1800 and out[4] == 1250
    np.testing.assert_array_equal(out[[1, 2, 3, 5, 6, 7]], 1500)
    u = pilot_thrust(heavy.ardupilot, ch, functions)
    np.testing.assert_allclose(u, [-27.69, 0, 0, 0, 14.37, 0, 0, 0])
    # disarmed: the motors stop, the passthrough outputs carry their channels on (output_ch)
    pushed = neutral(ch5=1900, ch8=1800, ch10=1250)
    disarmed = servo_outputs(manual_motor_outputs(heavy.ardupilot.factors, pushed), pushed, functions, armed=False)
    np.testing.assert_array_equal(disarmed[:8], [1800, 1500, 1500, 1500, 1250, 1500, 1500, 1500])
    np.testing.assert_allclose(pilot_thrust(heavy.ardupilot, pushed, functions, armed=False),
                               [-27.69, 0, 0, 0, 14.37, 0, 0, 0])
    np.testing.assert_array_equal(pilot_thrust(heavy.ardupilot, pushed, armed=False), 0)   # all motors: stopped


def test_a_motor_on_another_output(heavy):
    functions = default_functions()
    functions[0], functions[1] = 34, 33          # motors 1 and 2 swapped on outputs 1 and 2
    ch = neutral(ch6=1900)                        # lateral: motor 1 +1, motor 2 -1
    out = servo_outputs(manual_motor_outputs(heavy.ardupilot.factors, ch), ch, functions)
    assert out[0] == 1100 and out[1] == 1900


def _joystick(x, y, z, r, gain, thr_gain):
    # transform_manual_control_to_rc_override, line by line, in C's single precision
    f = np.float32
    rpy_scale = f(0.4 * float(f(gain)))
    throttle_scale = f(0.8 * float(f(gain)) * float(f(thr_gain)))
    throttle_base = int(f(1500) - f(500) * throttle_scale)              # int16_t = float: truncation
    def c(v):
        return min(max(int(v), 1100), 1900)                             # constrain_int16(int16_t(v), ...)
    return [c(1500), c(1500), c(f(z) * throttle_scale + f(throttle_base)), c(f(r) * rpy_scale + f(1500)),
            c(f(x) * rpy_scale + f(1500)), c(f(y) * rpy_scale + f(1500)), 1500, 1500, 1100, 1100, 1100]


def test_manual_control_channels_follow_ardusubs_joystick_formula():
    assert joystick_gain() == 0.5 and joystick_gain(2.0) == 1.0 and joystick_gain(0.05) == 0.25
    # the default gain 0.5: full stick is +-200 us, throttle 0..1000 is 1300..1700
    np.testing.assert_array_equal(manual_control_channels(1000, -1000, 1000, 0),
                                  [1500, 1500, 1700, 1500, 1700, 1300, 1500, 1500, 1100, 1100, 1100])
    np.testing.assert_array_equal(manual_control_channels(0, 0, 500, -1000)[[2, 3, 4, 5]], [1500, 1300, 1500, 1500])
    assert manual_control_channels(0, 0, 0, 0)[2] == 1300
    # truncation, not rounding: -1 * 0.2 + 1500 = 1499.8 -> 1499
    assert manual_control_channels(-1, 7, 500, 0)[[4, 5]].tolist() == [1499, 1501]
    # JS_THR_GAIN 2 at gain 1: throttleBase 700, clipped at 1100
    np.testing.assert_array_equal(manual_control_channels(0, 0, [0, 250, 500, 1000][1], 0, 1.0, 2.0)[2], 1100)
    rng = np.random.default_rng(7)
    for x, y, r, z, g, t in zip(*rng.integers(-1000, 1001, (3, 200)), rng.integers(0, 1001, 200),
                                rng.uniform(0.1, 1, 200), rng.uniform(0.5, 4, 200), strict=True):
        assert manual_control_channels(x, y, z, r, g, t).tolist() == _joystick(x, y, z, r, g, t)
