"""The water surface at ``z = 0``: buoyancy fades out as the hull leaves the water.

The paper's model (eq. 29) is deep water: buoyancy acts in full wherever the vehicle is, so
a positively buoyant vehicle left alone rises through ``z = 0`` and on into the sky. Here the
hull is taken as a sphere of the vehicle's displaced volume ``V = B / (rho g)`` (ODIN's is
one; for other hulls it is an equivalent sphere), centred on the body origin, and buoyancy
is scaled by the share of that sphere below the surface: with ``h`` the submerged height,

    f = h^2 (3 R - h) / (4 R^3),    h = clip(z + R, 0, 2 R),   R = (3 V / (4 pi))^(1/3)

(the volume of a spherical cap over the sphere's). Buoyancy acts at the centre of buoyancy
as in deep water, so the restoring moments scale by ``f`` too. Deliberately left out: added mass
and damping, which also fade in a real emergence, and waves. It is enough that an idle,
positively buoyant vehicle floats at the surface (ODIN with 1 N to spare floats 1 cm proud)
instead of flying.
"""

import math

from ..core.jit import njit

__all__ = ["submerged_fraction", "equivalent_radius"]


def equivalent_radius(vehicle):
    """Radius (m) of the sphere of ``vehicle``'s displaced volume ``B / (rho g)``."""
    volume = vehicle.buoyancy / (vehicle.rho * vehicle.g)
    return (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)


@njit
def submerged_fraction(z, radius):
    """Share (0..1) of a sphere of ``radius`` (m) centred at depth ``z`` (m, down) below the
    surface ``z = 0``; 1 for ``radius = 0`` (no surface: the paper's deep water).
    """
    if radius <= 0.0:
        return 1.0
    h = min(max(z + radius, 0.0), 2.0 * radius)
    return h * h * (3.0 * radius - h) / (4.0 * radius ** 3)
