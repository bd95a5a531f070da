"""What a vehicle file must satisfy before an endpoint serves it.

``load_vehicle`` checks that a file describes a vehicle; an endpoint also has to carry it on
the wire and integrate it with explicit RK4 at its ``dt``, for ever, whatever in-range command
comes. Each check names the field to change.
"""

import math
from importlib import metadata

import numpy as np

from ..links.messages import N_CONTROLS

__all__ = ["check_servable", "positive_finite", "package_version", "RK4_STABILITY", "MAX_ACCELERATION"]

#: Classic RK4 is stable for real negative ``lambda h`` down to about -2.785.
RK4_STABILITY = 2.785
#: Most acceleration (m/s^2) that full thrust or net buoyancy may give: 100 g, beyond any
#: underwater vehicle (a torpedo manages about 10 g).
MAX_ACCELERATION = 100 * 9.81


def check_servable(vehicle, dt, substeps=1):
    """Raise ``ValueError`` naming the field if ``vehicle`` cannot be served at ``dt``.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float
        Physics step (s).
    substeps : int
        RK4 steps per ``dt``.

    Raises
    ------
    ValueError
        More thrusters than ``HIL_ACTUATOR_CONTROLS`` carries; a thrust limit or a net
        buoyancy that would accelerate the vehicle beyond :data:`MAX_ACCELERATION`; a damping
        time constant that RK4 at ``dt / substeps`` cannot integrate.
    """
    where = f"vehicle {vehicle.name!r}"
    if vehicle.n_thrusters > N_CONTROLS:
        raise ValueError(f"{where}: thrusters: {vehicle.n_thrusters} thrusters, but HIL_ACTUATOR_CONTROLS carries "
                         f"{N_CONTROLS}; an endpoint serves at most {N_CONTROLS}")
    m = float(vehicle.M[0, 0])
    for name, limits in (("u_min", vehicle.u_min), ("u_max", vehicle.u_max)):
        worst = int(np.argmax(np.abs(limits)))
        if abs(limits[worst]) / m > MAX_ACCELERATION:
            raise ValueError(f"{where}: thrusters[{worst}].{name} = {limits[worst]:g} N would accelerate "
                             f"{m:g} kg at {abs(limits[worst]) / m:.3g} m/s^2, beyond {MAX_ACCELERATION:g} m/s^2 "
                             "(100 g); give the thruster's real limit in N")
    if abs(vehicle.weight - vehicle.buoyancy) / m > MAX_ACCELERATION:
        raise ValueError(f"{where}: rigid_body.buoyancy = {vehicle.buoyancy:g} N against a weight of "
                         f"{vehicle.weight:g} N accelerates it beyond {MAX_ACCELERATION:g} m/s^2 (100 g); "
                         "check the buoyancy (N) or the volume (m^3)")
    h = dt / substeps
    d_lin = np.diag(vehicle.D_L)                        # the linear damping's diagonal (a 6-vector or a 6x6 file)
    rates = d_lin / np.diag(vehicle.M)                  # 1/time constant of each axis's linear damping
    worst = int(np.argmax(rates))
    if rates[worst] * h > RK4_STABILITY:
        raise ValueError(f"{where}: hydrodynamics.linear_damping[{worst}] = {d_lin[worst]:g} gives a "
                         f"damping time constant of {1 / rates[worst]:.3g} s, too short for RK4 steps of {h:g} s "
                         f"(stable up to {RK4_STABILITY / rates[worst]:.3g} s); lower --dt or check the damping")


def positive_finite(name, value):
    """``value`` as a float, or a ``ValueError`` naming ``name`` unless it is finite and > 0."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 (got {value!r})")
    return value


def package_version():
    """The installed version of auvtrack ("0.0.0" when it runs from a tree not installed)."""
    try:
        return metadata.version("auvtrack")
    except metadata.PackageNotFoundError:
        return "0.0.0"
