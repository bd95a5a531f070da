"""The benchmark's leaderboard of its rows: per scenario, its entries ranked by median cost, with
their success rates and paired differences from a reference, the rankings under other weightings
of the cost, and the Markdown of it all.
"""

import math

import numpy as np

from .flights import METRICS, Cost
from .stats import bootstrap_interval, wilson_interval

__all__ = ["REFERENCE", "WEIGHTINGS", "DEFAULT_SUCCESS", "leaderboard", "rankings", "leaderboard_markdown",
           "success_text", "winners"]

#: The controller the leaderboard compares every other with (its tuned entry where it has one).
REFERENCE = "anitsmc"
#: What a run's success means when the settings do not say (the campaign spec's defaults):
#: settled within ``band_m`` by ``by_s`` and stayed.
DEFAULT_SUCCESS = {"band_m": 0.05, "by_s": 20.0}
#: The leaderboard's rankings under three weightings of the thrust variation (m s^3/N) in the cost:
#: tracking only, the cost's own, and thrust variation charged ten times as much.
WEIGHTINGS = {"tracking only": 0.0, "the cost's": 0.01, "thrust variation x10": 0.1}


def rankings(rows, cost, reference=REFERENCE, weightings=None, resamples=4000):
    """The leaderboard's ranking under each weighting of the thrust variation in the cost.

    Each row's cost is scored again from its ITAE, thrust variation, saturation share and status
    (``Cost.of``) with the weighting's ``thrust_variation_weight``, the rest of ``cost`` as it is.

    Parameters
    ----------
    rows : list of dict
        :func:`benchmark`'s ``rows`` (``itae_m_s2``, ``thrust_tv_N_per_s``, ``sat_share``, ``status``).
    cost : dict or Cost
        The benchmark's cost (its settings' ``cost``).
    reference : str
    weightings : dict, optional
        ``{name: thrust_variation_weight}``; default :data:`WEIGHTINGS`.
    resamples : int

    Returns
    -------
    dict
        ``{weighting: {scenario: [entry, ...]}}``, each a :func:`leaderboard` of the rescored rows.
    """
    base = cost if isinstance(cost, Cost) else Cost(**cost)
    out = {}
    for name, weight in (WEIGHTINGS if weightings is None else weightings).items():
        scored = Cost(after_s=base.after_s, thrust_variation_weight=weight, saturation_share=base.saturation_share,
                      penalty=base.penalty)
        out[name] = leaderboard([dict(r, cost=scored.of(r)) for r in rows], reference, resamples)
    return out


def _quantiles(values):
    values = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if values.size == 0:
        return (math.nan, math.nan)
    p50, p95 = np.quantile(values, [0.5, 0.95], method="inverted_cdf")
    return (float(p50), float(p95))


def leaderboard(rows, reference=REFERENCE, resamples=4000):
    """The leaderboard of a benchmark's rows: per scenario, its entries ranked by median cost.

    Each entry: ``controller``, ``gains``, ``n``, ``median_cost``, ``successes``, ``success_rate``
    and its Wilson 95% interval ``success_ci``; ``{metric: (p50, p95)}`` of :data:`METRICS` over
    the runs that finished (order statistics, the inverted CDF); and against ``reference``'s
    tuned entry where the scenario has one (else its default entry), over the draws both flew,
    ``vs`` (that entry's gains, "tuned" or "default"), ``diff_median`` (the median of the paired
    differences of cost) and its bootstrap 95% interval ``diff_ci`` (None for the reference,
    or without it).

    Parameters
    ----------
    rows : list of dict
        :func:`benchmark`'s ``rows``.
    reference : str
        The controller the others are compared with.
    resamples : int
        Bootstrap resamples of each interval.

    Returns
    -------
    dict
        ``{scenario: [entry, ...]}``, best first.
    """
    board = {}
    keys = []
    for r in rows:
        key = (r["scenario"], r["controller"], r["gains"])
        if key not in keys:
            keys.append(key)
    costs = {k: {r["draw"]: r["cost"] for r in rows if (r["scenario"], r["controller"], r["gains"]) == k} for k in keys}
    for s, c, g in keys:
        mine = [r for r in rows if (r["scenario"], r["controller"], r["gains"]) == (s, c, g)]
        n, k = len(mine), sum(bool(r["success"]) for r in mine)
        ok = [r for r in mine if r["status"] == "ok"]
        entry = {"controller": c, "gains": g, "n": n, "median_cost": float(np.median([r["cost"] for r in mine])),
                 "successes": k, "success_rate": k / n, "success_ci": list(wilson_interval(k, n)),
                 "diverged": sum(r["status"] != "ok" for r in mine),
                 "metrics": {m: list(_quantiles([r.get(m, math.nan) for r in ok])) for m in METRICS},
                 "vs": None, "diff_median": None, "diff_ci": None}
        ref_key = (s, reference, "tuned") if (s, reference, "tuned") in costs else (s, reference, "default")
        ref = costs.get(ref_key)
        if (s, c, g) != ref_key and ref is not None:
            entry["vs"] = ref_key[2]
            draws = sorted(set(ref) & set(costs[(s, c, g)]))
            d = np.array([costs[(s, c, g)][i] - ref[i] for i in draws])
            if d.size:
                entry["diff_median"] = float(np.median(d))
                entry["diff_ci"] = list(bootstrap_interval(d, np.median, resamples=resamples, seed=0))
        board.setdefault(s, []).append(entry)
    for s in board:
        board[s].sort(key=lambda e: (e["median_cost"], e["controller"], e["gains"]))
    return board


_METRIC_HEADS = {"pos_rms_m": "pos RMS (m)", "pos_max_m": "max error (m)", "iae_m_s": "IAE (m s)",
                 "itae_m_s2": "ITAE (m s²)", "settle_s": "settle (s)", "effort_N2_s": "effort (N² s)",
                 "thrust_tv_N_per_s": "thrust TV (N/s)", "sat_share": "saturated"}


def _num(x):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if math.isinf(x):
        return "never"
    return f"{x:.3g}"


def leaderboard_markdown(board, settings=None, wall_s=None):
    """``leaderboard.md``: per scenario, the ranking table and the metrics' p50 / p95.

    Parameters
    ----------
    board : dict
        :func:`leaderboard`'s.
    settings : dict, optional
        The benchmark's settings: with them, the page states the draws and the cost.
    wall_s : float, optional
        The benchmark's wall time (s).
    """
    lines = ["# Controller benchmark", ""]
    reference = (settings or {}).get("reference", REFERENCE)
    if settings is not None:
        c = settings["cost"]
        lines += [f"{settings['runs']} paired draws per scenario (seed {settings['seed']}): every controller meets the "
                  "same model error, disturbance and start in a draw. Cost of a run: the position ITAE after "
                  f"{c['after_s']:g} s plus {c['thrust_variation_weight']:g} x the thrust variation (N/s) after it; "
                  f"{c['penalty']:g} for a run that diverged or sat at a thrust limit more than "
                  f"{100 * c['saturation_share']:.0f}% of the time. Success: {success_text(settings)} and "
                  f"stayed. Δ vs {reference}: the median of the paired differences of cost from {reference}'s tuned "
                  "entry where it has one, else its default (negative: better than it), with its bootstrap 95% "
                  "interval.", ""]
        if wall_s is not None:
            lines += [f"{sum(len(v) for v in board.values())} entries, flown in {wall_s:.0f} s.", ""]
    for scenario, entries in board.items():
        lines += [f"## {scenario}", "",
                  f"| rank | controller | gains | median cost | success | Wilson 95% | Δ cost vs {reference} [95%] |",
                  "|---:|---|---|---:|---:|---|---|"]
        for i, e in enumerate(entries, 1):
            diff = "—" if e["diff_median"] is None else (f"{_num(e['diff_median'])} "
                                                        f"[{_num(e['diff_ci'][0])}, {_num(e['diff_ci'][1])}]")
            lo, hi = e["success_ci"]
            lines.append(f"| {i} | {e['controller']} | {e['gains']} | {_num(e['median_cost'])} | "
                         f"{e['successes']}/{e['n']} | [{lo:.2f}, {hi:.2f}] | {diff} |")
        lines += ["", "p50 / p95 over the runs that finished:", "",
                  "| controller | gains | " + " | ".join(_METRIC_HEADS[m] for m in METRICS) + " |",
                  "|---|---|" + "---:|" * len(METRICS)]
        for e in entries:
            cells = [f"{_num(e['metrics'][m][0])} / {_num(e['metrics'][m][1])}" for m in METRICS]
            lines.append(f"| {e['controller']} | {e['gains']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def success_text(settings):
    """"settled within 5 cm by 20 s": what a run's success was in a benchmark's ``settings``.

    Parameters
    ----------
    settings : dict
        :func:`benchmark`'s; without ``success`` (an older results.json), :data:`DEFAULT_SUCCESS`.
    """
    success = settings.get("success", DEFAULT_SUCCESS)
    return f"settled within {100 * success['band_m']:g} cm by {success['by_s']:g} s"


def winners(board, reference=REFERENCE):
    """One line per scenario: the best entry and where ``reference`` ranks.

    Parameters
    ----------
    board : dict
        :func:`leaderboard`'s.
    reference : str
        The controller whose ranks are named.
    """
    out = []
    for scenario, entries in board.items():
        best = entries[0]
        ranks = [i for i, e in enumerate(entries, 1) if e["controller"] == reference]
        out.append(f"{scenario}: {best['controller']} ({best['gains']}) wins, median cost {_num(best['median_cost'])}"
                   + (f"; {reference} ranks {', '.join(map(str, ranks))} of {len(entries)}" if ranks else ""))
    return out


def _label(entry):
    return entry["controller"] + ("" if entry["gains"] == "default" else f" ({entry['gains']})")


def rank_table(ranked):
    """The ranks under each weighting, as one Markdown table: a row per entry, a column per
    scenario, each cell the entry's ranks under the weightings in order (``"1 / 1 / 2"``).

    Parameters
    ----------
    ranked : dict
        :func:`rankings`'s.
    """
    names = list(ranked)
    scenarios = list(ranked[names[0]])
    cells, order = {}, {}
    for w, board in enumerate(ranked.values()):
        for s in scenarios:
            for k, e in enumerate(board[s], 1):
                cells.setdefault((_label(e), s), [None] * len(names))[w] = k
                order.setdefault(_label(e), []).append(k)
    rows = sorted(order, key=lambda key: (sum(order[key]) / len(order[key]), key))
    lines = ["| entry | " + " | ".join(scenarios) + " |", "|---|" + "---|" * len(scenarios)]
    for key in rows:
        lines.append(f"| {key} | " + " | ".join(" / ".join("—" if r is None else str(r) for r in cells[(key, s)])
                                               if (key, s) in cells else "—" for s in scenarios) + " |")
    return "\n".join(lines)


def robust_findings(ranked, reference=REFERENCE):
    """What holds under every weighting of :func:`rankings`, and what depends on it.

    Two claims are checked under each weighting: the winner of each scenario, and, for each
    entry and scenario, whether its paired cost difference from ``reference`` has a bootstrap
    95% interval below zero (better draw by draw) or above it (worse).

    Parameters
    ----------
    ranked : dict
        :func:`rankings`'s.
    reference : str

    Returns
    -------
    list of str
        Markdown bullets.
    """
    names = list(ranked)
    boards = list(ranked.values())
    scenarios = list(boards[0])
    lines = []
    winners_of = {s: [_label(b[s][0]) for b in boards] for s in scenarios}
    same = [s for s in scenarios if len(set(winners_of[s])) == 1]
    if same:
        lines.append("- The same winner under all three weightings: "
                     + "; ".join(f"{s}, {winners_of[s][0]}" for s in same) + ".")
    for s in scenarios:
        if s not in same:
            lines.append(f"- {s}: the winner depends on the weighting ("
                         + ", ".join(f"{n}: {w}" for n, w in zip(names, winners_of[s], strict=True)) + ").")
    verdicts = {}
    for w, board in enumerate(boards):
        for s in scenarios:
            for e in board[s]:
                if e["diff_ci"] is None:
                    continue
                lo, hi = e["diff_ci"]
                verdicts.setdefault((_label(e), s), [None] * len(boards))[w] = (
                    "better" if hi < 0 else "worse" if lo > 0 else "level")
    better = [k for k, v in verdicts.items() if all(x == "better" for x in v)]
    worse = [k for k, v in verdicts.items() if all(x == "worse" for x in v)]
    depends = [k for k, v in verdicts.items() if len(set(v)) > 1]

    def names_of(keys):
        by_entry = {}
        for label, s in keys:
            by_entry.setdefault(label, []).append(s)
        return "; ".join(f"{label} on {', '.join(ss) if len(ss) < len(scenarios) else 'every scenario'}"
                         for label, ss in by_entry.items()) or "none"

    lines.append(f"- Lower cost than {reference} (its tuned entry where it has one) under all three weightings, "
                 f"draw by draw: {names_of(better)}.")
    lines.append(f"- Higher cost than it under all three: {names_of(worse)}.")
    lines.append(f"- Better, level or worse depending on the weighting: {names_of(depends)}.")
    return lines


def weightings_text(weightings=None):
    """``"tracking only (w = 0), ..."``: the weightings of :func:`rankings` in words."""
    return ", ".join(f"{name} (w = {w:g} m s³/N)" for name, w in (weightings or WEIGHTINGS).items())
