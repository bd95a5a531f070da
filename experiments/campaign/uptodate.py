"""Whether a campaign's results folder is finished, decided from the folder's own record
(``campaign.json``) and the digests of its files alone, as ``make`` decides that a target is up
to date: what ``auvtrack campaign`` asks before it imports anything that flies a campaign. It
needs hashlib, json and tomllib, none of python-control, numba, Dask, pandas or pyarrow.

The results store (``store.ResultStore``) records, each time it writes ``campaign.json``: the
digests of the spec sources it was given (``source_digest``), the SHA-256 of every batch
file it wrote or verified whole, the runs whose time series the campaign keeps, and how many
runs ended ``ok``; :func:`finished` reads them back.
"""

import hashlib
import json
import time
import tomllib
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from ..folders import MANIFEST, foreign_entries, recorded_entries

__all__ = ["Finished", "finished", "recorded_finished", "source_digest", "spec_digest", "file_digest",
           "package_version"]

#: The entries of a campaign's folder that its store records as its own when it opens it.
_STORE_ENTRIES = ("spec.toml", "runs", "series", "damaged", "campaign.json")


def spec_digest(text):
    """The digest of a campaign's spec by its canonical TOML text
    (:meth:`~auvtrack.experiments.campaign.CampaignSpec.to_toml`): 16 hex digits of its SHA-256,
    the ``spec_digest`` of ``campaign.json`` and of each batch file's metadata.

    Parameters
    ----------
    text : str
        The spec's canonical TOML.

    Returns
    -------
    str
    """
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def file_digest(path):
    """SHA-256 (hex) of a file's bytes.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def source_digest(text):
    """SHA-256 (hex) of a spec's TOML source and of every ``best.toml`` its ``[tuned]`` table
    names by path (read as :func:`~auvtrack.experiments.best_gains.read_best` reads it, relative
    to the working folder): two sources with the same digest parse to the same spec. None if
    the text is no TOML, or a ``best.toml`` it names cannot be read.

    Parameters
    ----------
    text : str
        The spec file's text.

    Returns
    -------
    str or None
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return None
    h = hashlib.sha256(text.encode())
    tuned = data.get("tuned")
    for controller, value in (tuned.items() if isinstance(tuned, dict) else ()):
        if isinstance(value, str):
            path = Path(value)
            path = path / "best.toml" if path.is_dir() else path
            try:
                h.update(json.dumps([controller, value, file_digest(path)]).encode())
            except OSError:
                return None
    return h.hexdigest()


def package_version():
    """The installed auvtrack's version (``campaign.json``'s ``auvtrack_version``).

    Returns
    -------
    str
    """
    try:
        return metadata.version("auvtrack")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


@dataclass(frozen=True)
class Finished:
    """A campaign folder with nothing left to fly.

    Attributes
    ----------
    out : Path
        The folder.
    runs : int
        The campaign's runs, every one in the folder.
    ok : int
        Of them, the runs whose status is ``ok``.
    checked_s : float
        Wall time of the check (s).
    """

    out: Path
    runs: int
    ok: int
    checked_s: float

    def report(self):
        """The line ``auvtrack campaign`` prints for a finished campaign whose report is drawn.

        Returns
        -------
        str
        """
        return (f"auvtrack campaign: {self.runs} runs ({self.ok} ok), every one there already (checked in "
                f"{self.checked_s:.1f} s): {self.out / 'summary.md'} and its figures are up to date; remove "
                "summary.md to draw them again")


def finished(spec_path, out):
    """The campaign of ``spec_path`` in ``out`` if the folder's record shows it finished, else
    None: not known to be finished, for the full resume
    (:func:`~auvtrack.experiments.campaign.run`) to decide. Reads only; never raises for what
    it finds. Needs none of python-control, numba, Dask, pandas or pyarrow.

    Finished means that all of this holds, byte for byte:

    - ``spec.toml`` is the spec whose digest ``campaign.json`` names, and ``spec_path`` is one
      of the sources recorded (the same text, and the same ``best.toml`` behind each
      ``[tuned]`` path: ``source_digest``);
    - ``campaign.json`` was written by this version of auvtrack, with every batch done;
    - each batch file and each series file is the one recorded (its SHA-256), and every series
      the campaign keeps is there;
    - the folder holds nothing that no auvtrack command wrote (the output folders' rule).

    Anything else (a byte off, a file missing, damaged, another campaign's or a stranger's,
    another spec, another version, a record written before these digests) is not known to be
    finished: the full resume reads and verifies every batch, sets a damaged one aside and
    flies it again, and refuses what is not this campaign's.

    Parameters
    ----------
    spec_path : str or Path
        The campaign's TOML file, as given to ``auvtrack campaign``.
    out : str or Path
        Its results folder.

    Returns
    -------
    Finished or None
    """
    started = time.perf_counter()
    try:
        given = Path(spec_path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    done = recorded_finished(out, source_digest(given))
    if done is None:
        return None
    return Finished(done.out, done.runs, done.ok, round(time.perf_counter() - started, 3))


def recorded_finished(out, source):
    """:func:`finished`, for a spec source known by its digest (``source_digest``).

    Parameters
    ----------
    out : str or Path
        The results folder.
    source : str or None
        The digest of the spec's source.

    Returns
    -------
    Finished or None
    """
    started = time.perf_counter()
    out = Path(out)
    try:
        record = json.loads((out / "campaign.json").read_text(encoding="utf-8"))
        held = (out / "spec.toml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("spec_digest") != spec_digest(held) \
            or record.get("auvtrack_version") != package_version():
        return None
    sources = record.get("spec_sources")
    if source is None or not isinstance(sources, list) or source not in sources:
        return None
    batches, files = record.get("batches"), record.get("batch_sha256")
    if not isinstance(batches, int) or record.get("batches_done") != batches or not isinstance(files, dict) \
            or sorted(files) != sorted(str(b) for b in range(batches)):
        return None
    series, wanted = record.get("series"), record.get("series_wanted")
    if not isinstance(series, dict) or not isinstance(wanted, list) or sorted(series) != sorted(map(str, wanted)):
        return None
    if not (out / MANIFEST).is_file() or not set(_STORE_ENTRIES) <= set(recorded_entries(out)) \
            or foreign_entries(out):
        return None
    expected = [(out / "runs" / f"batch_{int(b):06d}.parquet", d) for b, d in files.items()]
    expected += [(out / "series" / f"run_{int(r):06d}.npz", d) for r, d in series.items() if str(r).isdigit()]
    for path, digest in expected:
        try:
            if file_digest(path) != digest:
                return None
        except OSError:
            return None
    if len(expected) != len(files) + len(series) or not isinstance(record.get("runs"), int) \
            or not isinstance(record.get("runs_ok"), int):
        return None
    return Finished(out, record["runs"], record["runs_ok"], round(time.perf_counter() - started, 3))
