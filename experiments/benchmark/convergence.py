"""When a tuning study has converged: its budget, its stopping rule, and the record of both.

A study's **budget** is in proportion to its space: ``trials_per_dimension`` trials per parameter
of the controller's gain space. Its **stopping rule**: it has converged when its last
``patience`` trials lowered the best validation cost by less than ``min_improvement`` of it
(:func:`converged`). A study stops at the first trial after which it has converged, or at the end
of its budget; a budget that ends unconverged (its best still moving in its last ``patience``
trials) grows by ``patience`` trials at a time, up to ``max_budget_factor`` times the first.
What happened is recorded (:func:`record`): the first budget and the last, the trial of the
best, whether the rule was met, and the best-so-far curve.
"""

import math

__all__ = ["best_so_far", "converged", "first_budget", "record", "rule_text"]


def best_so_far(values):
    """The running minimum of ``values`` (None or NaN: no value at that trial; inf before the first).

    Parameters
    ----------
    values : sequence of float or None
        One per trial, in trial order.

    Returns
    -------
    list of float
    """
    out, best = [], math.inf
    for v in values:
        if v is not None and not math.isnan(v):
            best = min(best, float(v))
        out.append(best)
    return out


def converged(curve, patience, min_improvement):
    """Whether a best-so-far curve meets the stopping rule at its last trial.

    Parameters
    ----------
    curve : sequence of float
        :func:`best_so_far` of the validation costs.
    patience : int
        The window (trials).
    min_improvement : float
        The fraction: converged when ``curve[-1] >= (1 - min_improvement) * curve[-1 - patience]``.

    Returns
    -------
    bool
    """
    if len(curve) <= patience or not math.isfinite(curve[-1 - patience]):
        return False
    return curve[-1] >= (1.0 - min_improvement) * curve[-1 - patience]


def first_budget(spec, dimensions):
    """The study's first budget: ``spec.trials_per_dimension`` per parameter, at least ``patience + 1``.

    Parameters
    ----------
    spec : TuneSpec
    dimensions : int
        Parameters of the gain space.
    """
    return max(spec.trials_per_dimension * dimensions, spec.patience + 1)


def rule_text(spec):
    """The stopping rule in words, for a record."""
    return (f"{spec.trials_per_dimension} trials per dimension; stop when the last {spec.patience} trials lowered the "
            f"best validation cost by less than {100 * spec.min_improvement:g}%; an unconverged budget grows by "
            f"{spec.patience} trials, to at most {spec.max_budget_factor:g} times itself")


def record(curve, budget, first, chosen_trial, spec):
    """What a study's convergence was.

    Parameters
    ----------
    curve : list of float
        The best-so-far validation cost after each trial.
    budget, first : int
        The budget it ended with, and its first.
    chosen_trial : int
        The trial (0-based) of the point it chose.
    spec : TuneSpec

    Returns
    -------
    dict
        ``first_budget``, ``budget``, ``trials``, ``best_trial`` (0-based), ``converged``,
        ``grew`` (the budget grew), ``rule`` (:func:`rule_text`) and ``curve``.
    """
    return {"first_budget": int(first), "budget": int(budget), "trials": len(curve), "best_trial": int(chosen_trial),
            "converged": converged(curve, spec.patience, spec.min_improvement), "grew": budget > first,
            "rule": rule_text(spec), "curve": [float(c) for c in curve]}
