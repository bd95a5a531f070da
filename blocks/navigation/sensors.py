"""Noisy, multi-rate state measurements as a sampled block.

Each sensor group measures some channels of ``eta`` or ``nu`` at its own rate, with white
Gaussian noise and an optional constant bias; on a step with no new sample its channels are
NaN (what the estimator reads as "missing"). Attitude channels are wrapped to (-pi, pi], as an
AHRS reports them. A :class:`SensorFault` makes a sensor misbehave over a time window as real
ones do: a DVL losing bottom lock, an acoustic fix jumping, a pressure sensor stuck.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...core.angles import wrapped
from ...core.block import kernel_block
from ...core.jit import njit
from ...core.noise import check_seed, scaled_noise
from ...core.signals import signal_labels

__all__ = ["SensorGroup", "SensorFault", "SENSOR_FAULT_KINDS", "DEFAULT_SUITE", "sensors", "validate_suite",
           "validate_faults", "samples_per_measurement", "ANGLE_CHANNELS", "SensorParams", "SENSOR_NOISE_STREAM"]

#: Indices of the 12 measured channels ``[eta, nu]`` that are angles (phi, theta, psi).
ANGLE_CHANNELS = (3, 4, 5)


@dataclass(frozen=True)
class SensorGroup:
    """One sensor: which channels, how noisy, how often.

    Attributes
    ----------
    name : str
    channels : tuple of int
        Indices into ``[eta, nu]`` (0-5: ``eta``, 6-11: ``nu``).
    std : tuple of float
        Noise standard deviation per channel (units of the channel).
    rate_hz : float
        Sample rate; ``1 / (rate_hz dt)`` must be a whole number of block samples.
    bias : tuple of float
        Constant bias per channel (default 0).
    source : str
        Where the numbers come from.
    """

    name: str
    channels: tuple
    std: tuple
    rate_hz: float
    bias: tuple = None
    source: str = ""


#: An ordinary AUV sensor suite (typical of the instruments named).
DEFAULT_SUITE = (
    SensorGroup("acoustic position fix (x, y)", (0, 1), (0.05, 0.05), 1.0,
                source="USBL/LBL fix at short range: about 5 cm at 1 Hz"),
    SensorGroup("pressure depth (z)", (2,), (0.01,), 10.0,
                source="pressure sensor: about 1 cm at 10 Hz"),
    SensorGroup("AHRS roll, pitch", (3, 4), (0.0035, 0.0035), 100.0,
                source="AHRS: about 0.2 deg at 100 Hz"),
    SensorGroup("AHRS heading", (5,), (0.0087,), 100.0,
                source="AHRS heading: about 0.5 deg at 100 Hz"),
    SensorGroup("DVL body velocity (u, v, w)", (6, 7, 8), (0.01, 0.01, 0.01), 5.0,
                source="Doppler velocity log: about 1 cm/s at 5 Hz"),
    SensorGroup("gyro rates (p, q, r)", (9, 10, 11), (0.0017, 0.0017, 0.0017), 100.0,
                source="MEMS gyro: about 0.1 deg/s at 100 Hz"),
)


#: The :func:`~auvtrack.core.noise.gaussian_noise` stream of the sensors' white noise.
SENSOR_NOISE_STREAM = 0

#: What a :class:`SensorFault` does to its channels' samples while it lasts.
SENSOR_FAULT_KINDS = {
    "dropout": "no samples (NaN): a DVL that lost bottom lock, an acoustic fix out of range",
    "offset": "each sample off by `offset`: with a window holding one sample, an outlier (a fix 10 m off)",
    "stuck": "each sample repeats the last good one before the window: a frozen pressure sensor",
}


@dataclass(frozen=True)
class SensorFault:
    """A sensor misbehaving over ``start <= t < end``.

    Attributes
    ----------
    kind : str
        One of ``SENSOR_FAULT_KINDS``: ``"dropout"``, ``"offset"`` or ``"stuck"``.
    channels : tuple of int
        Indices into ``[eta, nu]`` (a sensor group's channels, or some of them).
    start, end : float
        The window (s).
    offset : tuple of float, optional
        Per channel, added to each sample (``"offset"`` only; units of the channel).
    """

    kind: str
    channels: tuple
    start: float
    end: float
    offset: tuple = None


def validate_faults(faults, measured):
    """Check sensor faults against the channels a suite measures.

    Returns
    -------
    tuple of SensorFault

    Raises
    ------
    ValueError
        Naming the fault and what is wrong with it.
    """
    out = []
    for i, f in enumerate(faults):
        if not isinstance(f, SensorFault):
            raise ValueError(f"sensor fault {i}: expected a SensorFault (got {type(f).__name__})")
        if f.kind not in SENSOR_FAULT_KINDS:
            raise ValueError(f"sensor fault {i}: unknown kind {f.kind!r}; choose one of {list(SENSOR_FAULT_KINDS)}")
        ch = np.asarray(f.channels, dtype=int)
        if ch.ndim != 1 or ch.size == 0 or not set(ch.tolist()) <= set(measured):
            raise ValueError(f"sensor fault {i} ({f.kind}): channels {list(np.atleast_1d(f.channels))} are not all "
                             f"measured by the suite (it measures {sorted(measured)})")
        if not (np.isfinite(f.start) and f.end > f.start):
            raise ValueError(f"sensor fault {i} ({f.kind}): the window must have start < end (got {f.start}, {f.end})")
        offset = None
        if f.kind == "offset":
            offset = np.broadcast_to(np.asarray(f.offset if f.offset is not None else np.nan, float), ch.shape)
            if not np.all(np.isfinite(offset)):
                raise ValueError(f"sensor fault {i} (offset): give one finite offset per channel (got {f.offset!r})")
        elif f.offset is not None:
            raise ValueError(f"sensor fault {i} ({f.kind}): only an 'offset' fault takes an offset")
        out.append(SensorFault(f.kind, tuple(ch.tolist()), float(f.start), float(f.end),
                               None if offset is None else tuple(offset.tolist())))
    return tuple(out)


def validate_suite(spec, dt):
    """Check a sensor suite against the block sample time ``dt``.

    Returns
    -------
    list of tuple
        Per group: ``(channels (array), std (array), bias (array), samples_per_measurement)``.

    Raises
    ------
    ValueError
        Naming the group and the item: negative std, a rate that does not divide the sample
        rate, channels outside 0..11 or repeated, sizes that do not match.
    """
    if not dt > 0:
        raise ValueError(f"sensors: dt must be a positive sample time (got {dt!r})")
    seen, out = set(), []
    for g in spec:
        ch = np.asarray(g.channels, dtype=int)
        std = np.broadcast_to(np.asarray(g.std, dtype=float), ch.shape).copy()
        bias = np.zeros(ch.shape) if g.bias is None else np.asarray(g.bias, dtype=float)
        if ch.ndim != 1 or ch.size == 0 or np.any((ch < 0) | (ch > 11)):
            raise ValueError(f"sensor '{g.name}': channels must be indices 0..11 of [eta, nu] (got {g.channels})")
        if seen & set(ch.tolist()):
            raise ValueError(f"sensor '{g.name}': channel(s) {sorted(seen & set(ch.tolist()))} measured twice")
        seen |= set(ch.tolist())
        if bias.shape != ch.shape:
            raise ValueError(f"sensor '{g.name}': bias must have one value per channel ({ch.size})")
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError(f"sensor '{g.name}': std must be >= 0 (got {list(np.atleast_1d(g.std))})")
        if not (np.isfinite(g.rate_hz) and g.rate_hz > 0):
            raise ValueError(f"sensor '{g.name}': rate_hz must be > 0 (got {g.rate_hz!r})")
        out.append((ch, std, bias, samples_per_measurement(g.rate_hz, dt, f"sensor '{g.name}'")))
    return out


def samples_per_measurement(rate_hz, dt, who):
    """Block samples between two measurements at ``rate_hz`` (a whole number), or
    ``ValueError`` naming ``who`` when the rate does not divide the sample rate ``1 / dt``.
    """
    ratio = 1.0 / (rate_hz * dt)
    div = int(round(ratio))
    if div < 1 or abs(ratio - div) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{who}: rate {rate_hz:g} Hz does not divide the sample rate "
                         f"{1 / dt:g} Hz; choose a rate of {1 / dt:g}/k Hz")
    return div


class SensorParams(NamedTuple):
    """The sensors' kernel constants."""

    dt: float
    seed: int
    every: np.ndarray           # (12,) int: steps between a channel's samples, 0 if unmeasured
    std: np.ndarray             # (12,) noise standard deviation (units of the channel)
    bias: np.ndarray            # (12,)
    fault_kind: np.ndarray      # (F,) int: 0 dropout, 1 offset, 2 stuck
    fault_start: np.ndarray     # (F,) s, the window's edges less a tolerance for rounding
    fault_end: np.ndarray       # (F,) s
    fault_channels: np.ndarray  # (F, 12) 1.0 where the fault acts
    fault_offset: np.ndarray    # (F, 12)
    holds: bool                 # whether a stuck fault needs the last samples (states 12..23)


_FAULT_CODES = {"dropout": 0, "offset": 1, "stuck": 2}


@njit
def sensors_output(t, x, u, p):
    """The measurements ``[eta_m, nu_m]`` at ``t``: the block's output (NaN: no sample)."""
    k = int(round(t / p.dt))
    y = np.full(12, np.nan)
    for c in range(12):
        if p.every[c] > 0 and k % p.every[c] == 0:
            y[c] = u[c] + x[c] + p.bias[c]
    for f in range(p.fault_kind.size):
        if p.fault_start[f] <= t < p.fault_end[f]:
            for c in range(12):
                if p.fault_channels[f, c] != 0.0:
                    if p.fault_kind[f] == 0:
                        y[c] = np.nan
                    elif p.fault_kind[f] == 1:
                        y[c] += p.fault_offset[f, c]                   # NaN (no sample) stays NaN
                    elif not np.isnan(y[c]):
                        y[c] = x[12 + c]
    for c in range(3, 6):
        if not np.isnan(y[c]):
            y[c] = wrapped(y[c])
    return y


@njit
def sensors_update(t, x, u, p):
    """The next state: the next step's noise, and (with a stuck fault) the last samples."""
    k = int(round(t / p.dt))
    noise = scaled_noise(p.std, p.seed, SENSOR_NOISE_STREAM, k + 1)
    if not p.holds:
        return noise
    y = sensors_output(t, x, u, p)
    out = np.empty(24)
    out[:12] = noise
    for c in range(12):
        out[12 + c] = x[12 + c] if np.isnan(y[c]) else y[c]
    return out


def sensors(spec=None, dt=0.01, seed=0, faults=(), name="sensors"):
    """Noisy multi-rate measurements of the vehicle state.

    Parameters
    ----------
    spec : sequence of SensorGroup, optional
        Defaults to :data:`DEFAULT_SUITE`. Channels no group measures are always NaN.
    dt : float
        Sample time (s).
    seed : int
        The noise of step ``k`` is ``std * gaussian_noise(seed, SENSOR_NOISE_STREAM, k, 12)``
        (``gaussian_noise``), drawn in the update function, so a run is
        reproduced exactly by its seed, however often the block is simulated and by whichever
        driver (the Python block and its kernel in the compiled loop call the same functions).
    faults : sequence of SensorFault, optional
        Sensors misbehaving over time windows (``SENSOR_FAULT_KINDS``).
    name : str

    Returns
    -------
    Block
        Inputs ``eta``, ``nu``; outputs ``eta_m[0..5]``, ``nu_m[0..5]`` (feedthrough); states
        ``noise[0..11]`` (the noise of the current step; the first step, t = 0, is
        noise-free) and, with a ``"stuck"`` fault, ``held[0..11]`` (the last sample of each
        channel, what a stuck sensor repeats). Its ``parameters``: ``groups``
        (``validate_suite``), ``std`` (12), ``seed``, ``faults``.
    """
    groups = validate_suite(DEFAULT_SUITE if spec is None else spec, dt)
    std_all, bias_all, every = np.zeros(12), np.zeros(12), np.zeros(12, dtype=np.int64)
    for ch, std, bias, div in groups:
        std_all[ch], bias_all[ch], every[ch] = std, bias, div
    seed = check_seed(seed, f"block '{name}'")
    faults = validate_faults(faults, {c for ch, _, _, _ in groups for c in ch.tolist()})
    holds = any(f.kind == "stuck" for f in faults)
    tolerance = 1e-9 * dt                       # a window's edges on the sample times, whatever the rounding
    channels, offsets = np.zeros((len(faults), 12)), np.zeros((len(faults), 12))
    for i, f in enumerate(faults):
        channels[i, list(f.channels)] = 1.0
        if f.offset is not None:
            offsets[i, list(f.channels)] = f.offset
    params = SensorParams(float(dt), seed, every, std_all, bias_all,
                          np.array([_FAULT_CODES[f.kind] for f in faults], dtype=np.int64),
                          np.array([f.start - tolerance for f in faults]),
                          np.array([f.end - tolerance for f in faults]),
                          channels, offsets, holds)
    states = signal_labels("noise", 12) + (signal_labels("held", 12) if holds else [])
    return kernel_block(sensors_output, sensors_update, params, inputs=signal_labels("eta", 6) + signal_labels("nu", 6),
                        outputs=signal_labels("eta_m", 6) + signal_labels("nu_m", 6), states=states, dt=dt,
                        name=name, direct_feedthrough=True, finite_input="input [eta, nu]",
                        parameters={"groups": tuple(groups), "std": std_all, "seed": seed, "faults": faults})
