"""The controller benchmark: each controller's gain space (:mod:`.gain_space`), tuning on a
campaign of training draws (:mod:`.tuning`), and the paired leaderboard on held-out draws
(:mod:`.suite`, with the statistics of :mod:`.stats`).
"""

from .flights import METRICS, Cost
from .gain_space import GAIN_SPACES, check_point, default_point, gains_at
from .stats import bootstrap_interval, wilson_interval
from .tuning import load_best, load_tune_spec, parse_tune_spec, tune

__all__ = ["GAIN_SPACES", "check_point", "default_point", "gains_at", "Cost", "METRICS", "tune", "load_best",
           "load_tune_spec", "parse_tune_spec", "wilson_interval", "bootstrap_interval"]
