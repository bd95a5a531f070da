"""``auvtrack benchmark``: fly the controller benchmark and write what a person reads
(``leaderboard.md``, with the rankings under three weightings and the tuning's convergence and
bound flags, and its figures) and what a script reads (``results.json``, ``results.csv``, and the
per-draw ``rows.csv`` with ``settings.json`` that the README's table is made from).
"""

import csv
import math
import sys

import numpy as np

from ..experiments.benchmark.board import rank_table, rankings, robust_findings, weightings_text
from ..experiments.benchmark.flights import METRICS
from ..experiments.benchmark.published import write_published
from ..experiments.benchmark.suite import DEFAULT_RUNS, SUITE, benchmark, leaderboard, leaderboard_markdown, winners
from ..experiments.benchmark.tuning_record import load_record, tuning_markdown
from ..experiments.folders import OutputFolder, as_folder, replacing
from .figures import new_figure, save_figure
from .outputs import write_atomic, write_json

__all__ = ["run_benchmark", "benchmark_figures", "convergence_figure", "write_results", "report_markdown",
           "DEFAULT_RUNS", "SUITE"]

_ROW_KEYS = ("scenario", "controller", "gains", "draw", "run", "status", "cost", "success") + tuple(METRICS)


def _label(controller, gains):
    return {"default": controller, "tuned": f"{controller}*"}.get(gains, f"{controller} ({gains})")


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return _clean(x.item())
    return x


def write_results(result, board, out):
    """``results.json`` (settings, leaderboard, one row per run) and ``results.csv`` (the rows),
    each written whole, into ``out`` (a path or an :class:`~auvtrack.experiments.folders.OutputFolder`).
    """
    out = as_folder(out)
    rows = result["rows"]
    factor_keys = [k for k in rows[0] if "." in k] if rows else []
    keys = list(_ROW_KEYS) + factor_keys + ["message"]
    write_json(out / "results.json", {"settings": result["settings"], "wall_s": result["wall_s"],
                                      "leaderboard": board,
                                      "rows": [{k: _clean(r.get(k)) for k in keys} for r in rows]})
    with replacing(out / "results.csv") as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in keys})


def benchmark_figures(result, board, out):
    """Per scenario ``<scenario>_cost.png`` (box plot and empirical CDF of the cost per entry) and
    ``<scenario>_tracking.png`` (each entry's median draw: its north-east path and position
    error); returns the file names.
    """
    out = as_folder(out)
    names = []
    rows = result["rows"]
    for scenario, entries in board.items():
        labels = [_label(e["controller"], e["gains"]) for e in entries]
        costs = [np.array([r["cost"] for r in rows if (r["scenario"], r["controller"], r["gains"]) ==
                           (scenario, e["controller"], e["gains"])]) for e in entries]
        fig, (ax1, ax2) = new_figure(1, 2, figsize=(13, 5))
        ax1.boxplot(costs, whis=(5, 95))
        ax1.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right")
        ax1.set_yscale("log")
        ax1.set_ylabel("cost: ITAE + w TV (m s²)")
        ax1.set_title(f"{scenario}: cost per controller (best first; * tuned)")
        ax1.grid(True, axis="y", alpha=0.3)
        for label, c in zip(labels, costs, strict=True):
            x = np.sort(c)
            ax2.step(x, np.arange(1, x.size + 1) / x.size, where="post", label=label)
        ax2.set_xscale("log")
        ax2.set_xlabel("cost (m s²)")
        ax2.set_ylabel("share of draws with cost ≤ x")
        ax2.set_title(f"{scenario}: empirical CDF of the cost")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=8)
        names.append(save_figure(fig, out / f"{scenario}_cost.png").name)

        traces = [(label, result["series"].get((scenario, e["controller"], e["gains"])))
                  for label, e in zip(labels, entries, strict=True)]
        traces = [(label, tr) for label, tr in traces if tr is not None]
        if not traces:
            continue
        fig, (ax1, ax2) = new_figure(1, 2, figsize=(13, 5))
        first = traces[0][1]
        ax1.plot(first["eta_d"][1], first["eta_d"][0], "k--", lw=1.5, label="reference")
        for label, tr in traces:
            ax1.plot(tr["eta"][1], tr["eta"][0], lw=1, label=f"{label} (draw {tr['draw']})")
            err = np.linalg.norm(tr["eta"][:3] - tr["eta_d"][:3], axis=0)
            ax2.plot(tr["t"], np.maximum(err, 1e-6), lw=1, label=label)
        ax1.set_xlabel("east y (m)")
        ax1.set_ylabel("north x (m)")
        ax1.set_title(f"{scenario}: path of each controller's median draw")
        ax1.legend(fontsize=7)
        ax1.grid(True, alpha=0.3)
        ax2.set_yscale("log")
        ax2.set_xlabel("t (s)")
        ax2.set_ylabel("position error ‖η₁ − η₁d‖ (m)")
        ax2.set_title(f"{scenario}: position error of the median draw")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=7)
        names.append(save_figure(fig, out / f"{scenario}_tracking.png").name)
    return names


def convergence_figure(record, out):
    """``convergence.png``: each study's best-so-far validation cost against its trials, a panel per
    vehicle, a line per controller, its chosen trial marked at its validation cost (hollow: the
    re-tune was worse, the earlier point kept) and its budget's end dotted; returns the file's
    name (None without a record).

    Parameters
    ----------
    record : dict
        The tuning record (``auvtrack.experiments.benchmark.tuning_record.load_record``).
    out : str, Path or OutputFolder
    """
    if not record:
        return None
    out = as_folder(out)
    fig, axes = new_figure(1, len(record), figsize=(6.5 * len(record), 4.8), squeeze=False)
    for ax, (vehicle, studies) in zip(axes[0], record.items(), strict=True):
        for controller, r in studies.items():
            c = r["convergence"]
            curve = np.array(c["curve"], dtype=float)
            trials = np.arange(1, curve.size + 1)
            line, = ax.step(trials, curve, where="post", lw=1.3, label=f"{controller} ({c['trials']} trials)")
            # the chosen point at its own validation cost (one of the best by training cost, judged
            # after the study stopped, may lie below the curve of the trials judged as they ran)
            ax.plot([c["best_trial"] + 1], [r["validation_cost"]], "o", color=line.get_color(), ms=5,
                    mfc="white" if r.get("kept") else line.get_color())
            ax.axvline(c["budget"], color=line.get_color(), ls=":", lw=0.8, alpha=0.6)
        ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel("best validation cost so far (m s²)")
        ax.set_title(f"{vehicle}: each study (dot: chosen trial, hollow if kept; dotted: budget)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return save_figure(fig, out / "convergence.png").name


def report_markdown(result, board):
    """``leaderboard.md``: the leaderboard, the rankings under :data:`~auvtrack.experiments.benchmark.board.WEIGHTINGS`
    and what holds under all of them, and the tuning's convergence and bound flags.

    Parameters
    ----------
    result : dict
        :func:`~auvtrack.experiments.benchmark.benchmark`'s (its ``rows`` and ``settings``).
    board : dict
        Its leaderboard.
    """
    settings = result["settings"]
    ranked = rankings(result["rows"], settings["cost"], settings["reference"])
    lines = [leaderboard_markdown(board, settings, result.get("wall_s")),
             "## Rankings under three weightings", "",
             f"The cost scored again with the thrust variation's weight w: {weightings_text()}. Each cell: the "
             "entry's rank under each, in that order.", "", rank_table(ranked), ""]
    lines += robust_findings(ranked, settings["reference"]) + [""]
    lines.append(tuning_markdown(load_record()))
    return "\n".join(lines)


def run_benchmark(out, tuned=None, runs=DEFAULT_RUNS, workers=None, duration=None, scenarios=None,
                  controllers=None, only=None):
    """Fly the benchmark and write ``leaderboard.md``, ``results.json``, ``results.csv``, the
    published rows (``rows.csv``, ``settings.json``) and the figures into ``out``; print the
    winners; return 0.
    """
    out = OutputFolder(out, "benchmark")             # refused before the flights, not after
    kw = {} if scenarios is None else {"scenarios": tuple(scenarios)}
    result = benchmark(tuned=tuned, runs=runs, workers=workers, duration=duration, controllers=controllers,
                       only=only, **kw)
    board = leaderboard(result["rows"], reference=result["settings"]["reference"])
    write_atomic(out / "leaderboard.md", report_markdown(result, board))
    write_results(result, board, out)
    write_published(result, out)
    figures = benchmark_figures(result, board, out)
    if convergence_figure(load_record(), out):
        figures.append("convergence.png")
    for line in winners(board, result["settings"]["reference"]):
        print(line)
    print(f"wrote {out.root / 'leaderboard.md'}, results.json, results.csv and {len(figures)} figures", file=sys.stderr)
    return 0
