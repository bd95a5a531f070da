"""The README's controller leaderboard, made from the benchmark's published rows.

So it is what the code computes, never typed in::

    auvtrack benchmark --out results/benchmark
    python -m auvtrack.apps.benchmark_table results/benchmark --publish

publishes the run's per-draw rows (``rows.csv``, ``settings.json``) into the package's committed
folder (:data:`~auvtrack.experiments.benchmark.published.PUBLISHED`) and writes the README's
section from them: one table (per scenario, each entry's rank, median cost and successes), the
findings the leaderboard supports (who wins each scenario, and every paired difference from the
reference controller, the settings' ``reference`` (ANITSMC by default), whose 95% interval
excludes zero), the ranks under three weightings of the cost and what holds under all of them,
and the run's time. Without ``--publish`` it prints the section of a folder's rows (default the
published ones). A test on every clone checks the README against the published rows, and a slow
test flies a sample of draws of every scenario again and compares them with the rows.
"""

import json
import re
from pathlib import Path

from ..experiments.benchmark.board import (
    REFERENCE,
    WEIGHTINGS,
    _label,
    rank_table,
    rankings,
    robust_findings,
    success_text,
)
from ..experiments.benchmark.published import PUBLISHED, load_published, publish
from ..experiments.benchmark.suite import leaderboard
from .outputs import print_table

__all__ = ["load_results", "readme_leaderboard", "findings", "section", "published_section", "write_readme", "main",
           "README", "MARKERS"]

#: The README whose section :func:`write_readme` writes.
README = Path(__file__).resolve().parent.parent / "README.md"
#: The section's marker lines (its first line's comment may say more after the colon).
MARKERS = re.compile(r"(<!-- benchmark-table:[^\n]*-->\n)(?P<body>.*?)(\n<!-- /benchmark-table -->)", re.S)


def load_results(path):
    """Read a benchmark's ``results.json``.

    Parameters
    ----------
    path : str or Path
        The file ``auvtrack benchmark`` wrote.

    Returns
    -------
    dict

    Raises
    ------
    FileNotFoundError
        Naming the command that writes it.
    ValueError
        For a file that is not a benchmark's results (not JSON, or no leaderboard and settings).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: run `auvtrack benchmark --out {path.parent}` first")
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON file ({exc}); run `auvtrack benchmark --out "
                         f"{path.parent}` again") from None
    if not (isinstance(results, dict) and isinstance(results.get("leaderboard"), dict)
            and isinstance(results.get("settings"), dict)):
        raise ValueError(f"{path}: not the results.json of auvtrack benchmark (no leaderboard and settings)")
    return results




def _cost(x):
    return f"{x:.3g}"


def readme_leaderboard(board, settings):
    """The leaderboard as one Markdown table: a row per controller (and gains), a column per
    scenario, each cell ``rank. median cost (successes/n)``; rows in the order of their mean rank.

    Parameters
    ----------
    board : dict
        ``{scenario: [entry, ...]}``, best first (:func:`~auvtrack.experiments.benchmark.leaderboard`).
    settings : dict
        The benchmark's settings (``results.json``'s).

    Returns
    -------
    str
    """
    scenarios = list(board)
    ranks, cells = {}, {}
    for s in scenarios:
        for k, e in enumerate(board[s], 1):
            key = _label(e)
            ranks.setdefault(key, []).append(k)
            cells[(key, s)] = f"{k}. {_cost(e['median_cost'])} ({e['successes']}/{e['n']})"
    order = sorted(ranks, key=lambda key: (sum(ranks[key]) / len(ranks[key]), key))
    lines = ["| controller | " + " | ".join(scenarios) + " |", "|---|" + "---|" * len(scenarios)]
    for key in order:
        lines.append(f"| {key} | " + " | ".join(cells.get((key, s), "—") for s in scenarios) + " |")
    c = settings["cost"]
    lines += ["", f"Each cell: rank, median cost (m s²) and runs that {success_text(settings)}, over "
              f"{settings['runs']} paired draws (seed {settings['seed']}); cost = position ITAE after "
              f"{c['after_s']:g} s + {c['thrust_variation_weight']:g} x thrust variation (N/s), "
              f"{c['penalty']:g} for a run that diverged or sat at a thrust limit more than "
              f"{100 * c['saturation_share']:.0f}% of the time."]
    return "\n".join(lines)


def findings(board, reference=REFERENCE):
    """What the leaderboard shows, one line each: the winner of each scenario, then every
    entry whose paired cost difference from ``reference`` (its tuned entry where the scenario has
    one) has a bootstrap 95% interval that excludes zero (better or worse than it, draw by draw).

    Parameters
    ----------
    board : dict
        ``{scenario: [entry, ...]}``, best first.
    reference : str
        The controller every other is compared with.

    Returns
    -------
    list of str
    """
    lines = []
    for s, entries in board.items():
        ranks = [f"{_label(e)} ranks {k}" for k, e in enumerate(entries, 1) if e["controller"] == reference]
        where = f"; {', '.join(ranks)} of {len(entries)}" if ranks else ""
        lines.append(f"- {s}: {_label(entries[0])} wins (median cost {_cost(entries[0]['median_cost'])}){where}.")
    better, worse = [], []
    paired = {e.get("vs") for entries in board.values() for e in entries if e["diff_ci"] is not None}
    tuned = paired == {"tuned"}                 # every difference is from the reference's tuned entry
    for s, entries in board.items():
        for e in entries:
            if e["diff_ci"] is None:
                continue
            lo, hi = e["diff_ci"]
            against = f" against {reference} (tuned)" if e.get("vs") == "tuned" and not tuned else ""
            text = f"{_label(e)} on {s}{against} ({_cost(e['diff_median'])} [{_cost(lo)}, {_cost(hi)}])"
            if hi < 0:
                better.append(text)
            elif lo > 0:
                worse.append(text)
    ref = f"{reference} (tuned)" if tuned else reference
    lines.append(f"- Lower cost than {ref}, draw by draw (median paired difference [95%]): "
                 + ("; ".join(better) if better else "none") + ".")
    lines.append(f"- Higher cost than {ref}: " + ("; ".join(worse) if worse else "none") + ".")
    return lines


def section(results):
    """The README section's body (between its markers): the table, a blank line, the findings.

    Parameters
    ----------
    results : dict
        ``results.json``'s contents (:func:`load_results`), or any dict with its
        ``leaderboard`` and ``settings``.

    Returns
    -------
    str
    """
    board, settings = results["leaderboard"], results["settings"]
    lines = findings(board, settings.get("reference", REFERENCE))
    return readme_leaderboard(board, settings) + "\n\n" + "\n".join(lines)


def published_section(rows, settings):
    """The README section's body made from a benchmark's rows: :func:`section` of their
    leaderboard, then the ranks under three weightings and what holds under all, and the run's
    time.

    Parameters
    ----------
    rows : list of dict
        The benchmark's rows (:func:`~auvtrack.experiments.benchmark.published.load_published`).
    settings : dict
        Its settings (with ``wall_s``).

    Returns
    -------
    str
    """
    reference = settings.get("reference", REFERENCE)
    body = section({"leaderboard": leaderboard(rows, reference), "settings": settings})
    ranked = rankings(rows, settings["cost"], reference)
    weights = ", ".join(f"{name}, w = {w:g}" for name, w in WEIGHTINGS.items())
    lines = ["", "Ranks under three weightings of the thrust variation in the cost (w in m s³/N; each cell: "
             f"{weights}):", "", rank_table(ranked), ""]
    lines += robust_findings(ranked, reference)
    lines += ["", f"{len(rows):,} runs flown in {settings['wall_s']:.0f} s by {settings['workers']} worker "
              f"processes, {settings['compile_s']:.0f} s of it until the loops of its {settings['loops']} cases were "
              "compiled or loaded."]
    return body + "\n" + "\n".join(lines)


def write_readme(text, readme=README):
    """Put ``text`` between the README's benchmark-table markers.

    Parameters
    ----------
    text : str
        :func:`published_section`'s.
    readme : str or Path, optional
    """
    readme = Path(readme)
    old = readme.read_text(encoding="utf-8")
    if not MARKERS.search(old):
        raise ValueError(f"{readme} has no section between <!-- benchmark-table: ... --> and <!-- /benchmark-table -->")
    readme.write_text(MARKERS.sub(lambda m: m.group(1) + text + m.group(3), old, count=1), encoding="utf-8")


def _render(loaded, args):
    rows, settings = loaded
    text = published_section(rows, settings)
    if args.publish:
        publish(args.path)
        write_readme(text)
    return text


def main(argv=None):
    """``python -m auvtrack.apps.benchmark_table [FOLDER] [--publish]``: print
    :func:`published_section` of a benchmark's rows (default the published ones) and return 0;
    with ``--publish``, publish them and write the README's section too; 1 with a message when
    the rows are missing.

    Parameters
    ----------
    argv : list of str, optional
        The command's arguments; None reads them from ``sys.argv``.
    """
    return print_table(argv, "python -m auvtrack.apps.benchmark_table",
                       "Print the README's controller leaderboard from a benchmark's rows.csv and settings.json.",
                       str(PUBLISHED), "the folder auvtrack benchmark --out wrote", load_published, _render,
                       flags=(("--publish", "copy the folder's rows into the package and write the README's "
                                            "section from them"),))


if __name__ == "__main__":
    raise SystemExit(main())
