"""ArduSub's pilot input under ``--firmware ardusub``: ``RC_CHANNELS_OVERRIDE``, in real time and
in lockstep. A handler beside the ground station's (:mod:`auvtrack.hil.ground`) and the link's
(:mod:`auvtrack.hil.lockstep`), ``handler(endpoint, msg, peer, now) -> outcome``.

Who: as ArduSub, only the system ``SYSID_MYGCS`` (``GCS_MAVLINK::handle_rc_channels_override``
ignores any other; here it is also refused as ``sysid`` and told why), and, as the endpoint,
only the session peer while armed (``not_session_peer``, ``no_session``).

Real time (as ArduSub): in MANUAL the channels are held (:class:`~auvtrack.hil.rc_input.RcInput`)
until the next override or ``RC_OVERRIDE_TIME``, and each physics step mixes them; in ALT_HOLD
they are the endpoint's pilot axes for its autopilot (:mod:`auvtrack.hil.ground`'s reading:
surge, sway and yaw), which ArduSub's ALT_HOLD is not.

Lockstep (auvtrack's extension; ArduSub has none over MAVLink): while armed in MANUAL, each
override from the session peer advances the vehicle exactly one ``dt`` with those channels and is
answered at once with ATTITUDE, LOCAL_POSITION_NED and SCALED_PRESSURE2 stamped with the new
``time_boot_ms``. A frame whose MAVLink header ``seq`` and channels are the last applied
frame's is a repeat (its answer was lost): answered again, not stepped. Without a frame the
vehicle's time stands still.

``MANUAL_CONTROL`` (ArduSub's joystick, QGroundControl's, ``ArduSub/joystick.cpp``): as
ArduSub's ``GCS_MAVLINK_Sub::handle_message``, only from ``SYSID_MYGCS`` and addressed to this
vehicle, and as the endpoint only from the session peer while armed. Its axes become overrides
of channels 1-11 (``transform_manual_control_to_rc_override``:
:meth:`~auvtrack.hil.rc_input.RcInput.take_joystick`) that feed the same RC path, so in MANUAL
they are mixed as an ``RC_CHANNELS_OVERRIDE`` is; its buttons are ignored (ArduSub's button
functions, ``BTNn_FUNCTION``, are not simulated: arm and set modes with ``COMMAND_LONG``). In
ALT_HOLD it is the endpoint's pilot axes, as the ground station's handler reads it. In lockstep
it sets the channels without a step (only an ``RC_CHANNELS_OVERRIDE`` frame steps).
"""

from ..links.messages import mavlink
from . import ground
from .addressing import for_vehicle

__all__ = ["HANDLERS", "LOCKSTEP_REPLY"]

#: The answer to each lockstep override frame, in this order.
LOCKSTEP_REPLY = ("ATTITUDE", "LOCAL_POSITION_NED", "SCALED_PRESSURE2")
_CHANNELS = tuple(f"chan{i}_raw" for i in range(1, 19))


def _reply(ep, addr):
    for name in LOCKSTEP_REPLY:
        ep.outbox.send_named(name, addr)


def _pilot_gate(ep, msg, peer, now, component=True):
    """Who may pilot and in which mode (the module docstring): the refusal's outcome, "alt_hold"
    (the endpoint's pilot axes take it) or None (MANUAL: take it).
    """
    if not for_vehicle(msg, component):
        return ep.reject("target")
    rc, addr = ep.firmware.rc, peer[0]
    if peer[1] != rc.gcs_sysid:
        ep.outbox.tell(addr, f"pilot input ignored: from system {peer[1]}, not SYSID_MYGCS {rc.gcs_sysid}", now,
                       mavlink.MAV_SEVERITY_WARNING)
        return ep.reject("sysid")
    if not ep.keeper.armed:
        ep.outbox.tell_once(addr, "pilot input ignored: not armed; arm first", ground.input_state(ep))
        return ep.reject("no_session")
    if not ep.keeper.is_peer(peer):
        ep.outbox.tell(addr, ep.keeper.busy_text(), now)
        return ep.reject("not_session_peer")
    if ep.flight_mode == "ALT_HOLD":
        return "alt_hold"
    if ep.flight_mode != "MANUAL":
        ep.outbox.tell_once(addr, f"pilot input ignored: mode {ep.flight_mode}, not MANUAL", ground.input_state(ep))
        return ep.reject("not_manual")
    return None


def _rc_channels_override(ep, msg, peer, now):
    """Take an ``RC_CHANNELS_OVERRIDE`` (the module docstring); returns the outcome."""
    refused = _pilot_gate(ep, msg, peer, now)
    if refused == "alt_hold":
        return ground.HANDLERS["RC_CHANNELS_OVERRIDE"](ep, msg, peer, now)
    if refused is not None:
        return refused
    rc, addr = ep.firmware.rc, peer[0]
    channels = tuple(int(getattr(msg, c, 65535)) for c in _CHANNELS)
    if ep.mode == "realtime":
        rc.take(channels, now)
        return "piloted"
    session, frame = ep.keeper.session, (msg.get_seq(), channels)
    if frame == session.last_controls:
        _reply(ep, addr)                          # its answer was lost: again, without a step
        return "repeated"
    rc.take(channels, ep.t)
    u = rc.thrust(ep.t, True)
    ep.commander.apply_command(u)
    if not ep.advance(u, now):
        return ep.reject("diverged")
    session.last_controls = frame
    _reply(ep, addr)
    return "applied"


def _manual_control(ep, msg, peer, now):
    """Take a ``MANUAL_CONTROL`` (the module docstring); returns the outcome."""
    refused = _pilot_gate(ep, msg, peer, now, component=False)
    if refused == "alt_hold":
        return ground.HANDLERS["MANUAL_CONTROL"](ep, msg, peer, now)
    if refused is not None:
        return refused
    ep.firmware.rc.take_joystick(msg.x, msg.y, msg.z, msg.r, now if ep.mode == "realtime" else ep.t)
    return "piloted"


#: Message type -> handler, taking over from the ground station's under ``--firmware ardusub``.
HANDLERS = {"RC_CHANNELS_OVERRIDE": _rc_channels_override, "MANUAL_CONTROL": _manual_control}
