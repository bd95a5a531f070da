"""Monte Carlo campaigns: a spec of factors, runs flown on Dask (or in-process), results as
Parquet, a statistical summary.

Each name is imported from its module when first used (PEP 562, as :mod:`auvtrack.experiments`
does), so that ``auvtrack campaign`` can ask whether a campaign is :func:`finished` before
anything that flies one is imported.
"""

from .. import _import_lazily

#: Where each public name lives: ``{name: module of this package}``.
_EXPORTS = {
    **dict.fromkeys(("EXECUTORS", "rerun", "run"), "execution"),
    **dict.fromkeys(("DISTRIBUTIONS", "QUANTITIES", "Factor", "draw_factors"), "factors"),
    **dict.fromkeys(("CampaignSpec", "example_spec", "load_spec", "parse_spec"), "spec"),
    **dict.fromkeys(("Finished", "finished"), "uptodate"),
}

__all__ = ["run", "rerun", "EXECUTORS", "CampaignSpec", "Factor", "QUANTITIES", "DISTRIBUTIONS", "draw_factors",
           "example_spec", "load_spec", "parse_spec", "finished", "Finished"]


def __getattr__(name):
    return _import_lazily(__name__, _EXPORTS, name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
