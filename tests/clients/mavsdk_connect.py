"""How each MAVSDK client connects: MAVSDK as a ground station on a URL, waiting for the first
autopilot it hears."""

import json

from mavsdk import ComponentType, Configuration, Mavsdk


def first_autopilot(url, seen, timeout=10.0):
    """``(mavsdk, system)``: the MAVSDK instance (keep it alive) and the first autopilot heard on
    ``url``, or None after ``timeout`` s, when ``seen`` (with ``connected`` false) is printed as
    the client's one JSON line."""
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    seen["connection"] = str(mavsdk.add_any_connection(url))
    system = mavsdk.first_autopilot(timeout)
    seen["connected"] = system is not None
    if system is None:
        print(json.dumps(seen))
    return mavsdk, system
