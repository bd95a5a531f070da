"""The controller benchmark: tuning on a campaign of training draws (``tuning``) in each
controller's gain space (its descriptor's, :func:`~auvtrack.get_controller`), chosen on
validation draws with a budget per dimension and a stopping rule (``convergence``), and the
paired leaderboard on a third set of test draws (``suite``, ``board``, with the statistics of
``stats``); the three sets are disjoint by construction (``draws``).
"""

from ..best_gains import load_best, read_best
from .board import WEIGHTINGS, rankings
from .flights import METRICS, Cost
from .published import load_published
from .stats import bootstrap_interval, wilson_interval
from .suite import SUITE, benchmark, find_tuned, leaderboard, leaderboard_markdown, refly
from .tuning import TuneSpec, TuneWarning, at_bounds, example_tune_spec, load_tune_spec, parse_tune_spec, tune

__all__ = ["load_best", "read_best", "Cost", "METRICS", "tune", "TuneSpec", "example_tune_spec", "load_tune_spec",
           "parse_tune_spec", "SUITE", "benchmark", "leaderboard", "leaderboard_markdown", "find_tuned",
           "wilson_interval", "bootstrap_interval", "TuneWarning", "at_bounds", "WEIGHTINGS", "rankings", "refly",
           "load_published"]
