"""A campaign's statistics, per case (scenario and controller): how many runs succeeded, the
percentiles of its metrics, what each metric is sensitive to, and ``summary.md``.
"""

import math

import numpy as np
from scipy.stats import rankdata

from .factors import _TEXT

__all__ = ["case_statistics", "sensitivity", "paired_comparison", "summary_markdown", "wilson_interval",
           "SUMMARY_METRICS", "SENSITIVITY_METRICS", "sensitivity_metrics"]

#: The metrics summarised, with their labels (settle time: a run that never settles counts as
#: never, i.e. +inf, in its percentiles).
SUMMARY_METRICS = {
    "settle_5cm_s": "settle 5 cm (s)",
    "pos_rms_ss_m": "pos. RMS t>=50 s (m)",
    "thrust_tv_per_s_after_10s": "thrust TV after 10 s (N/s)",
    "sat_fraction_after_10s": "saturated share after 10 s",
}
_PERCENTILES = (5, 50, 95)
#: The metrics set against every factor (sensitivity), with their labels; the whole run's thrust
#: variation only when runs are too short for the one after 10 s (:func:`sensitivity_metrics`).
SENSITIVITY_METRICS = {"pos_rms_ss_m": "pos. RMS t>=50 s (m)", "settle_5cm_s": "settle 5 cm (s)",
                       "thrust_tv_per_s_after_10s": "thrust TV after 10 s (N/s)", "thrust_tv_per_s": "thrust TV (N/s)"}


def sensitivity_metrics(table):
    """The :data:`SENSITIVITY_METRICS` a table has values of, in order."""
    have = [m for m in SENSITIVITY_METRICS if m in table and table[m].notna().any()]
    if "thrust_tv_per_s_after_10s" in have:
        have.remove("thrust_tv_per_s")
    return have


def wilson_interval(successes, n, z=1.959963984540054):
    """The Wilson score interval of a success rate (95% by default): ``(low, high)``."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _values(group, metric):
    v = group[metric].to_numpy(dtype=float, na_value=np.nan)
    if metric.startswith("settle"):
        v = np.where(np.isnan(v), np.inf, v)          # never settled
    return v


def case_statistics(table):
    """Per case, the counts, the success rate and the percentiles of :data:`SUMMARY_METRICS`.

    Parameters
    ----------
    table : pandas.DataFrame
        A campaign's rows.

    Returns
    -------
    list of dict
        One per (scenario, controller), in the table's order of first appearance: ``runs``,
        ``ok``, ``diverged``, ``error``, ``success`` (rate over all runs), ``success_ci`` (Wilson
        95%), and ``p5``/``p50``/``p95`` of each metric over the runs that finished (numpy's
        linear percentiles; for settle times, which may be never, ``inverted_cdf``).
    """
    out = []
    for (scenario, controller), group in table.groupby(["scenario", "controller"], sort=False):
        n = len(group)
        status = group["status"].value_counts()
        ok = group[group["status"] == "ok"]
        wins = int(ok["success"].fillna(False).astype(bool).sum()) if "success" in ok else 0
        stats = {"scenario": scenario, "controller": controller, "runs": n, "ok": int(status.get("ok", 0)),
                 "diverged": int(status.get("diverged", 0)), "error": int(status.get("error", 0)),
                 "success": wins / n if n else math.nan, "success_ci": wilson_interval(wins, n)}
        for metric in SUMMARY_METRICS:
            v = _values(ok, metric) if metric in ok else np.array([])
            # a settle time may be never (inf): no interpolation there, inf - inf has no value
            method = "inverted_cdf" if metric.startswith("settle") else "linear"
            for q in _PERCENTILES:
                stats[f"{metric}_p{q}"] = float(np.percentile(v, q, method=method)) if v.size else math.nan
        out.append(stats)
    return out


def sensitivity(table, factors, metric="pos_rms_ss_m"):
    """Spearman rank correlation of ``metric`` with each numeric factor, per controller.

    Returns
    -------
    dict
        ``{controller: {factor name: rho}}`` (NaN where a factor or the metric is constant).
    """
    out = {}
    ok = table[table["status"] == "ok"]
    for controller, group in ok.groupby("controller", sort=False):
        y = group[metric].to_numpy(dtype=float, na_value=np.nan)
        row = {}
        for f in factors:
            if f.name in _TEXT or f.dist == "fixed":
                continue
            x = group[f.name].to_numpy(dtype=float)
            keep = np.isfinite(x) & np.isfinite(y)
            row[f.name] = _spearman(x[keep], y[keep])
        out[controller] = row
    return out


def _spearman(x, y):
    if x.size < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan
    return float(np.corrcoef(rankdata(x), rankdata(y))[0, 1])      # Spearman: Pearson of the ranks


def paired_comparison(table, metric="pos_rms_ss_m"):
    """For two controllers flown on the same draws: the share of draws where the first
    (in the spec's order) has the smaller ``metric``, per scenario.

    Returns
    -------
    dict
        ``{scenario: (first, second, share, draws)}``; empty unless there are two controllers.
    """
    out = {}
    ok = table[table["status"] == "ok"]
    for scenario, group in ok.groupby("scenario", sort=False):
        controllers = list(dict.fromkeys(group["controller"]))
        if len(controllers) != 2:
            continue
        a, b = (group[group["controller"] == c].set_index("draw")[metric] for c in controllers)
        both = a.index.intersection(b.index)
        if len(both):
            out[scenario] = (controllers[0], controllers[1], float((a[both] < b[both]).mean()), len(both))
    return out


def _fmt(v, metric=""):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    if metric.startswith("settle"):
        return f"{v:.2f}"
    if metric.startswith("thrust"):
        return f"{v:.1f}"
    return f"{v:.4g}"


def summary_markdown(spec, table, wall_s=None, figures=(), runs_flown=None):
    """``summary.md`` of a campaign: what ran, per-case statistics, the paired comparison,
    sensitivities and the figures (file names relative to the summary).

    Parameters
    ----------
    spec : CampaignSpec
    table : pandas.DataFrame
    wall_s : float, optional
        Wall time of the call that ran the campaign (s), as in ``campaign.json``.
    figures : sequence of str
    runs_flown : int, optional
        Runs that call flew (default: every row); the rest were there already.
    """
    lines = [f"# Campaign `{spec.name}`", ""]
    flown = len(table) if runs_flown is None else runs_flown
    if wall_s and flown:
        timing = f"; {flown} runs flown in {wall_s:.1f} s wall ({flown / wall_s:.1f} runs/s)"
    elif wall_s is not None:
        timing = f"; every run was there already (checked in {wall_s:.1f} s)"
    else:
        timing = ""
    lines.append(f"{len(table)} of {spec.runs} runs: scenarios {', '.join(spec.scenarios)}; controllers "
                 f"{', '.join(spec.controllers)}; feedback {spec.feedback}; master seed {spec.seed}" + timing + ".")
    lines.append(f"Success: the position error below {spec.success_band * 100:g} cm from t = {spec.success_by:g} s "
                 "to the end. Percentiles are over the runs that finished; a run that never settles counts as "
                 "never.")
    lines += ["", "## Per controller", ""]
    head = ["scenario", "controller", "runs", "ok", "diverged", "error", "success (95% CI)"]
    for _metric, label in SUMMARY_METRICS.items():
        head.append(f"{label} p5 / p50 / p95")
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for s in case_statistics(table):
        lo, hi = s["success_ci"]
        cells = [s["scenario"], s["controller"], str(s["runs"]), str(s["ok"]), str(s["diverged"]), str(s["error"]),
                 f"{s['success'] * 100:.1f}% ({lo * 100:.1f}-{hi * 100:.1f})"]
        for metric in SUMMARY_METRICS:
            cells.append(" / ".join(_fmt(s[f"{metric}_p{q}"], metric) for q in _PERCENTILES))
        lines.append("| " + " | ".join(cells) + " |")
    paired = paired_comparison(table)
    if paired:
        lines += ["", "## Paired: the same draw flown by both", ""]
        for scenario, (a, b, share, n) in paired.items():
            lines.append(f"- {scenario}: {a} tracks closer than {b} (pos. RMS t>=50 s) on {share * 100:.1f}% "
                         f"of {n} draws.")
    columns, names = [], []
    for metric in sensitivity_metrics(table):
        label = SENSITIVITY_METRICS[metric]
        for controller, row in sensitivity(table, spec.factors, metric).items():
            columns.append((f"{controller}: {label}", row))
            names += [n for n in row if n not in names]
    if columns:
        lines += ["", "## Sensitivity: Spearman rank correlation of each metric with each factor", "",
                  "Over the runs that finished (a settle time that never came is left out); near 0: the metric does "
                  "not follow the factor, near +-1: it follows it monotonically.", ""]
        lines.append("| factor | " + " | ".join(c for c, _ in columns) + " |")
        lines.append("|---|" + "---|" * len(columns))
        for name in names:
            lines.append(f"| {name} | " + " | ".join(_fmt(row.get(name, math.nan)) for _, row in columns) + " |")
    failed = table[table["status"] != "ok"]
    if len(failed):
        lines += ["", "## Runs that did not finish", ""]
        for _, r in failed.head(20).iterrows():
            lines.append(f"- run {int(r['run'])} ({r['controller']}): {r['status']}: {r['message']}")
        if len(failed) > 20:
            lines.append(f"- ... and {len(failed) - 20} more (status column of the results)")
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{name}]({name})" for name in figures]
    lines += ["", "Rows: `runs/*.parquet` (one per run: factors, metrics, status). Any run is flown again alone by "
              "`auvtrack.campaign.rerun(spec, run)`.", ""]
    return "\n".join(lines)
