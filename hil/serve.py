"""``auvtrack serve``: run a vehicle endpoint until SIGINT or SIGTERM."""

import json
import signal
import sys

from ..links.messages import load_signing_key
from ..plant import load_vehicle
from ..plant.disturbances import DISTURBANCES
from .endpoint import VehicleEndpoint

__all__ = ["serve"]


def serve(vehicle, mode="lockstep", bind="127.0.0.1", port=0, dt=0.01, eta0=(0.0,) * 6, disturbance="paper",
          signing_key_file=None, publish_hz=50.0, command_timeout=0.5, out=sys.stdout):
    """Run an endpoint in this process. Prints ``listening on HOST:PORT`` first (``port=0``
    picks a free port), and a JSON summary when stopped by SIGINT/SIGTERM. Returns 0."""
    if disturbance not in DISTURBANCES:
        raise ValueError(f"--disturbance must be one of {sorted(DISTURBANCES)} (got {disturbance!r})")
    key = load_signing_key(signing_key_file) if signing_key_file else None
    ep = VehicleEndpoint(load_vehicle(vehicle), dt, eta0=eta0, mode=mode, bind=(bind, port),
                         disturbance=DISTURBANCES[disturbance], signing_key=key, publish_hz=publish_hz,
                         command_timeout=command_timeout)
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"listening on {bind}:{ep.port} ({mode}, dt = {dt} s, vehicle {vehicle})", file=out, flush=True)
    try:
        summary = ep.serve(lambda: stop["flag"])
    finally:
        ep.close()
        for s, h in old.items():
            signal.signal(s, h)
    print("stopped: " + json.dumps(summary), file=out, flush=True)
    return 0
