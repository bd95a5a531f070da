"""Monte Carlo campaigns: a spec of factors, runs flown on Dask (or in-process), results as
Parquet, a statistical summary.
"""

from .execution import EXECUTORS, rerun, run
from .factors import DISTRIBUTIONS, QUANTITIES, Factor, draw_factors
from .spec import CampaignSpec, example_spec, load_spec, parse_spec

__all__ = ["run", "rerun", "EXECUTORS", "CampaignSpec", "Factor", "QUANTITIES", "DISTRIBUTIONS", "draw_factors",
           "example_spec", "load_spec", "parse_spec"]
