"""The benchmark's statistics: a success rate's Wilson interval and a paired difference's
bootstrap interval.
"""

import math

import numpy as np
from scipy.stats import norm

__all__ = ["wilson_interval", "bootstrap_interval"]


def wilson_interval(successes, n, confidence=0.95):
    """The Wilson score interval of a binomial proportion (Wilson 1927).

    ``(p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = successes/n``
    and ``z`` the normal quantile of ``(1 + confidence)/2``.

    Parameters
    ----------
    successes, n : int
        Successes among ``n`` trials (``0 <= successes <= n``).
    confidence : float, optional

    Returns
    -------
    (low, high) : tuple of float
        ``(nan, nan)`` when ``n == 0``.
    """
    if not 0 <= successes <= n:
        raise ValueError(f"wilson_interval: need 0 <= successes <= n (got {successes} of {n})")
    if n == 0:
        return (math.nan, math.nan)
    z = float(norm.ppf(0.5 + confidence / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_interval(x, statistic=np.median, confidence=0.95, resamples=4000, seed=0):
    """The percentile bootstrap interval of a statistic of a sample (Efron and Tibshirani 1993,
    ch. 13): the statistic of ``resamples`` resamples with replacement, its quantiles
    ``(1 -+ confidence)/2``.

    Parameters
    ----------
    x : array_like, shape (n,)
        The sample, e.g. the paired differences of one controller's costs from another's.
    statistic : callable, optional
        ``statistic(samples, axis=1)`` over rows of resamples (``np.median``, ``np.mean``).
    confidence : float, optional
    resamples : int, optional
    seed : int, optional
        The resampling's seed (the interval is a pure function of its arguments).

    Returns
    -------
    (low, high) : tuple of float
        ``(nan, nan)`` for an empty sample.
    """
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(int(resamples), x.size))
    stats = statistic(x[idx], axis=1)
    lo, hi = np.quantile(stats, [(1 - confidence) / 2, (1 + confidence) / 2])
    return (float(lo), float(hi))
