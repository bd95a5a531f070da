"""Ocean current ``v_c`` (NED, m/s) as a source block, for a plant built with ``current=True``.

An irrotational current, horizontal unless told otherwise (Fossen, *Handbook*, 2021, sec. 10.3):
constant, or slowly varying as first-order Gauss-Markov processes of its speed ``V`` and its
direction ``beta`` (the direction it flows towards, from north, clockwise),

    V_dot = -mu_V (V - V_mean) + w_V,       beta_dot = -mu_beta (beta - beta_mean) + w_beta

with white noises ``w`` of intensity ``sigma``; ``v_c = [V cos beta, V sin beta, 0]``. The
speed is kept in ``[0, 2 V_mean]``. Defaults (:data:`GAUSS_MARKOV_DEFAULTS`) are chosen here, not
taken from a source: a correlation time of 300 s for both, a speed wandering by about 10% and a
direction by about 5 deg.
"""

import math
from typing import NamedTuple

import numpy as np

from ...core.block import Block, kernel_block
from ...core.jit import njit
from ...core.signals import signal_labels

__all__ = ["current", "CurrentParams", "GAUSS_MARKOV_DEFAULTS"]

#: Gauss-Markov defaults: 1/correlation time mu (1/s) and noise intensities sigma
#: (m/s/sqrt(s), rad/sqrt(s)). With these the stationary standard deviations
#: sigma / sqrt(2 mu) are 0.1 x 0.3 m/s and 5 deg.
GAUSS_MARKOV_DEFAULTS = {"mu_speed": 1 / 300, "sigma_speed": 0.03 * math.sqrt(2 / 300),
                         "mu_direction": 1 / 300, "sigma_direction": math.radians(5) * math.sqrt(2 / 300)}


class CurrentParams(NamedTuple):
    """The constant current's kernel constant."""

    v_c: np.ndarray          # (3,) NED (m/s)


@njit
def _constant_output(t, x, u, p):
    return p.v_c.copy()


def _velocity(speed, direction):
    return np.array([speed * math.cos(direction), speed * math.sin(direction), 0.0])


def current(dt=0, speed=0.0, direction_deg=0.0, velocity=None, gauss_markov=False, seed=0, name="current",
            **gauss_markov_options):
    """An ocean current block.

    Parameters
    ----------
    dt : float, optional
        0 (continuous) or the sample time (s). A Gauss-Markov current needs ``dt > 0``.
    speed : float, optional
        (Mean) speed (m/s).
    direction_deg : float, optional
        (Mean) direction it flows towards (deg from north, clockwise: 90 is towards east).
    velocity : array_like, shape (3,), optional
        The NED velocity itself (m/s), instead of ``speed`` and ``direction_deg``; constant.
    gauss_markov : bool, optional
        Let speed and direction wander (first-order Gauss-Markov), seeded: the noise of step
        ``k`` is ``default_rng([seed, k])``, so a run is reproduced by its seed.
    seed : int, optional
    name : str, optional
    **gauss_markov_options
        ``mu_speed``, ``sigma_speed``, ``mu_direction``, ``sigma_direction``
        (:data:`GAUSS_MARKOV_DEFAULTS`).

    Returns
    -------
    Block
        No inputs; output ``v_c[0..2]`` (m/s). Constant: no states, a kernel (the compiled
        loop). Gauss-Markov: states ``V`` (m/s) and ``beta`` (rad), Python only.
    """
    if velocity is not None:
        if gauss_markov:
            raise ValueError("give velocity= for a constant current, or speed= and direction_deg= for a wandering one")
        v_c = np.asarray(velocity, dtype=float)
        if v_c.shape != (3,) or not np.all(np.isfinite(v_c)):
            raise ValueError(f"velocity must be 3 finite numbers, NED (m/s) (got {velocity!r})")
    else:
        if not (math.isfinite(speed) and speed >= 0 and math.isfinite(direction_deg)):
            raise ValueError(f"speed must be >= 0 m/s and direction_deg finite (got {speed!r}, {direction_deg!r})")
        v_c = _velocity(speed, math.radians(direction_deg))
    outputs = signal_labels("v_c", 3)
    if not gauss_markov:
        return kernel_block(_constant_output, None, CurrentParams(v_c), inputs=0, outputs=outputs, dt=dt, name=name,
                            direct_feedthrough=False, parameters={"v_c": v_c, "gauss_markov": False})

    unknown = set(gauss_markov_options) - set(GAUSS_MARKOV_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown Gauss-Markov options {sorted(unknown)}; use {sorted(GAUSS_MARKOV_DEFAULTS)}")
    if not dt:
        raise ValueError("a Gauss-Markov current needs a sampled block (dt > 0)")
    gm = {**GAUSS_MARKOV_DEFAULTS, **gauss_markov_options}
    mean = np.array([speed, math.radians(direction_deg)])
    mu = np.array([gm["mu_speed"], gm["mu_direction"]])
    sigma = np.array([gm["sigma_speed"], gm["sigma_direction"]])
    # the exact discretisation of each first-order process over one sample
    a = np.exp(-mu * dt)
    noise = sigma * np.sqrt((1 - a ** 2) / (2 * mu))
    seed = int(seed)

    def update(t, x, u, _):
        k = int(round(t / dt))
        x_next = mean + a * (x - mean) + noise * np.random.default_rng([seed, k]).standard_normal(2)
        x_next[0] = min(max(x_next[0], 0.0), 2.0 * speed)
        return x_next

    def output(t, x, u, _):
        return _velocity(x[0], x[1])

    def initial_state(vehicle_state, reference):
        return mean.copy()

    return Block(update, output, inputs=0, outputs=outputs, states=["V", "beta"], dt=dt, name=name,
                 direct_feedthrough=False, initial_state=initial_state,
                 parameters={"mean": mean, "mu": mu, "sigma": sigma, "seed": seed, "gauss_markov": True})
