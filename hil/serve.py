"""``auvtrack serve``: run a vehicle endpoint until SIGINT or SIGTERM."""

import json
import signal
import sys
import traceback

from ..links.messages import load_signing_key
from ..plant import load_vehicle
from ..plant.disturbances import DISTURBANCES
from .autopilot import Autopilot
from .endpoint import VehicleEndpoint
from .flat_earth import DEFAULT_ORIGIN

__all__ = ["serve"]


def serve(vehicle, mode="lockstep", bind="127.0.0.1", port=0, dt=0.01, eta0=(0.0,) * 6, disturbance="none",
          signing_key_file=None, publish_hz=None, command_timeout=0.5, session_timeout=5.0, outs=(),
          origin=DEFAULT_ORIGIN, surface=True, autopilot=None, gains=None, navigation=None, seabed=100.0,
          model_scale=1.0, mode_numbers="px4", firmware="px4", out=sys.stdout, err=sys.stderr):
    """Run an endpoint in this process.

    ``autopilot`` names the controller of the onboard autopilot (a key of
    :data:`~auvtrack.CONTROLLERS`; None: none), ``gains`` its gains (None: its defaults for the
    vehicle); ``disturbance`` a key of :data:`~auvtrack.plant.disturbances.DISTURBANCES` (the
    default ``"none"``: a vehicle at rest stays at rest; the paper's is an experiment's input, asked
    for by name); ``navigation`` is ``"ins"`` or ``"truth"`` (None: ``"ins"`` with an autopilot,
    ``"truth"`` without), ``seabed`` the flat seabed's depth (m), ``model_scale`` the factor of the
    autopilot's model of the vehicle (:meth:`~auvtrack.plant.Vehicle.scaled`; the scenarios'
    ``model_factor``, 0.8 for the paper's; 1: the exact model), ``mode_numbers`` how ambiguous
    mode numbers are read (:data:`~auvtrack.hil.modes.MODE_NUMBERINGS`), ``firmware`` what the vehicle
    presents itself as (:mod:`auvtrack.hil.firmware`). The other arguments are
    :class:`~auvtrack.hil.endpoint.VehicleEndpoint`'s.

    Prints ``listening on HOST:PORT`` first (``port=0`` picks a free port), session events to
    ``err``, and a JSON summary when stopped by SIGINT/SIGTERM. Returns 0.

    Raises
    ------
    ValueError
        A bad argument or a vehicle the endpoint cannot serve (before it listens).
    """
    if disturbance not in DISTURBANCES:
        raise ValueError(f"--disturbance must be one of {sorted(DISTURBANCES)} (got {disturbance!r})")
    key = load_signing_key(signing_key_file) if signing_key_file else None
    v = load_vehicle(vehicle)
    if model_scale != 1.0 and autopilot is None:
        raise ValueError("--model-scale needs --autopilot CONTROLLER (it is the autopilot's model of the vehicle)")
    pilot = None if autopilot is None else Autopilot(v, dt, autopilot, gains=gains,
                                                     model=None if model_scale == 1.0 else v.scaled(model_scale))
    if navigation is None:
        navigation = "truth" if pilot is None else "ins"

    def log(text):
        print(f"auvtrack serve: {text}", file=err, flush=True)

    try:
        ep = VehicleEndpoint(v, dt, eta0=eta0, mode=mode, bind=(bind, port),
                             disturbance=DISTURBANCES[disturbance], signing_key=key, publish_hz=publish_hz,
                             command_timeout=command_timeout, session_timeout=session_timeout, log=log, out=outs,
                             origin=origin, surface=surface, autopilot=pilot, navigation=navigation,
                             seabed=seabed, mode_numbers=mode_numbers, firmware=firmware)
    except ValueError as exc:
        if str(exc).startswith("eta0"):
            raise ValueError(f"--{exc}") from None          # the option's name, as the user typed it
        raise
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    streams = "".join(f", streaming to udp:{h}:{p}" for h, p in outs)
    if pilot is not None:
        streams += f", autopilot {autopilot}" + (f" on a model x{model_scale:g}" if model_scale != 1.0 else "")
    streams += f", navigation {navigation}" + (f", firmware {firmware}" if firmware != "px4" else "")
    print(f"listening on {bind}:{ep.port} ({mode}, dt = {dt} s, vehicle {vehicle}"
          f"{', signed' if key else ''}{streams})", file=out, flush=True)
    try:
        try:
            summary = ep.serve(lambda: stop["flag"])
        except Exception as exc:  # noqa: BLE001 - a bug must still end in a summary, not a lost vehicle
            log(f"internal error, stopping: {exc!r}\n{traceback.format_exc()}")
            summary = {**ep.summary(), "internal_error": repr(exc)}
    finally:
        ep.close()
        for s, h in old.items():
            signal.signal(s, h)
    print("stopped: " + json.dumps(summary), file=out, flush=True)
    return 0

