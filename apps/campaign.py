"""``auvtrack campaign``: run a Monte Carlo campaign and write the report a person reads:
``summary.md`` and its figures (per-controller box plots, empirical CDFs, each metric against
each factor, the worst runs' position errors).
"""

import signal
import sys
import threading
from pathlib import Path

import numpy as np

from ..experiments.campaign import example_spec, load_spec
from ..experiments.campaign import run as run_campaign
from ..experiments.campaign.execution import WorkersLost
from ..experiments.campaign.factors import _TEXT, QUANTITIES
from ..experiments.campaign.summary import SENSITIVITY_METRICS, SUMMARY_METRICS, sensitivity_metrics, summary_markdown
from ..experiments.campaign.uptodate import Finished
from ..experiments.folders import OutputFolder, as_folder
from .figures import new_figure, save_figure
from .outputs import write_atomic

__all__ = ["campaign", "campaign_figures", "factor_label"]

_TITLES = {"anitsmc": "ANITSMC", "apism": "APISM"}


def _label(controller):
    return _TITLES.get(controller, controller)


def factor_label(name):
    """An axis label for a factor, with its unit from :data:`QUANTITIES`: ``initial.yaw (deg)``,
    ``model.mass (x nominal)``.
    """
    unit = QUANTITIES.get(name, ("",))[0]
    if unit == "x":
        return f"{name} (x nominal)"
    return f"{name} ({unit})" if unit else name


def _groups(table):
    ok = table[table["status"] == "ok"]
    return [(f"{_label(c)}" + (f" ({s})" if table["scenario"].nunique() > 1 else ""), g)
            for (s, c), g in ok.groupby(["scenario", "controller"], sort=False)]


def campaign_figures(spec, table, out):
    """Write the campaign's figures into ``out``; return their file names.

    Parameters
    ----------
    spec : CampaignSpec
    table : pandas.DataFrame
    out : Path or OutputFolder

    Returns
    -------
    list of str
    """
    out = as_folder(out)
    groups = _groups(table)
    if not groups:
        return []
    names = []

    fig, axes = new_figure(1, len(SUMMARY_METRICS), figsize=(4.2 * len(SUMMARY_METRICS), 4.2))
    for ax, (metric, label) in zip(np.atleast_1d(axes), SUMMARY_METRICS.items(), strict=True):
        data = [g[metric].to_numpy(dtype=float, na_value=np.nan) for _, g in groups]
        data = [d[np.isfinite(d)] for d in data]
        ax.boxplot(data, showfliers=True, whis=(5, 95))
        ax.set_xticks(range(1, len(groups) + 1), [name for name, _ in groups])
        ax.set_title(label, fontsize=10)
        if metric in ("pos_rms_ss_m", "thrust_tv_per_s_after_10s"):
            _log_scale_if_positive(ax, "y", data)
    fig.suptitle(f"{spec.name}: per controller, runs that finished (box: quartiles; whiskers: p5-p95; "
                 "settle: the runs that settled)")
    names.append(save_figure(fig, out / "boxplots.png").name)

    fig, axes = new_figure(1, 2, figsize=(11, 4.2))
    for ax, metric in zip(axes, ("settle_5cm_s", "pos_rms_ss_m"), strict=True):
        for name, g in groups:
            v = np.sort(g[metric].to_numpy(dtype=float, na_value=np.nan))
            finite = v[np.isfinite(v)]
            share = np.arange(1, finite.size + 1) / max(1, v.size)     # never-settled runs keep the curve below 1
            ax.step(finite, share, where="post", label=name)
        ax.set_xlabel(SUMMARY_METRICS[metric])
        ax.set_ylabel("share of runs")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        if metric == "pos_rms_ss_m":
            _log_scale_if_positive(ax, "x", [g[metric].to_numpy(dtype=float, na_value=np.nan) for _, g in groups])
        ax.legend()
    fig.suptitle("empirical CDFs (a run that never settles keeps the settle curve below 1)")
    names.append(save_figure(fig, out / "cdfs.png").name)

    numeric = [f for f in spec.factors if f.name not in _TEXT and f.dist != "fixed"]
    # each metric against each factor, a figure per metric (the tracking's is sensitivity.png);
    # a metric without values (a steady state after a short run's end) has none
    for metric in sensitivity_metrics(table) if numeric else ():
        cols = min(4, len(numeric))
        rows = -(-len(numeric) // cols)
        fig, axes = new_figure(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
        for ax, f in zip(axes.ravel(), numeric, strict=False):
            for j, (name, g) in enumerate(groups):
                x = g[f.name].to_numpy(dtype=float)
                y = g[metric].to_numpy(dtype=float, na_value=np.nan)
                ax.scatter(x, y, s=4, alpha=0.35, color=f"C{j}", label=name)
                centres, medians = _binned_median(x, y)
                ax.plot(centres, medians, color=f"C{j}", lw=1.8)
            ax.set_xlabel(factor_label(f.name), fontsize=9)
            _log_scale_if_positive(ax, "y", [g[metric].to_numpy(dtype=float, na_value=np.nan) for _, g in groups])
        for ax in axes.ravel()[len(numeric):]:
            ax.set_visible(False)
        axes[0, 0].set_ylabel(SENSITIVITY_METRICS[metric])
        axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"{SENSITIVITY_METRICS[metric]} against each factor (lines: binned medians; a settle time "
                     "that never came is left out)")
        file = "sensitivity.png" if metric == "pos_rms_ss_m" else f"sensitivity_{metric}.png"
        names.append(save_figure(fig, out / file).name)

    # the series this campaign kept (its run's record), never whatever else the folder holds
    series = sorted(table.attrs.get("series", {}).items())
    by_run = table.set_index("run")
    shown = 0
    if series:
        fig, ax = new_figure(figsize=(9, 4.5))
        for run, path in series:
            try:
                with np.load(path) as d:
                    err = np.linalg.norm(d["eta"][:3] - d["eta_d"][:3], axis=0)
                    t = d["t"]
                controller = _label(by_run.loc[run, "controller"])
            except (OSError, ValueError, KeyError, IndexError) as exc:
                print(f"auvtrack campaign: left {path} out of worst_runs.png ({type(exc).__name__}: {exc})",
                      file=sys.stderr)
                continue
            ax.semilogy(t, np.maximum(err, 1e-6), lw=0.9, label=f"run {run} ({controller})")
            shown += 1
        ax.axhline(spec.success_band, color="k", ls=":", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|position error| (m)")
        ax.set_title(f"worst runs by {spec.keep_by}, and the chosen ones")
        if shown:
            ax.legend(fontsize=8, ncol=2)
        names.append(save_figure(fig, out / "worst_runs.png").name)
    return names


def _log_scale_if_positive(ax, axis, arrays):
    """A log axis when the values shown are positive (a campaign of short runs has no steady state)."""
    values = np.concatenate([np.asarray(a, float).ravel() for a in arrays]) if arrays else np.array([])
    values = values[np.isfinite(values)]
    if values.size and values.min() > 0:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")


def _binned_median(x, y, bins=8):
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size < 2 * bins or np.ptp(x) == 0:
        return np.array([]), np.array([])
    edges = np.quantile(x, np.linspace(0, 1, bins + 1))
    centres, medians = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (x >= lo) & (x <= hi)
        if inside.any():
            centres.append(np.median(x[inside]))
            medians.append(np.median(y[inside]))
    return np.array(centres), np.array(medians)


def campaign(spec_path=None, out=None, workers=None, scheduler=None, example=False, executor="dask"):
    """The ``auvtrack campaign`` command.

    Parameters
    ----------
    spec_path : str, optional
        The campaign's TOML file.
    out : str, optional
        Results folder.
    workers : int, optional
    scheduler : str, optional
    example : bool
        Print the example spec (TOML) and return.
    executor : str

    Returns
    -------
    int
        Exit status: 0 done, 130 interrupted (the batches written are kept; the same command
        resumes).
    """
    if example:
        sys.stdout.write(example_spec().to_toml())
        return 0
    if spec_path is None or out is None:
        raise ValueError("give a spec and --out DIR (auvtrack campaign SPEC.toml --out DIR), or --example")
    spec = load_spec(spec_path)         # (run() refuses a case that cannot run before --out is touched)
    out = Path(out)
    stop = threading.Event()

    def on_sigint(signum, frame):
        # the first Ctrl-C stops between batches (a KeyboardInterrupt inside a compiled run would
        # surface as a SystemError); a second one interrupts at once
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("\nauvtrack campaign: stopping after the batches in flight (Ctrl-C again to stop now)",
              file=sys.stderr)

    previous = signal.signal(signal.SIGINT, on_sigint) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        # the spec's file itself, whose digest campaign.json records: the same command again then
        # finds the campaign finished from the folder alone (experiments.campaign.uptodate)
        table = run_campaign(spec_path, out, workers=workers, scheduler=scheduler, executor=executor, stop=stop)
    except KeyboardInterrupt:
        print(f"auvtrack campaign: interrupted; the finished batches are in {out / 'runs'}: run the same "
              "command again to go on from there", file=sys.stderr)
        return 130
    except WorkersLost as exc:
        print(f"auvtrack campaign: error: {exc} ({out / 'runs'})", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    wall = table.attrs["wall_s"]
    ok = int((table["status"] == "ok").sum())
    flown = table.attrs["runs_flown"]
    if not flown and not table.attrs["series_flown"] and (out / "summary.md").is_file():
        print(Finished(out, len(table), ok, wall).report())
        return 0
    folder = OutputFolder(out, "campaign", what="a campaign's results folder")    # run() claimed it
    figures = campaign_figures(spec, table, folder)
    write_atomic(folder / "summary.md", summary_markdown(spec, table, wall, figures, flown))
    print(f"auvtrack campaign: {len(table)} runs ({ok} ok; {flown} flown now, in {wall:.1f} s); wrote in {out}:")
    print("  summary.md        the statistics, per controller")
    for name in figures:
        print(f"  {name:<17} figure")
    print(f"  runs/             the rows, {len(table)} runs in Parquet (one file per batch)")
    if table.attrs["series"]:
        print(f"  series/           time series of {len(table.attrs['series'])} runs (the worst, and those chosen)")
    print("  campaign.json     version, spec digest, wall time; spec.toml: the spec")
    return 0
