"""ArduSub's RC input under ``--firmware ardusub``: the overrides held, their timeout, the outputs.

``RC_CHANNELS_OVERRIDE`` is taken as ``GCS_MAVLINK::handle_rc_channels_override``
(``libraries/GCS_MAVLink/GCS_Common.cpp``) takes it: channels 1-8 are set to any value but
``UINT16_MAX`` (which leaves the channel alone; 0 releases it), channels 9-16 to any value but
0 and ``UINT16_MAX`` (``UINT16_MAX - 1`` releases); 17 and 18 are beyond ArduPilot's 16 RC
channels. An override counts while ``RC_OVERRIDE_TIME`` has not passed since it was set
(``RC_Channel::has_override``, ``libraries/RC_Channel/RC_Channel.cpp``: -1 never times out, 0
disables overrides). A channel whose override was released or timed out keeps the value it
last read: ``RC_Channel::update`` leaves ``radio_in`` alone when there is no override and no RC
receiver was ever seen (a BlueROV2's case). Before any override the channels read 1500 us on
1-6 (the pilot's axes, which ArduSub starts at 1500, ``ArduSub/radio.cpp``), no pulse (0) on
the others. (On a real vehicle ArduSub's pilot-input failsafe, ``FS_PILOT_INPUT``, then sets
1-6 back to 1500 with ``Sub::set_neutral_controls``, ``ArduSub/joystick.cpp``, and by default
disarms; it is compiled out of ArduSub's SITL and not simulated here. Channels 7-16 it never
touches, and a passthrough output carries its channel armed or not: a passthrough thruster
runs on until a zero-thrust pulse is sent.)

``MANUAL_CONTROL`` (:meth:`RcInput.take_joystick`) sets channels 1-11 as ArduSub's joystick
path does (:func:`~auvtrack.plant.ardusub_pilot.manual_control_channels`), with the gain it
boots with (``JS_GAIN_DEFAULT`` kept in ``JS_GAIN_MIN`` .. ``JS_GAIN_MAX``) and ``JS_THR_GAIN``.

The clock is the endpoint's: the wall clock in real time, the vehicle's in lockstep (as
ArduSub's own in SITL lockstep). What the outputs carry and the thrust they give are
:mod:`auvtrack.plant.ardusub_pilot`'s (one mixer, one curve: the JSON physics').

Its parameters (:meth:`RcInput.parameters`), under ArduSub's names: ``SYSID_MYGCS`` (the only
system whose overrides count, default 255), ``RC_OVERRIDE_TIME`` (default 3 s), ``RCn_MIN``,
``RCn_TRIM``, ``RCn_MAX`` (800..2200 us), ``JS_GAIN_DEFAULT``, ``JS_GAIN_MIN``, ``JS_GAIN_MAX``
(0.1..1), ``JS_THR_GAIN`` (0.5..4), ``RCn_DZ`` (0..200 us; ArduSub's MANUAL does not use
it) and ``RCn_REVERSED`` for n = 1..16, and ``SERVOn_FUNCTION`` for n = 1..16: 33 + k - 1
motor k of the frame, 51..66 RC input 1..16 passed through, 0 disabled (not for an output that
drives a thruster); any other value is refused by the parameter protocol. ``FRAME_CONFIG``
(read-only) is the vehicle file's frame in ArduSub's numbers.
"""

import math

import numpy as np

from ..plant.ardupilot import servo_thrust
from ..plant.ardusub_pilot import (
    DEAD_ZONES,
    JS_GAIN_DEFAULT,
    JS_GAIN_MAX,
    JS_GAIN_MIN,
    JS_THR_GAIN,
    MOTOR_FUNCTIONS,
    RC_CHANNELS,
    RC_MAX,
    RC_MIN,
    RC_OVERRIDE_TIME,
    RC_TRIM,
    RCIN_FUNCTIONS,
    default_functions,
    joystick_gain,
    manual_control_channels,
    manual_motor_outputs,
    servo_outputs,
)
from .parameters import Parameter

__all__ = ["RcInput", "GCS_SYSID", "NEUTRAL", "FRAME_CONFIG"]

#: ``SYSID_MYGCS`` default (``ArduSub/Parameters.cpp``).
GCS_SYSID = 255
#: What each RC channel reads before its first override (us).
NEUTRAL = np.array([1500.0] * 6 + [0.0] * (RC_CHANNELS - 6))
_UINT16_MAX = 65535
#: ArduSub's ``FRAME_CONFIG`` (``sub_frame_t``, ``libraries/AP_Motors/AP_Motors6DOF.h``) of each frame.
FRAME_CONFIG = {"vectored_6dof": 2}


class RcInput:
    """The RC channels as ArduSub holds them, and the thrust its MANUAL gives them.

    Parameters
    ----------
    frame : ArduPilotFrame
        The vehicle's ``[ardupilot]`` table.

    Attributes
    ----------
    gcs_sysid : int
        ``SYSID_MYGCS``.
    timeout : float
        ``RC_OVERRIDE_TIME`` (s).
    functions : ndarray of int, shape (16,)
        ``SERVOn_FUNCTION``.
    radio_in : ndarray, shape (16,)
        The channels (us) as last read (RC_CHANNELS reports them).
    servo : ndarray, shape (16,)
        The servo outputs (us) last written (SERVO_OUTPUT_RAW reports them).
    """

    def __init__(self, frame):
        self.frame = frame
        self.gcs_sysid, self.timeout = GCS_SYSID, RC_OVERRIDE_TIME
        self.rc_min, self.rc_trim = np.full(RC_CHANNELS, float(RC_MIN)), np.full(RC_CHANNELS, float(RC_TRIM))
        self.rc_max = np.full(RC_CHANNELS, float(RC_MAX))
        self.dead_zone = np.array(list(DEAD_ZONES) + [0] * (RC_CHANNELS - len(DEAD_ZONES)), float)
        self.reverse = np.zeros(RC_CHANNELS)
        self.functions = default_functions(RC_CHANNELS)
        self.js_gain = [JS_GAIN_DEFAULT, JS_GAIN_MIN, JS_GAIN_MAX, JS_THR_GAIN]
        self.radio_in, self.servo = NEUTRAL.copy(), np.full(RC_CHANNELS, 1500.0)
        self.release()

    def release(self):
        """No channel overridden (a session's start); each keeps the value it reads."""
        self._value = np.zeros(RC_CHANNELS)
        self._set_at = np.full(RC_CHANNELS, -math.inf)

    def take(self, channels, t):
        """Take an ``RC_CHANNELS_OVERRIDE``'s ``chan1_raw .. chan18_raw`` at time ``t`` (s).

        Parameters
        ----------
        channels : sequence of int
            The message's channels (us), 1 first.
        t : float
            The endpoint's clock (s).
        """
        for i, v in enumerate(list(channels)[:RC_CHANNELS]):
            v = int(v)
            if v == _UINT16_MAX or i >= 8 and v == 0:
                continue
            self._value[i] = 0.0 if i >= 8 and v == _UINT16_MAX - 1 else float(v)
            self._set_at[i] = t
        self.read(t)

    def take_joystick(self, x, y, z, r, t):
        """Take a ``MANUAL_CONTROL``'s axes at time ``t`` (s) as ArduSub's joystick path does:
        overrides of channels 1-11 (:func:`~auvtrack.plant.ardusub_pilot.manual_control_channels`).

        Parameters
        ----------
        x, y, z, r : int
            Forward, lateral, throttle (0..1000, 500 centred) and yaw (-1000..1000).
        t : float
            The endpoint's clock (s).
        """
        gain_default, gain_min, gain_max, throttle_gain = self.js_gain
        channels = manual_control_channels(x, y, z, r, joystick_gain(gain_default, gain_min, gain_max), throttle_gain,
                                           (self.rc_min[8], self.rc_min[9]))
        self._value[:channels.size] = channels
        self._set_at[:channels.size] = t
        self.read(t)

    def read(self, t):
        """The channels (us) at time ``t`` (s): each override while it counts, else the last read
        (``RC_Channel::update`` with no RC receiver).
        """
        live = self._value > 0
        if self.timeout >= 0:
            live &= (t - self._set_at) < self.timeout
        self.radio_in = np.where(live, self._value, self.radio_in)
        return self.radio_in

    def thrust(self, t, armed):
        """Each thruster's thrust (N) at time ``t`` (s): the channels mixed as ArduSub's MANUAL
        mixes them, or passed through, on the outputs ``SERVOn_FUNCTION`` says.

        Parameters
        ----------
        t : float
            The endpoint's clock (s).
        armed : bool
            Whether the vehicle is armed: disarmed, the motors' outputs carry 1500 us (no thrust)
            and the passthrough outputs their channels still (``SRV_Channel::output_ch``).

        Returns
        -------
        ndarray, shape (n,)
            Thrust per thruster (N), in the vehicle file's order.
        """
        ch = self.read(t)
        outputs = manual_motor_outputs(self.frame.factors, ch, self.rc_min, self.rc_trim, self.rc_max,
                                       self.reverse != 0)
        self.servo = servo_outputs(outputs, ch, self.functions, armed)
        return servo_thrust(self.frame, self.servo)

    def _function_ok(self, output, value):
        motors = len(self.frame.factors)
        if value == 0:
            return output + 1 not in set(self.frame.motors.tolist())       # a thruster's output is never disabled
        return (MOTOR_FUNCTIONS[0] <= value < MOTOR_FUNCTIONS[0] + motors
                or RCIN_FUNCTIONS[0] <= value <= RCIN_FUNCTIONS[-1])

    def parameters(self):
        """ArduSub's parameters of the RC input and the outputs (the module docstring).

        Returns
        -------
        list of Parameter
        """
        def array_parameter(name, array, i, low, high, doc, valid=None):
            def set_(value):
                array[i] = value
            return Parameter(name, lambda: float(array[i]), set_, low, high, doc, valid=valid)

        def whole(value):
            return value == int(value)

        def set_sysid(value):
            self.gcs_sysid = int(value)

        def set_timeout(value):
            self.timeout = value

        def js_parameter(name, i, low, high, doc):
            def set_(value):
                self.js_gain[i] = value
            return Parameter(name, lambda: float(self.js_gain[i]), set_, low, high, doc)

        table = [Parameter("SYSID_MYGCS", lambda: float(self.gcs_sysid), set_sysid, 1, 255,
                           "the ground station's system id: only its RC overrides count", valid=whole),
                 Parameter("RC_OVERRIDE_TIME", lambda: self.timeout, set_timeout, -1.0, 120.0,
                           "an RC override counts this long after it was set (s); -1 for ever, 0 never"),
                 Parameter("FRAME_CONFIG", lambda: float(FRAME_CONFIG[self.frame.frame]),
                           doc="the frame whose mixer rows drive the thrusters (the vehicle file's)"),
                 js_parameter("JS_GAIN_DEFAULT", 0, 0.1, 1.0, "MANUAL_CONTROL's joystick gain (1: full travel)"),
                 js_parameter("JS_GAIN_MIN", 1, 0.1, 0.8, "the joystick gain's lowest value"),
                 js_parameter("JS_GAIN_MAX", 2, 0.2, 1.0, "the joystick gain's highest value"),
                 js_parameter("JS_THR_GAIN", 3, 0.5, 4.0, "MANUAL_CONTROL's throttle gain, times the joystick gain")]
        for i in range(RC_CHANNELS):
            n = i + 1
            table += [array_parameter(f"RC{n}_MIN", self.rc_min, i, 800, 2200, "RC minimum (us)", whole),
                      array_parameter(f"RC{n}_TRIM", self.rc_trim, i, 800, 2200, "RC trim (us)", whole),
                      array_parameter(f"RC{n}_MAX", self.rc_max, i, 800, 2200, "RC maximum (us)", whole),
                      array_parameter(f"RC{n}_REVERSED", self.reverse, i, 0, 1, "1: RC input reversed", whole),
                      array_parameter(f"RC{n}_DZ", self.dead_zone, i, 0, 200, "RC dead zone (us)", whole)]
        for i in range(RC_CHANNELS):
            table.append(array_parameter(f"SERVO{i + 1}_FUNCTION", self.functions, i, 0, 66,
                                         "33..40: motor 1..8; 51..66: RC input 1..16 passed through; 0: off",
                                         lambda v, i=i: whole(v) and self._function_ok(i, int(v))))
        return table
