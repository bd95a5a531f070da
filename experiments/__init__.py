"""Experiments: the paper's scenarios as data, one run of a scenario and its metrics, and the
output folders every command writes (:class:`OutputFolder`). Imports
:mod:`auvtrack.core`, ``plant``, ``blocks``, ``sim`` and ``links``.

As at the top level, each name is imported from its module when first used (PEP 562), and so
is each module: a module of this layer that needs none of them (the output folders, a
campaign's up-to-date check) is imported without python-control, SciPy or numba.
"""

import importlib
import importlib.util
import sys

#: Where each public name lives: ``{name: module of this package}``.
_EXPORTS = {
    "OutputFolder": "folders",
    **dict.fromkeys(("compute_metrics", "settle_time"), "metrics"),
    **dict.fromkeys(("ALLOCATIONS", "FEEDBACKS", "Loop", "Run", "build_loop", "run"), "runs"),
    **dict.fromkeys(("EXTENSIONS", "SCENARIOS", "Scenario", "get_scenario", "scenario_for"), "scenarios"),
}

__all__ = ["Run", "Loop", "build_loop", "run", "FEEDBACKS", "compute_metrics", "settle_time", "Scenario",
           "SCENARIOS", "EXTENSIONS", "get_scenario", "scenario_for", "ALLOCATIONS", "OutputFolder"]


def _import_lazily(package, exports, name):
    """A package's attribute ``name``, imported when first used and then kept (PEP 562): a
    name of ``exports`` (``{name: module}``) from its module, or a module of the package.
    """
    if name in exports:
        value = getattr(importlib.import_module("." + exports[name], package), name)
    elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
        value = importlib.import_module("." + name, package)
    else:
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    setattr(sys.modules[package], name, value)
    return value


def __getattr__(name):
    return _import_lazily(__name__, _EXPORTS, name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
