"""The benchmark's published rows: the per-draw results the README's leaderboard is made of.

``auvtrack benchmark --out DIR`` writes ``DIR/rows.csv`` (one row per run: its entry, draw,
status, success, cost and :data:`~.flights.METRICS`, each float as Python's shortest repr, so it
reads back to the bit) and ``DIR/settings.json`` (the benchmark's settings and wall time);
:func:`publish` copies both into :data:`PUBLISHED`, a folder of the package that is committed,
from which a test on every clone rebuilds the README's table and findings, and a slow test flies
a sample of draws of every scenario again.
"""

import csv
import io
import json
import math
import shutil
from pathlib import Path

from ..folders import as_folder, write_atomic
from .flights import METRICS

__all__ = ["PUBLISHED", "ROW_KEYS", "write_published", "load_published", "publish"]

#: The committed copy of the benchmark's rows and settings.
PUBLISHED = Path(__file__).resolve().parent / "published"
#: The columns of ``rows.csv``.
ROW_KEYS = ("scenario", "controller", "gains", "draw", "status", "success", "cost") + tuple(METRICS)


def _cell(v):
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v)
    return str(getattr(v, "item", lambda: v)())


def write_published(result, out):
    """``rows.csv`` and ``settings.json`` of a benchmark's result into ``out``.

    Parameters
    ----------
    result : dict
        :func:`~auvtrack.experiments.benchmark.benchmark`'s.
    out : str, Path or OutputFolder
    """
    out = as_folder(out)
    (out if isinstance(out, Path) else out.root).mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ROW_KEYS)
    for r in result["rows"]:
        w.writerow([_cell(r.get(k, math.nan)) for k in ROW_KEYS])
    write_atomic(out / "rows.csv", buf.getvalue())
    settings = dict(result["settings"], wall_s=result["wall_s"])
    write_atomic(out / "settings.json", json.dumps(settings, indent=1, sort_keys=True) + "\n")


def load_published(folder=PUBLISHED):
    """``(rows, settings)`` of a folder ``write_published`` wrote (default ``PUBLISHED``, the committed
    copy in the package).

    Parameters
    ----------
    folder : str or Path, optional

    Raises
    ------
    FileNotFoundError
        Naming the command that writes them.
    """
    folder = Path(folder)
    if not (folder / "rows.csv").exists() or not (folder / "settings.json").exists():
        raise FileNotFoundError(f"{folder} has no rows.csv and settings.json: auvtrack benchmark --out DIR writes "
                                "them, python -m auvtrack.apps.benchmark_table DIR --publish publishes them")
    rows = []
    with open(folder / "rows.csv", newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            row = {k: r[k] for k in ("scenario", "controller", "gains", "status")}
            row.update(draw=int(r["draw"]), success=r["success"] == "True", cost=float(r["cost"]),
                       **{m: float(r[m]) for m in METRICS})
            rows.append(row)
    settings = json.loads((folder / "settings.json").read_text(encoding="utf-8"))
    return rows, settings


def publish(folder, to=PUBLISHED):
    """Copy a benchmark's ``rows.csv`` and ``settings.json`` from ``folder`` into ``to``.

    Parameters
    ----------
    folder : str or Path
        ``auvtrack benchmark --out``'s folder.
    to : str or Path, optional
    """
    load_published(folder)                       # refused, naming the command, before anything is copied
    to = Path(to)
    to.mkdir(parents=True, exist_ok=True)
    for name in ("rows.csv", "settings.json"):
        shutil.copyfile(Path(folder) / name, to / name)
