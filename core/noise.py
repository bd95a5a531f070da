"""Seeded Gaussian noise as a pure function of ``(seed, stream, step)``: one compiled function
that the sensors' Python blocks and their kernels in the compiled loop both call, so both see
the same samples bit for bit.

A counter-based generator (Salmon et al., "Parallel random numbers: as easy as 1, 2, 3", SC
2011, the idea behind NumPy's ``Philox``): the key ``(seed, stream, step)`` and the index of
the sample are hashed by SplitMix64's finaliser (Steele, Lea and Flood, OOPSLA 2014; the
seeding hash of NumPy's and Java's generators), two 53-bit uniforms per sample, and the
Box-Muller transform. No generator object and no state: step ``k`` of a run is drawn without
drawing steps ``0..k-1``, and a simulation replayed from any step sees the same noise.
``numpy.random.default_rng([seed, k])`` is the same kind of function, but numba cannot
compile it.
"""

import math

import numpy as np

from .jit import njit

__all__ = ["gaussian_noise", "scaled_noise", "check_seed"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE = np.uint64(1)
_TWO_TO_MINUS_53 = 2.0 ** -53


@njit
def _mix(z):
    # SplitMix64's finaliser on an array of uint64 (array arithmetic wraps, compiled or not)
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(inline="never")      # compiled once and called: the sensors, the IMU (twice) and their loops share it
def gaussian_noise(seed, stream, step, n):
    """``n`` independent standard normal samples, a pure function of the key.

    Parameters
    ----------
    seed : int
        The run's seed, ``0 <= seed < 2**63``.
    stream : int
        Which noise of the run (a sensor's white noise, a bias's drive, ...), ``>= 0``.
    step : int
        The sample step, ``>= 0``.
    n : int
        How many samples.

    Returns
    -------
    ndarray, shape (n,)
    """
    key = np.empty(1, dtype=np.uint64)
    key[0] = np.uint64(seed)
    key = _mix(key * _GOLDEN + _ONE)
    key[0] = key[0] ^ np.uint64(stream)
    key = _mix(key * _GOLDEN + _ONE)
    key[0] = key[0] ^ np.uint64(step)
    key = _mix(key * _GOLDEN + _ONE)
    counter = np.arange(2 * n).astype(np.uint64) + _ONE
    bits = _mix(key[0] + counter * _GOLDEN)
    out = np.empty(n)
    for i in range(n):
        u1 = (float(bits[2 * i] >> _S11) + 1.0) * _TWO_TO_MINUS_53        # (0, 1]: log is finite
        u2 = float(bits[2 * i + 1] >> _S11) * _TWO_TO_MINUS_53            # [0, 1)
        out[i] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
    return out


@njit
def scaled_noise(std, seed, stream, step):
    """One step's noise of a kernel: ``std * gaussian_noise(seed, stream, step, std.size)``.

    Parameters
    ----------
    std : ndarray, shape (n,)
        Standard deviation per sample (units of the samples).
    seed, stream, step : int
        As :func:`gaussian_noise`.

    Returns
    -------
    ndarray, shape (n,)
    """
    # np.int64: numba types a constant argument as a literal, and would compile gaussian_noise
    # once for every call site's constant stream
    z = gaussian_noise(seed, np.int64(stream), step, np.int64(std.size))
    for i in range(z.size):
        z[i] *= std[i]
    return z


def check_seed(seed, who):
    """``seed`` as an int in ``[0, 2**63)``, or ``ValueError`` naming ``who``."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**63:
        raise ValueError(f"{who}: seed must be an integer in [0, 2**63) (got {seed!r})")
    return int(seed)
