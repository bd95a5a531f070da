"""A campaign's results folder: the spec, the package version, and one Parquet file per batch of
runs, each written whole (a temporary file renamed) so that an interrupted campaign leaves only
complete batches, which a rerun with the same spec skips.

Layout of ``out``::

    spec.toml              the campaign, as given
    campaign.json          package version, spec digest, batches, the series kept, wall time
    runs/batch_000012.parquet    runs 12*batch .. 13*batch - 1, one row each
    series/run_000123.npz  time series of the runs kept (worst and chosen)
    damaged/               batch files found damaged, moved aside (their batches were redone)

What is in the folder is trusted only as far as it is verified:

- The folder belongs to one campaign: it is empty (or new) when the campaign starts, or its
  ``spec.toml`` is this campaign's, and it holds nothing but what auvtrack wrote (the output
  folders' rule, :class:`~auvtrack.experiments.folders.OutputFolder`). Any other folder is
  refused, and nothing in it is read, overwritten or removed.
- Each batch file carries, in its Parquet metadata, the digest of its campaign's spec and a
  SHA-256 of its rows' values. A batch counts as done only when the whole file reads and both
  match: a damaged file (a flipped byte, a truncated write) is renamed ``*.damaged`` and its
  batch flown again; a batch file of another campaign is never adopted.
- A series file counts only when its SHA-256 is the one ``campaign.json`` recorded for it.
"""

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from ..folders import OutputFolder, write_atomic
from .cases import ROW_KEYS
from .factors import _INTEGER, _TEXT
from .spec import METRIC_COLUMNS, parse_spec
from .uptodate import file_digest, spec_digest

__all__ = ["ResultStore", "batch_runs", "rows_digest"]

_STRING_COLUMNS = {"scenario", "controller", "status", "message"}
_INT_COLUMNS = {"run", "draw"}
_BOOL_COLUMNS = {"success"}


def batch_runs(spec, batch):
    """The runs of batch ``batch``: ``range(batch * spec.batch, ...)``, the last one shorter."""
    return range(batch * spec.batch, min(spec.runs, (batch + 1) * spec.batch))


#: The Parquet metadata keys of a batch file.
_META_SPEC, _META_BATCH, _META_ROWS = b"auvtrack.spec_digest", b"auvtrack.batch", b"auvtrack.rows_sha256"


def _plain(v):
    # a value as JSON writes it the same way every time: floats by repr, NaN and inf by name
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    return v


def rows_digest(table):
    """SHA-256 (hex) of a ``pyarrow.Table``'s column names, types and values, in order."""
    h = hashlib.sha256()
    for name, column in zip(table.column_names, table.columns, strict=True):
        h.update(json.dumps([name, str(column.type), [_plain(v) for v in column.to_pylist()]]).encode())
    return h.hexdigest()


class ResultStore:
    """The results folder of one campaign.

    Parameters
    ----------
    out : str or Path
    spec : CampaignSpec

    Raises
    ------
    ValueError
        If ``out`` is not a folder, holds another campaign's results (a different spec), or
        holds anything auvtrack did not write (not a campaign's folder).
    """

    def __init__(self, out, spec):
        self.out, self.spec = Path(out), spec
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out}: exists and is not a folder")
        self.digest = spec_digest(spec.to_toml())
        self.damaged = []                  # (batch, why) of the files found damaged by done()
        #: ``{batch: SHA-256}`` of the batch files verified whole (:meth:`done`) or written here.
        self.batch_files = {}
        held = self.out / "spec.toml"
        if held.exists():
            try:
                other = parse_spec(held.read_text())
            except (ValueError, OSError, UnicodeDecodeError) as exc:
                raise ValueError(f"{held}: not a campaign spec ({exc}); give another --out (an empty or new "
                                 "folder), or move that file away") from None
            if other != spec:
                raise ValueError(f"{self.out} holds the results of another campaign ({held} differs from this "
                                 "spec); use another --out, or remove that folder to start again")
        #: The folder (:class:`~auvtrack.experiments.folders.OutputFolder`): ``folder / name`` records what is written.
        self.folder = OutputFolder(self.out, "campaign", what="a campaign's results folder", adopt=held.exists())
        self.runs_dir = self.folder / "runs"
        self.series_dir = self.folder / "series"
        self.damaged_dir = self.folder / "damaged"
        self.runs_dir.mkdir(exist_ok=True)
        self.series_dir.mkdir(exist_ok=True)
        if not held.exists():
            write_atomic(self.folder / "spec.toml", spec.to_toml())

    @property
    def n_batches(self):
        """Number of batches the campaign's runs fill (the last one may be partial)."""
        return -(-self.spec.runs // self.spec.batch)

    def path(self, batch):
        """Path of batch ``batch``'s Parquet file in ``runs/``."""
        return self.runs_dir / f"batch_{batch:06d}.parquet"

    def _batch_files(self):
        """``{batch: path}`` of the batch files in ``runs/`` that belong to this campaign's range."""
        found = {}
        for path in self.runs_dir.glob("batch_*.parquet"):
            stem = path.stem[len("batch_"):]
            if stem.isdigit() and len(stem) == 6 and int(stem) < self.n_batches:
                found[int(stem)] = path
        return found

    def verify(self, batch):
        """Why batch ``batch``'s file is not this campaign's whole batch (None: it is).

        The whole file is read; its spec digest, batch number, runs and the SHA-256 of its rows
        must match. Raises ``ValueError`` if the file is a batch of another campaign. The
        SHA-256 of the bytes verified is kept in :attr:`batch_files`.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.path(batch)
        self.batch_files.pop(batch, None)
        try:
            data = path.read_bytes()
            table = pq.read_table(pa.BufferReader(data))
        except Exception as exc:  # noqa: BLE001 - any unreadable file is damaged
            return f"unreadable ({type(exc).__name__}: {exc})"
        meta = table.schema.metadata or {}
        if meta.get(_META_SPEC) is not None and meta[_META_SPEC] != self.digest.encode() \
                and meta.get(_META_ROWS) is not None and rows_digest(table.replace_schema_metadata()) \
                == meta[_META_ROWS].decode(errors="replace"):
            raise ValueError(f"{path} is a batch of another campaign (spec digest {meta[_META_SPEC].decode()}, this "
                             f"one's is {self.digest}); move it out of {self.out}, or give another --out")
        if meta.get(_META_SPEC) != self.digest.encode() or meta.get(_META_BATCH) != str(batch).encode():
            return "its metadata does not name this campaign's batch"
        if rows_digest(table.replace_schema_metadata()) != meta.get(_META_ROWS, b"").decode(errors="replace"):
            return "its rows do not match their checksum"
        if "run" not in table.column_names or sorted(table.column("run").to_pylist()) != \
                list(batch_runs(self.spec, batch)):
            return "it does not hold the batch's runs"
        self.batch_files[batch] = hashlib.sha256(data).hexdigest()
        return None

    def done(self):
        """Batches written whole and verified (:meth:`verify`). A damaged file is moved to
        ``damaged/`` (kept, never read again) and its batch is to do; each is listed in
        :attr:`damaged` as ``(batch, why)``.
        """
        done = set()
        for batch, path in sorted(self._batch_files().items()):
            why = self.verify(batch)
            if why is None:
                done.add(batch)
            else:
                self.damaged_dir.mkdir(exist_ok=True)
                os.replace(path, self.damaged_dir / path.name)
                self.damaged.append((batch, why))
        return done

    def schema(self):
        """The Parquet schema of a row: the same for every batch."""
        import pyarrow as pa

        fields = []
        for name in ROW_KEYS:
            fields.append((name, pa.int64() if name in _INT_COLUMNS else pa.string() if name in _STRING_COLUMNS
                           else pa.bool_() if name in _BOOL_COLUMNS else pa.float64()))
        for f in self.spec.factors:
            fields.append((f.name, pa.int64() if f.name in _INTEGER else pa.string() if f.name in _TEXT
                           else pa.float64()))
        return pa.schema(fields)

    def write(self, batch, rows):
        """Write one batch's rows (all its runs) as one Parquet file, atomically."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        expected = list(batch_runs(self.spec, batch))
        if sorted(r["run"] for r in rows) != expected:
            raise ValueError(f"batch {batch}: rows for runs {sorted(r['run'] for r in rows)}, expected {expected}")
        schema = self.schema()
        metric_names = sorted({k for r in rows for k in r} - set(schema.names))
        for name in metric_names:
            schema = schema.append(pa.field(name, pa.float64()))
        columns = {}
        for field in schema:
            values = [r.get(field.name) for r in rows]
            if pa.types.is_floating(field.type):
                values = [None if v is None else float(v) for v in values]
            columns[field.name] = pa.array(values, type=field.type)
        table = pa.table(columns, schema=schema)
        table = table.replace_schema_metadata({_META_SPEC: self.digest.encode(), _META_BATCH: str(batch).encode(),
                                               _META_ROWS: rows_digest(table).encode()})
        path = self.path(batch)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")      # hidden: Parquet readers of runs/ skip it
        pq.write_table(table, tmp)
        with open(tmp, "rb+") as f:                 # on disk before the rename makes it count
            os.fsync(f.fileno())
        self.batch_files[batch] = file_digest(tmp)
        os.replace(tmp, path)

    def table(self, batches=None):
        """Every written row as a pandas DataFrame, sorted by run (metric columns missing from a
        batch whose runs all failed are NaN).

        Parameters
        ----------
        batches : set of int, optional
            The batches written whole, when the caller knows them; default :meth:`done`.
        """
        import pandas as pd
        import pyarrow.parquet as pq

        frames = [pq.read_table(self.path(b)).to_pandas() for b in sorted(self.done() if batches is None else batches)]
        if not frames:
            return pd.DataFrame(columns=self.schema().names)
        df = pd.concat(frames, ignore_index=True)
        for name in METRIC_COLUMNS:
            if name not in df:
                df[name] = np.nan
        return df.sort_values("run", kind="stable").reset_index(drop=True)

    def series_path(self, run):
        """Path of run ``run``'s time-series file in ``series/``."""
        return self.series_dir / f"run_{run:06d}.npz"

    def write_series(self, run, record):
        """Save one run's time series as ``series/run_NNNNNN.npz`` (t, and each logged signal);
        return its path and SHA-256 (hex), which :meth:`write_manifest` records.
        """
        path = self.series_path(run)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, t=record.t, **record.signals)
        digest = file_digest(tmp)
        os.replace(tmp, path)
        return path, digest

    def manifest(self):
        """``campaign.json`` as a dict, if it is this campaign's (else an empty dict)."""
        try:
            data = json.loads((self.out / "campaign.json").read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) and data.get("spec_digest") == self.digest else {}

    def series_kept(self):
        """``{run: SHA-256}`` of the series files recorded in ``campaign.json`` whose contents
        still match.
        """
        recorded = self.manifest().get("series", {})
        kept = {}
        if isinstance(recorded, dict):
            for run, digest in recorded.items():
                path = self.series_path(int(run)) if str(run).isdigit() else None
                if path is not None and path.is_file() and file_digest(path) == digest:
                    kept[int(run)] = digest
        return kept

    def write_manifest(self, version, batches_done, series=None, **extra):
        """``campaign.json``: the package version, the spec's digest, the batches, the SHA-256
        of each batch file verified or written (:attr:`batch_files`), the series kept (``{run:
        SHA-256}``) and ``extra`` (what
        :func:`~auvtrack.experiments.campaign.finished` reads besides: the spec's
        sources, the series wanted, the runs ``ok``; how the runs were flown).
        """
        data = {"auvtrack_version": version, "spec_digest": self.digest, "runs": self.spec.runs,
                "batches": self.n_batches, "batches_done": batches_done,
                "batch_sha256": {str(b): d for b, d in sorted(self.batch_files.items())},
                "series": {str(r): d for r, d in sorted((series or {}).items())}, **extra}
        write_atomic(self.folder / "campaign.json", json.dumps(data, indent=2) + "\n")
