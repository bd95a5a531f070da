"""Factors of a campaign: the named quantities a run varies, their distributions, and run i's
draw as a pure function of (master seed, i).

Each factor draws from its own random stream, ``numpy.random.default_rng([seed, draw, tag])``
with ``tag`` a CRC-32 of the factor's name, so adding or removing one factor leaves every
other factor's values as they were, and any run can be drawn again alone.
"""

import math
import zlib
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from ...plant.propulsion import FAULT_KINDS

__all__ = ["QUANTITIES", "DISTRIBUTIONS", "Factor", "draw_factors"]

#: Every quantity a factor may vary: its unit and what it does to a run. Model-error factors
#: act on the controller's nominal model (the scenario's, e.g. the paper's 20% lighter one),
#: the others on the water, the start and the vehicle.
QUANTITIES = {
    "model.mass": ("x", "multiplies the nominal mass, weight and buoyancy (the same trim)"),
    "model.inertia": ("x", "multiplies the nominal inertia matrix"),
    "model.added_mass": ("x", "multiplies the nominal added mass"),
    "model.linear_damping": ("x", "multiplies the nominal linear damping"),
    "model.quadratic_damping": ("x", "multiplies the nominal quadratic damping"),
    "model.buoyancy": ("x", "multiplies the nominal buoyancy alone"),
    "model.net_buoyancy": ("x", "multiplies the nominal net buoyancy B - W (the trim)"),
    "model.cg_x": ("m", "added to the nominal centre of gravity, body x"),
    "model.cg_y": ("m", "added to the nominal centre of gravity, body y"),
    "model.cg_z": ("m", "added to the nominal centre of gravity, body z"),
    "disturbance.amplitude": ("x", "multiplies every bias and amplitude of the paper's disturbance"),
    "disturbance.frequency": ("x", "multiplies every frequency of the paper's disturbance"),
    "disturbance.phase_deg": ("deg", "added to every sine's phase of the paper's disturbance"),
    "initial.x": ("m", "added to the scenario's initial north position"),
    "initial.y": ("m", "added to the scenario's initial east position"),
    "initial.z": ("m", "added to the scenario's initial depth"),
    "initial.roll": ("deg", "added to the scenario's initial roll"),
    "initial.pitch": ("deg", "added to the scenario's initial pitch"),
    "initial.yaw": ("deg", "added to the scenario's initial yaw"),
    "initial.u": ("m/s", "added to the initial surge velocity"),
    "initial.v": ("m/s", "added to the initial sway velocity"),
    "initial.w": ("m/s", "added to the initial heave velocity"),
    "initial.p": ("deg/s", "added to the initial roll rate"),
    "initial.q": ("deg/s", "added to the initial pitch rate"),
    "initial.r": ("deg/s", "added to the initial yaw rate"),
    "current.speed": ("m/s", "speed of a constant ocean current"),
    "current.direction_deg": ("deg", "direction the current flows towards, from north"),
    "fault.thruster": ("", "the thruster that fails, 1..n in vehicle-file order"),
    "fault.at": ("s", "onset of the fault"),
    "fault.kind": ("", f"the fault, one of {sorted(FAULT_KINDS)}"),
    "fault.gain": ("", "share of thrust a weakened thruster keeps, 0..1"),
    "fault.value": ("N", "thrust a stuck thruster delivers"),
    "sensors.seed": ("", "the sensors' noise seed (noisy feedback)"),
}

#: The distributions and their parameters (TOML: ``{dist = "uniform", low = 0.7, high = 1.3}``).
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
    "choice": ("values",),
    "fixed": ("value",),
}
_OPTIONAL = {"choice": ("weights",)}
_INTEGER = {"fault.thruster", "sensors.seed"}
_TEXT = {"fault.kind"}


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Factor:
    """One varied quantity and its distribution.

    Parameters
    ----------
    name : str
        A key of :data:`QUANTITIES`.
    dist : str
        A key of :data:`DISTRIBUTIONS`.
    params : dict
        The distribution's parameters by name: ``low``/``high`` (uniform), ``mean``/``std``
        (normal), ``mean``/``std``/``low``/``high`` (truncnormal), ``values`` and optional
        ``weights`` (choice), ``value`` (fixed). Units as the quantity's.

    Raises
    ------
    ValueError
        Naming the factor and the field, when the name, the distribution or a parameter is
        not valid.
    """

    name: str
    dist: str
    params: tuple            # ((key, value), ...) sorted, so that a Factor is hashable and compares

    def __init__(self, name, dist, params=None, **kw):
        items = dict(params or {}, **kw) if not isinstance(params, tuple) else dict(params)
        where = f"factors.{name!r}"
        if name not in QUANTITIES:
            raise ValueError(f"{where}: unknown quantity; choose one of {sorted(QUANTITIES)}")
        if dist not in DISTRIBUTIONS:
            raise ValueError(f"{where}.dist: unknown distribution {dist!r}; choose one of {sorted(DISTRIBUTIONS)}")
        need, optional = DISTRIBUTIONS[dist], _OPTIONAL.get(dist, ())
        missing = [k for k in need if k not in items]
        extra = sorted(set(items) - set(need) - set(optional))
        if missing:
            raise ValueError(f"{where}: {dist} needs {', '.join(need)}; missing {', '.join(missing)}")
        if extra:
            raise ValueError(f"{where}: {dist} takes {', '.join(need + optional)}; unknown {', '.join(extra)}")
        clean = {k: _checked(where, name, dist, k, v) for k, v in items.items()}
        _check_relations(where, name, dist, clean)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "params", tuple(sorted(clean.items())))

    @property
    def kwargs(self):
        """dict: the distribution's parameters."""
        return dict(self.params)

    def as_dict(self):
        """``{"dist": ..., **params}``, as in a TOML spec."""
        return {"dist": self.dist, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in self.params}}

    def sample(self, rng):
        """One value drawn with ``rng`` (a ``numpy.random.Generator``)."""
        p = self.kwargs
        if self.dist == "fixed":
            value = p["value"]
        elif self.dist == "choice":
            values = p["values"]
            weights = p.get("weights")
            probs = None if weights is None else np.asarray(weights, float) / np.sum(weights)
            value = values[int(rng.choice(len(values), p=probs))]
        elif self.dist == "uniform":
            value = float(rng.uniform(p["low"], p["high"]))
        elif self.dist == "normal":
            value = float(rng.normal(p["mean"], p["std"]))
        else:                                   # truncnormal: the inverse CDF of a uniform in [F(a), F(b)]
            mean, std = p["mean"], p["std"]
            a, b = ndtr((p["low"] - mean) / std), ndtr((p["high"] - mean) / std)
            value = float(np.clip(mean + std * ndtri(rng.uniform(a, b)), p["low"], p["high"]))
        if self.name in _INTEGER:
            value = int(round(value))
        return value


def _checked(where, name, dist, key, v):
    if key in ("values", "weights"):
        if not isinstance(v, (list, tuple)) or not v:
            raise ValueError(f"{where}.{key}: a non-empty list (got {v!r})")
        if key == "weights":
            if not all(_is_number(w) and w >= 0 for w in v) or not sum(v) > 0:
                raise ValueError(f"{where}.weights: non-negative numbers, not all zero (got {v!r})")
        else:
            for item in v:
                _check_value(where, name, f"{key}", item)
        return tuple(v)
    if key == "value":
        _check_value(where, name, key, v)
        return v
    if name in _TEXT:
        raise ValueError(f"{where}: {name} is a choice of names; use dist = \"choice\" or \"fixed\"")
    if not _is_number(v):
        raise ValueError(f"{where}.{key}: a finite number (got {v!r})")
    return float(v)


def _check_value(where, name, key, v):
    if name in _TEXT:
        if v not in FAULT_KINDS:
            raise ValueError(f"{where}.{key}: {v!r} is not a fault kind; choose among {sorted(FAULT_KINDS)}")
    elif not _is_number(v):
        raise ValueError(f"{where}.{key}: a finite number (got {v!r})")


def _check_relations(where, name, dist, p):
    if dist in ("uniform", "truncnormal") and not p["low"] <= p["high"]:
        raise ValueError(f"{where}: low must not exceed high (got low={p['low']}, high={p['high']})")
    if dist in ("normal", "truncnormal") and not p["std"] >= 0:
        raise ValueError(f"{where}.std: must be >= 0 (got {p['std']})")
    if dist == "truncnormal" and p["std"] == 0:
        raise ValueError(f"{where}.std: a truncated normal needs std > 0; use dist = \"fixed\"")
    if dist == "choice" and "weights" in p and len(p["weights"]) != len(p["values"]):
        raise ValueError(f"{where}.weights: one weight per value ({len(p['values'])}), got {len(p['weights'])}")


def _stream_tag(name):
    return zlib.crc32(name.encode())


def draw_factors(factors, seed, draw):
    """The factors' values for one draw: a pure function of ``(seed, draw)``.

    Parameters
    ----------
    factors : sequence of Factor
    seed : int
        The campaign's master seed.
    draw : int
        The draw's index (runs that differ only by controller share a draw).

    Returns
    -------
    dict
        ``{factor name: value}``.
    """
    return {f.name: f.sample(np.random.default_rng([int(seed), int(draw), _stream_tag(f.name)]))
            for f in factors}
