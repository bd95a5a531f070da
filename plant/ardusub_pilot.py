"""ArduSub's pilot path: RC channel PWM to normalised axes, axes to motor outputs, outputs to thrust.

What an ArduSub vehicle in MANUAL does with a pilot's ``RC_CHANNELS_OVERRIDE``, as pure
functions of the vehicle's ``[ardupilot]`` table (:mod:`auvtrack.plant.ardupilot`, whose one
mixer, :func:`~auvtrack.plant.ardupilot.mix_vectored_6dof`, and one curve,
:class:`~auvtrack.plant.ardupilot.ThrustCurve`, these reuse):

1. :func:`norm_input` is ``RC_Channel::norm_input`` (``libraries/RC_Channel/RC_Channel.cpp``):
   ``(pwm - RCn_TRIM) / (RCn_MAX - RCn_TRIM)`` above trim, ``/ (RCn_TRIM - RCn_MIN)`` below,
   clipped to [-1, 1]. It applies NO dead zone: ``RCn_DZ`` enters only
   :func:`norm_input_dz` (``RC_Channel::norm_input_dz``), which ArduSub's MANUAL does not call.
2. :func:`manual_axes` is ``ModeManual::run`` (``ArduSub/mode_manual.cpp``) with ArduSub's
   channel map (``ArduSub/radio.cpp``, ``Sub::init_rc_in``: 1 pitch, 2 roll, 3 throttle, 4 yaw,
   5 forward, 6 lateral): ``set_roll(norm(ch2))``, ``set_pitch(norm(ch1))``,
   ``set_yaw(norm(ch4) * ACRO_YAW_P / default)``, ``set_throttle((norm(ch3) + 1) / 2)`` and the
   mixer's ``get_throttle_bidirectional() = clip(2 (throttle - 0.5), -1, 1)``
   (``libraries/AP_Motors/AP_Motors_Class.h``), ``set_forward(norm(ch5))``,
   ``set_lateral(norm(ch6))``. The throttle's offset and its undoing cancel: the mixer's
   throttle is ``norm(ch3)``, + climbs.
3. :func:`manual_motor_outputs` mixes them with the frame's rows
   (``AP_Motors6DOF::output_armed_stabilizing_vectored_6dof``, saturation as it does).
4. :func:`servo_outputs` is what each servo output carries: ``SERVOn_FUNCTION`` 33..40
   (``k_motor1..8``, ``libraries/SRV_Channel/SRV_Channel.h``) the motor's PWM
   (``AP_Motors6DOF::calc_thrust_to_pwm``: :func:`~auvtrack.plant.ardupilot.motor_pwm`),
   51..66 (``k_rcin1..16``) the RC channel's PWM passed through. Disarmed, the motors' outputs
   carry 1500 us and the passthrough outputs still their channels: ``SRV_Channel::output_ch``
   (``libraries/SRV_Channel/SRV_Channel_aux.cpp``) writes ``radio_in`` whether armed or not.
5. :func:`pilot_thrust` turns those into each thruster's thrust (N) through the curve
   (:func:`~auvtrack.plant.ardupilot.servo_thrust`).

:func:`channels_for_axes` is :func:`manual_axes`'s inverse (the PWM, unrounded, that gives
each axis), for a link that flies an ArduSub vehicle. :func:`manual_control_channels` is what
ArduSub makes of a joystick's ``MANUAL_CONTROL``: the RC overrides it sets
(``Sub::transform_manual_control_to_rc_override``, ``ArduSub/joystick.cpp``).
"""

import numpy as np

from .ardupilot import AXES, PWM_MAX, PWM_MIN, PWM_STOP, mix_vectored_6dof, motor_pwm, servo_thrust

__all__ = ["RC_MIN", "RC_TRIM", "RC_MAX", "RC_CHANNELS", "PILOT_CHANNELS", "DEAD_ZONES", "RC_OVERRIDE_TIME",
           "MOTOR_FUNCTIONS", "RCIN_FUNCTIONS", "JS_GAIN_DEFAULT", "JS_GAIN_MIN", "JS_GAIN_MAX", "JS_THR_GAIN",
           "norm_input", "norm_input_dz", "manual_axes", "channels_for_axes",
           "manual_motor_outputs", "default_functions", "servo_outputs", "pilot_thrust", "joystick_gain",
           "manual_control_channels"]

#: ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` defaults (us), ``RC_Channel::var_info``.
RC_MIN, RC_TRIM, RC_MAX = 1100, 1500, 1900
#: The RC channels ArduPilot reads (``NUM_RC_CHANNELS``; ``RC_CHANNELS_OVERRIDE`` carries 18).
RC_CHANNELS = 16
#: ArduSub's channel (1-based) of each pilot axis, ``Sub::init_rc_in``.
PILOT_CHANNELS = {"pitch": 1, "roll": 2, "throttle": 3, "yaw": 4, "forward": 5, "lateral": 6}
#: ``RC1_DZ`` .. ``RC6_DZ`` defaults (us), ``Sub::init_rc_in``'s ``set_default_dead_zone``.
DEAD_ZONES = (30, 30, 30, 40, 30, 30)
#: ``RC_OVERRIDE_TIME`` default (s), ``RC_Channels::var_info``: 0 disables overrides, -1 never
#: times out.
RC_OVERRIDE_TIME = 3.0
#: ``SERVOn_FUNCTION`` of motors 1..8 (``k_motor1`` .. ``k_motor8``).
MOTOR_FUNCTIONS = range(33, 41)
#: ``SERVOn_FUNCTION`` passing RC inputs 1..16 through (``k_rcin1`` .. ``k_rcin16``).
RCIN_FUNCTIONS = range(51, 67)
#: ``JS_GAIN_DEFAULT``, ``JS_GAIN_MIN``, ``JS_GAIN_MAX``, ``JS_THR_GAIN`` defaults
#: (``ArduSub/Parameters.cpp``).
JS_GAIN_DEFAULT, JS_GAIN_MIN, JS_GAIN_MAX, JS_THR_GAIN = 0.5, 0.25, 1.0, 1.0


def norm_input(pwm, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX, reverse=False):
    """RC pulse widths normalised to [-1, 1] about trim, as ``RC_Channel::norm_input`` does.

    Parameters
    ----------
    pwm : array_like
        Pulse widths (us), ``radio_in``.
    rc_min, rc_trim, rc_max : int or array_like
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us).
    reverse : bool or array_like
        ``RCn_REVERSED``.

    Returns
    -------
    ndarray
        0 at trim, +-1 at the ends, clipped beyond them; 0 on the side of trim whose end is
        not beyond it (``RCn_MAX <= RCn_TRIM`` or ``RCn_MIN >= RCn_TRIM``). No dead zone.
    """
    p, lo, mid, hi = (np.asarray(a, float) for a in (pwm, rc_min, rc_trim, rc_max))
    sign = np.where(np.asarray(reverse, bool), -1.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        below = np.where(lo >= mid, 0.0, sign * (p - mid) / (mid - lo))
        above = np.where(hi <= mid, 0.0, sign * (p - mid) / (hi - mid))
    return np.clip(np.where(p < mid, below, above), -1.0, 1.0)


def norm_input_dz(pwm, dead_zone, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX, reverse=False):
    """RC pulse widths normalised to [-1, 1] outside a dead zone, as ``RC_Channel::norm_input_dz``.

    Parameters
    ----------
    pwm : array_like
        Pulse widths (us), ``radio_in``.
    dead_zone : int or array_like
        ``RCn_DZ`` (us): within ``trim +- dead_zone`` the result is 0.
    rc_min, rc_trim, rc_max : int or array_like
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us).
    reverse : bool or array_like
        ``RCn_REVERSED``.

    Returns
    -------
    ndarray
        ``(pwm - (trim - dz)) / (trim - dz - min)`` below the dead zone, ``(pwm - (trim + dz)) /
        (max - trim - dz)`` above it, 0 in it, clipped to [-1, 1].
    """
    p, lo, mid, hi, dz = (np.asarray(a, float) for a in (pwm, rc_min, rc_trim, rc_max, dead_zone))
    dz_min, dz_max = mid - dz, mid + dz
    sign = np.where(np.asarray(reverse, bool), -1.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        below = sign * (p - dz_min) / (dz_min - lo)
        above = sign * (p - dz_max) / (hi - dz_max)
    out = np.where((p < dz_min) & (dz_min > lo), below, np.where((p > dz_max) & (hi > dz_max), above, 0.0))
    return np.clip(out, -1.0, 1.0)


def _channel_table(values, default, name):
    a = np.broadcast_to(np.asarray(default if values is None else values, float), (RC_CHANNELS,))
    if a.shape != (RC_CHANNELS,):
        raise ValueError(f"{name}: one value per RC channel 1..{RC_CHANNELS}")
    return a


def manual_axes(channels, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX, reverse=False, yaw_scale=1.0):
    """The mixer's six demands for RC channels, as ArduSub's MANUAL sets them (``ModeManual::run``).

    Parameters
    ----------
    channels : array_like, shape (>= 6,)
        RC channels 1.. as ``radio_in`` (us): 1 pitch, 2 roll, 3 throttle, 4 yaw, 5 forward,
        6 lateral (:data:`PILOT_CHANNELS`).
    rc_min, rc_trim, rc_max : int or array_like, shape (16,)
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us), one value for all channels or one per channel.
    reverse : bool or array_like, shape (16,)
        ``RCn_REVERSED``.
    yaw_scale : float
        ``ACRO_YAW_P`` over its default (1 unless the parameter was changed).

    Returns
    -------
    ndarray, shape (6,)
        Roll, pitch, yaw, throttle, forward, lateral (:data:`~auvtrack.plant.ardupilot.AXES`
        order), each in [-1, 1]; throttle + climbs.
    """
    ch = np.zeros(RC_CHANNELS)
    given = np.asarray(channels, float)[:RC_CHANNELS]
    ch[:given.size] = given
    norm = norm_input(ch, _channel_table(rc_min, RC_MIN, "rc_min"), _channel_table(rc_trim, RC_TRIM, "rc_trim"),
                      _channel_table(rc_max, RC_MAX, "rc_max"), _channel_table(reverse, False, "reverse") != 0)
    axis = {name: float(norm[k - 1]) for name, k in PILOT_CHANNELS.items()}
    axis["yaw"] *= yaw_scale
    throttle = (axis["throttle"] + 1.0) / 2.0                       # set_throttle
    axis["throttle"] = float(np.clip(2.0 * (throttle - 0.5), -1.0, 1.0))   # get_throttle_bidirectional
    return np.array([axis[name] for name in AXES])


def channels_for_axes(axes, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX, yaw_scale=1.0):
    """The RC channels 1..6 (us, unrounded) whose :func:`manual_axes` are ``axes``: its inverse.

    Parameters
    ----------
    axes : array_like, shape (6,)
        Roll, pitch, yaw, throttle, forward, lateral, each in [-1, 1] (clipped).
    rc_min, rc_trim, rc_max : int or array_like, shape (16,)
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us), one value for all channels or one per channel.
    yaw_scale : float
        ``ACRO_YAW_P`` over its default.

    Returns
    -------
    ndarray, shape (6,)
        Pulse widths (us) of channels 1..6 in channel order (pitch, roll, throttle, yaw,
        forward, lateral); round them to whole us for the wire.
    """
    a = dict(zip(AXES, np.clip(np.asarray(axes, float), -1.0, 1.0), strict=True))
    a["yaw"] = float(np.clip(a["yaw"] / yaw_scale, -1.0, 1.0))
    order = sorted(PILOT_CHANNELS, key=PILOT_CHANNELS.get)
    x = np.array([a[name] for name in order])
    lo, mid, hi = (_channel_table(v, d, n)[:6] for v, d, n in ((rc_min, RC_MIN, "rc_min"),
                                                              (rc_trim, RC_TRIM, "rc_trim"),
                                                              (rc_max, RC_MAX, "rc_max")))
    return np.where(x >= 0.0, mid + x * (hi - mid), mid + x * (mid - lo))


def manual_motor_outputs(factors, channels, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX, reverse=False,
                         yaw_scale=1.0, motor_reverse=None):
    """ArduSub's motor outputs in [-1, 1] for RC channels in MANUAL: :func:`manual_axes` mixed by
    the frame's rows (``output_armed_stabilizing_vectored_6dof``).

    Parameters
    ----------
    factors : array_like, shape (m, 6)
        The frame's rows (``ArduPilotFrame.factors``).
    channels : array_like, shape (>= 6,)
        RC channels 1.. (us).
    rc_min, rc_trim, rc_max : int or array_like, shape (16,)
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us).
    reverse : bool or array_like, shape (16,)
        ``RCn_REVERSED``.
    yaw_scale : float
        ``ACRO_YAW_P`` over its default.
    motor_reverse : array_like, shape (m,), optional
        ``MOT_n_DIRECTION`` (+-1); default all +1.

    Returns
    -------
    ndarray, shape (m,)
        Each motor's output in [-1, 1] (``_thrust_rpyt_out``), before ``calc_thrust_to_pwm``.
    """
    roll, pitch, yaw, throttle, forward, lateral = manual_axes(channels, rc_min, rc_trim, rc_max, reverse, yaw_scale)
    return mix_vectored_6dof(factors, roll, pitch, yaw, throttle, forward, lateral, reverse=motor_reverse)


def default_functions(n_outputs=16):
    """ArduSub's default ``SERVOn_FUNCTION``: motor ``n`` on output ``n`` for 1..8, 0 beyond.

    Parameters
    ----------
    n_outputs : int
        Servo outputs (16).

    Returns
    -------
    ndarray of int, shape (n_outputs,)
    """
    out = np.zeros(n_outputs, np.int64)
    k = min(n_outputs, len(MOTOR_FUNCTIONS))
    out[:k] = np.asarray(MOTOR_FUNCTIONS)[:k]
    return out


def servo_outputs(motor_outputs, channels, functions=None, armed=True, pwm_min=PWM_MIN, pwm_max=PWM_MAX):
    """The PWM (us) on each servo output for the motors' outputs and the RC channels.

    Parameters
    ----------
    motor_outputs : array_like, shape (m,)
        ArduSub's motor outputs in [-1, 1] (:func:`manual_motor_outputs`).
    channels : array_like, shape (>= 1,)
        RC channels 1.. as ``radio_in`` (us; 0 for a channel without a pulse).
    functions : array_like of int, shape (16,), optional
        ``SERVOn_FUNCTION`` per output: 33..32+m motor ``f - 32`` through ``calc_thrust_to_pwm``,
        51..66 RC channel ``f - 50`` passed through, anything else no pulse (0). Default
        :func:`default_functions`.
    armed : bool
        Disarmed, every motor output carries 1500 us (``AP_Motors6DOF::output_to_motors``,
        ``SHUT_DOWN``); a passthrough output carries its channel armed or not
        (``SRV_Channel::output_ch``, ``libraries/SRV_Channel/SRV_Channel_aux.cpp``, never asks).
    pwm_min, pwm_max : int
        ``MOT_PWM_MIN``, ``MOT_PWM_MAX`` (us).

    Returns
    -------
    ndarray, shape (16,)
        Pulse widths (us).
    """
    f = default_functions() if functions is None else np.asarray(functions, np.int64)
    ch = np.zeros(RC_CHANNELS)
    given = np.asarray(channels, float)[:RC_CHANNELS]
    ch[:given.size] = given
    motor = motor_pwm(motor_outputs, pwm_min, pwm_max).astype(float)
    out = np.zeros(f.size)
    is_motor = (f >= MOTOR_FUNCTIONS[0]) & (f < MOTOR_FUNCTIONS[0] + motor.size)
    is_rcin = (f >= RCIN_FUNCTIONS[0]) & (f <= RCIN_FUNCTIONS[-1])
    out[is_motor] = motor[f[is_motor] - MOTOR_FUNCTIONS[0]]
    out[is_rcin] = ch[f[is_rcin] - RCIN_FUNCTIONS[0]]
    if not armed:
        out[is_motor] = PWM_STOP
    return out


def pilot_thrust(frame, channels, functions=None, armed=True, rc_min=RC_MIN, rc_trim=RC_TRIM, rc_max=RC_MAX,
                 reverse=False, yaw_scale=1.0):
    """Each thruster's thrust (N, along its ``direction``) for RC channels in ArduSub's MANUAL.

    Parameters
    ----------
    frame : ArduPilotFrame
        The vehicle's ``[ardupilot]`` table.
    channels : array_like, shape (>= 6,)
        RC channels 1.. (us).
    functions : array_like of int, shape (16,), optional
        ``SERVOn_FUNCTION`` (:func:`servo_outputs`); default motor ``n`` on output ``n``.
    armed : bool
        Disarmed, no thrust from the motors; a passthrough output still drives its thruster.
    rc_min, rc_trim, rc_max : int or array_like, shape (16,)
        ``RCn_MIN``, ``RCn_TRIM``, ``RCn_MAX`` (us).
    reverse : bool or array_like, shape (16,)
        ``RCn_REVERSED``.
    yaw_scale : float
        ``ACRO_YAW_P`` over its default.

    Returns
    -------
    ndarray, shape (n,)
        Thrust per thruster, in the vehicle file's order (N).
    """
    outputs = manual_motor_outputs(frame.factors, channels, rc_min, rc_trim, rc_max, reverse, yaw_scale)
    return servo_thrust(frame, servo_outputs(outputs, channels, functions, armed))


def joystick_gain(gain_default=JS_GAIN_DEFAULT, gain_min=JS_GAIN_MIN, gain_max=JS_GAIN_MAX):
    """The joystick gain ArduSub boots with (``Sub::init_joystick``, ``ArduSub/joystick.cpp``).

    Parameters
    ----------
    gain_default, gain_min, gain_max : float
        ``JS_GAIN_DEFAULT``, ``JS_GAIN_MIN``, ``JS_GAIN_MAX`` (1 is full stick travel).

    Returns
    -------
    float
        ``JS_GAIN_DEFAULT`` kept in [``JS_GAIN_MIN``, ``JS_GAIN_MAX``], then in [0.1, 1]. (With
        ``JS_GAIN_STEPS`` > 1 and the default outside the range ArduSub takes a middle step
        instead; the gain buttons, which change it in flight, are not simulated.)
    """
    return float(np.clip(np.clip(gain_default, gain_min, gain_max), 0.1, 1.0))


def manual_control_channels(x, y, z, r, gain=JS_GAIN_DEFAULT, throttle_gain=JS_THR_GAIN, lights_min=(RC_MIN, RC_MIN)):
    """RC channels 1..11 (us) that ArduSub's joystick path sets for a ``MANUAL_CONTROL``.

    ``Sub::transform_manual_control_to_rc_override`` (``ArduSub/joystick.cpp``) with no button
    pressed, no trim and no input hold: in single precision as ArduSub computes it, each
    channel truncated to a whole us (``constrain_int16``) and kept in 1100..1900.

    Parameters
    ----------
    x, y, z, r : int
        The message's axes: ``x`` forward, ``y`` lateral, ``r`` yaw (-1000..1000, 0 centred),
        ``z`` throttle (0..1000, 500 centred).
    gain : float
        The joystick gain (:func:`joystick_gain`).
    throttle_gain : float
        ``JS_THR_GAIN``.
    lights_min : pair of int
        ``RC9_MIN``, ``RC10_MIN`` (us): lights 1 and 2 as ArduSub boots them, off.

    Returns
    -------
    ndarray of int, shape (11,)
        Channels 1..11: pitch and roll 1500, throttle ``z throttleScale + throttleBase``, yaw
        ``1500 + 0.4 gain r``, forward ``1500 + 0.4 gain x``, lateral ``1500 + 0.4 gain y``,
        camera pan and tilt 1500, lights 1 and 2 ``lights_min``, video switch 1100.
    """
    f32 = np.float32
    g, thr = float(f32(gain)), float(f32(throttle_gain))           # float parameters, double literals
    rpy_scale, throttle_scale = f32(0.4 * g), f32(0.8 * g * thr)
    throttle_base = np.trunc(f32(1500) - f32(500) * throttle_scale)

    def channel(value, scale, base):
        return int(np.clip(np.trunc(f32(value) * scale + f32(base)), RC_MIN, RC_MAX))

    return np.array([RC_TRIM, RC_TRIM, channel(z, throttle_scale, throttle_base), channel(r, rpy_scale, RC_TRIM),
                     channel(x, rpy_scale, RC_TRIM), channel(y, rpy_scale, RC_TRIM), RC_TRIM, RC_TRIM,
                     int(lights_min[0]), int(lights_min[1]), RC_MIN], np.int64)
