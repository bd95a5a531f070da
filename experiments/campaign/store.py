"""A campaign's results folder: the spec, the package version, and one Parquet file per batch of
runs, each written whole (a temporary file renamed) so that an interrupted campaign leaves only
complete batches, which a rerun with the same spec skips.

Layout of ``out``::

    spec.toml              the campaign, as given
    campaign.json          package version, spec digest, batches
    runs/batch_000012.parquet    runs 12*batch .. 13*batch - 1, one row each
    series/run_000123.npz  time series of the runs kept (worst and chosen)
"""

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .cases import ROW_KEYS
from .factors import _INTEGER, _TEXT
from .spec import METRIC_COLUMNS, parse_spec

__all__ = ["ResultStore", "batch_runs"]

_STRING_COLUMNS = {"scenario", "controller", "status", "message"}
_INT_COLUMNS = {"run", "draw"}
_BOOL_COLUMNS = {"success"}


def batch_runs(spec, batch):
    """The runs of batch ``batch``: ``range(batch * spec.batch, ...)``, the last one shorter."""
    return range(batch * spec.batch, min(spec.runs, (batch + 1) * spec.batch))


def _digest(spec):
    return hashlib.sha256(spec.to_toml().encode()).hexdigest()[:16]


class ResultStore:
    """The results folder of one campaign.

    Parameters
    ----------
    out : str or Path
    spec : CampaignSpec

    Raises
    ------
    ValueError
        If ``out`` holds another campaign's results (a different spec), or is not a folder.
    """

    def __init__(self, out, spec):
        self.out, self.spec = Path(out), spec
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out}: exists and is not a folder")
        self.runs_dir = self.out / "runs"
        self.series_dir = self.out / "series"
        held = self.out / "spec.toml"
        if held.exists():
            try:
                other = parse_spec(held.read_text())
            except ValueError as exc:
                raise ValueError(f"{held}: not a campaign spec ({exc}); use another --out or remove it") from None
            if other != spec:
                raise ValueError(f"{self.out} holds the results of another campaign ({held} differs from this "
                                 "spec); use another --out, or remove that folder to start again")
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.series_dir.mkdir(exist_ok=True)
        if not held.exists():
            self._write_text(held, spec.to_toml())

    @property
    def n_batches(self):
        return -(-self.spec.runs // self.spec.batch)

    def path(self, batch):
        return self.runs_dir / f"batch_{batch:06d}.parquet"

    def done(self):
        """Batches already written whole (a file that is not a valid batch is removed)."""
        import pyarrow.parquet as pq

        done = set()
        for batch in range(self.n_batches):
            path = self.path(batch)
            if not path.exists():
                continue
            try:
                runs = pq.read_table(path, columns=["run"]).column("run").to_pylist()
            except Exception:  # noqa: BLE001 - any unreadable file is redone
                runs = None
            if runs is not None and sorted(runs) == list(batch_runs(self.spec, batch)):
                done.add(batch)
            else:
                path.unlink()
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
        path = self.path(batch)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        pq.write_table(table, tmp)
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

    def write_series(self, run, record):
        """Save one run's time series as ``series/run_NNNNNN.npz`` (t, and each logged signal)."""
        path = self.series_dir / f"run_{run:06d}.npz"
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, t=record.t, **record.signals)
        os.replace(tmp, path)
        return path

    def write_manifest(self, version, batches_done, **extra):
        """``campaign.json``: the package version, the spec's digest, the batches and ``extra``."""
        data = {"auvtrack_version": version, "spec_digest": _digest(self.spec), "runs": self.spec.runs,
                "batches": self.n_batches, "batches_done": batches_done, **extra}
        self._write_text(self.out / "campaign.json", json.dumps(data, indent=2) + "\n")

    @staticmethod
    def _write_text(path, text):
        tmp = path.with_suffix(path.suffix + f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
