"""NED position to latitude and longitude: the flat-earth approximation of a local tangent plane.

An AUV works within a few kilometres of its origin, where the tangent plane at the origin
is good to centimetres (Fossen, *Handbook*, 2021, sec. 2.4.1, "flat-earth navigation"): with
the WGS-84 radii of curvature at the origin's latitude ``mu0``,

    R_N = a (1 - e^2) / (1 - e^2 sin^2 mu0)^(3/2),   R_E = a / (1 - e^2 sin^2 mu0)^(1/2)
    mu = mu0 + x / R_N,    l = l0 + y / (R_E cos mu0),    h = h0 - z

and back (:func:`geodetic_to_ned`), as a mission's latitudes and longitudes arrive.

Beyond tens of kilometres, use a full geodetic transformation.
"""

import math

__all__ = ["ned_to_geodetic", "geodetic_to_ned", "DEFAULT_ORIGIN", "parse_origin"]

_A = 6378137.0                 # WGS-84 semi-major axis (m)
_E2 = 6.69437999014e-3         # WGS-84 first eccentricity squared

#: Where a vehicle is when nobody says: Honolulu Harbor, near where ODIN was built (University
#: of Hawaii). Latitude, longitude (deg), altitude of the surface (m above mean sea level).
DEFAULT_ORIGIN = (21.3069, -157.8670, 0.0)


def ned_to_geodetic(x, y, z, origin=DEFAULT_ORIGIN):
    """``(lat_deg, lon_deg, alt_m)`` of the NED position ``(x, y, z)`` (m) about ``origin``.

    Parameters
    ----------
    x, y, z : float
        North, east, down (m) from the origin.
    origin : tuple
        ``(lat_deg, lon_deg, alt_m)`` of the NED origin.
    """
    lat0, lon0, alt0 = origin
    r_n, r_e = _radii(lat0)
    return (lat0 + math.degrees(x / r_n), lon0 + math.degrees(y / (r_e * math.cos(math.radians(lat0)))), alt0 - z)


def geodetic_to_ned(lat, lon, alt, origin=DEFAULT_ORIGIN):
    """``(x, y, z)`` (m, NED) of ``(lat_deg, lon_deg, alt_m)`` about ``origin``: the inverse of
    :func:`ned_to_geodetic` (the longitude's difference taken across the date line the short way).
    """
    lat0, lon0, alt0 = origin
    r_n, r_e = _radii(lat0)
    dlon = (lon - lon0 + 180.0) % 360.0 - 180.0
    return (math.radians(lat - lat0) * r_n, math.radians(dlon) * r_e * math.cos(math.radians(lat0)), alt0 - alt)


def _radii(lat0):
    """The WGS-84 radii of curvature ``(R_N, R_E)`` (m) at latitude ``lat0`` (deg)."""
    s2 = math.sin(math.radians(lat0)) ** 2
    return _A * (1 - _E2) / (1 - _E2 * s2) ** 1.5, _A / math.sqrt(1 - _E2 * s2)


def parse_origin(text):
    """``"LAT,LON"`` or ``"LAT,LON,ALT"`` (deg, deg, m) -> a checked origin tuple."""
    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        values = []
    if len(values) == 2:
        values.append(0.0)
    if (len(values) != 3 or not all(map(math.isfinite, values)) or not -89.0 <= values[0] <= 89.0
            or not -180.0 <= values[1] <= 180.0):
        raise ValueError(f"origin must be LAT,LON[,ALT] with |LAT| <= 89 and |LON| <= 180 deg (got {text!r})")
    return tuple(values)
