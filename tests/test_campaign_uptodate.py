"""A finished campaign run again, as ``make`` runs a target that is up to date: ``auvtrack
campaign`` knows it from the folder's record (campaign.json and its files' SHA-256) before it
imports anything that flies one, in a fresh process as a user types it; and everything that
made a resume fly or refuse before (a damaged, missing or foreign batch, a stranger's file,
another spec, another best.toml, another version) still does."""

import json
import shutil
import struct
import subprocess
import sys

import pandas as pd
import pytest

from auvtrack.apps.cli import main
from auvtrack.experiments.campaign import parse_spec
from auvtrack.experiments.campaign import run as run_campaign
from auvtrack.experiments.campaign.uptodate import finished, package_version

#: Six 5 s runs in two batches of three, the PID at a point read from best.toml (relative to the
#: working folder, as a user writes it), run 0's series kept.
SPEC = """\
name = "uptodate"
runs = 6
seed = 3
duration = 5.0
batch = 3
method = "fused"
keep_worst = 0
keep_runs = [0]
controllers = ["anitsmc", "pid"]

[tuned]
pid = "best.toml"

[factors]
"model.mass" = { dist = "uniform", low = 0.8, high = 1.2 }
"""
BEST = 'controller = "pid"\n[point]\nbandwidth = 1.3\n'
#: The same campaign as a Python object (its point in place of the path).
TINY = parse_spec(SPEC.replace('pid = "best.toml"', "pid = { bandwidth = 1.3 }"))

#: What flies a campaign, or starts its cluster: none of it is imported by a no-op resume.
HEAVY = ("control", "numba", "scipy", "matplotlib", "pandas", "pyarrow", "dask", "distributed", "multiprocessing",
         "concurrent.futures.process", "auvtrack.experiments.campaign.execution", "auvtrack.blocks", "auvtrack.sim")

_CHILD = """
import json, sys
from auvtrack.apps.cli import main
status = main(sys.argv[1:])
print(json.dumps([status, sorted(m for m in HEAVY if m in sys.modules)]))
""".replace("HEAVY", repr(HEAVY))


@pytest.fixture(scope="module")
def finished_folder(tmp_path_factory):
    """A folder with the spec, its best.toml and the campaign's results (``out``), flown and
    reported by the command."""
    root = tmp_path_factory.mktemp("finished")
    (root / "spec.toml").write_text(SPEC)
    (root / "best.toml").write_text(BEST)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        assert main(["campaign", "spec.toml", "--out", "out", "--workers", "1"]) == 0
    return root


@pytest.fixture
def here(finished_folder, tmp_path, monkeypatch):
    """A copy of the finished folder, the working folder of the test."""
    shutil.copytree(finished_folder, tmp_path, dirs_exist_ok=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _files(folder):
    return {p.relative_to(folder).as_posix(): (p.stat().st_mtime_ns, p.read_bytes())
            for p in folder.rglob("*") if p.is_file()}


def _command(here, capsys):
    status = main(["campaign", "spec.toml", "--out", "out", "--workers", "1"])
    printed = capsys.readouterr()
    return status, printed.out + printed.err


def test_the_command_run_again_imports_nothing_that_flies_and_writes_nothing(here):
    before = _files(here / "out")
    proc = subprocess.run([sys.executable, "-c", _CHILD, "campaign", "spec.toml", "--out", "out", "--workers", "2"],
                          cwd=here, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    status, imported = json.loads(proc.stdout.splitlines()[-1])
    assert status == 0 and imported == [], imported           # no cluster, no pool, no case built or compiled
    assert "6 runs (6 ok), every one there already" in proc.stdout and "summary.md" in proc.stdout
    assert _files(here / "out") == before                      # nothing written, as make


def _flip_a_value(path):
    """Flip the lowest mantissa bit of run 1's thrust variation wherever the batch file holds it:
    the file still reads, one value off in its last bit."""
    value = float(pd.read_parquet(path)["thrust_tv_per_s"].iloc[1])
    data, packed = bytearray(path.read_bytes()), struct.pack("<d", value)
    at = data.find(packed)
    assert at >= 0
    while at >= 0:
        data[at] ^= 0x01
        at = data.find(packed, at + 1)
    path.write_bytes(bytes(data))


def _other_campaigns_batch(here):
    other = run_campaign(dict(TINY.as_dict(), seed=4), here / "other", workers=1, progress=False,
                         keep_series=False, log=lambda s: None)
    assert len(other) == TINY.runs
    shutil.copy(here / "other" / "runs" / "batch_000000.parquet", here / "out" / "runs" / "batch_000000.parquet")


def _set_version(here, version):
    path = here / "out" / "campaign.json"
    path.write_text(json.dumps(dict(json.loads(path.read_text()), auvtrack_version=version)))


#: Each way a finished folder stops being known finished; what the command does then (the
#: resume it did before this check existed).
DAMAGES = {
    "a bit of a batch flipped": (lambda h: _flip_a_value(h / "out" / "runs" / "batch_000000.parquet"),
                                 0, "batch 0's file was damaged (its rows do not match their checksum)"),
    "a batch missing": (lambda h: (h / "out" / "runs" / "batch_000001.parquet").unlink(), 0, "3 flown now"),
    "another campaign's batch": (_other_campaigns_batch, 2, "is a batch of another campaign"),
    "a stranger's file": (lambda h: (h / "out" / "notes.txt").write_text("mine"), 2, "notes.txt, which no auvtrack"),
    "a series file replaced": (lambda h: (h / "out" / "series" / "run_000000.npz").write_bytes(b"not a series"),
                               0, "0 flown now"),
    "another best.toml": (lambda h: (h / "best.toml").write_text(BEST.replace("1.3", "1.4")),
                          2, "holds the results of another campaign"),
    "another spec in the file": (lambda h: (h / "spec.toml").write_text(SPEC.replace("seed = 3", "seed = 5")),
                                 2, "holds the results of another campaign"),
    "another version's record": (lambda h: _set_version(h, "0.0.1"), 0, "every one there already"),
    "a record from before its files' digests": (
        lambda h: (h / "out" / "campaign.json").write_text(json.dumps(
            {k: v for k, v in json.loads((h / "out" / "campaign.json").read_text()).items()
             if k not in ("batch_sha256", "spec_sources", "series_wanted", "runs_ok")})),
        0, "every one there already"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_whatever_is_not_as_recorded_is_not_known_finished(here, damage):
    assert finished("spec.toml", "out") is not None
    DAMAGES[damage][0](here)
    assert finished("spec.toml", "out") is None


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_the_command_resumes_in_full_whatever_is_not_as_recorded(finished_folder, here, capsys, damage):
    make, status, said = DAMAGES[damage]
    make(here)
    got, printed = _command(here, capsys)
    assert got == status and said in printed, printed[-2000:]
    assert "Traceback" not in printed
    if status == 0:            # resumed in full: the same runs bit for bit, and known finished from the record again
        pd.testing.assert_frame_equal(_rows(here / "out"), _rows(finished_folder / "out"), check_exact=True)
        assert finished("spec.toml", "out") is not None
        assert json.loads((here / "out" / "campaign.json").read_text())["auvtrack_version"] == package_version()
    if damage == "a bit of a batch flipped":               # set aside, never read again
        assert (here / "out" / "damaged" / "batch_000000.parquet").is_file()


def _rows(out):
    return pd.read_parquet(out / "runs").drop(columns="wall_s").sort_values("run").reset_index(drop=True)


def test_another_text_of_the_same_spec_is_checked_in_full_once_then_known(here, capsys):
    (here / "spec.toml").write_text("# the same campaign, commented\n" + SPEC)
    assert finished("spec.toml", "out") is None
    status, printed = _command(here, capsys)
    assert status == 0 and "every one there already" in printed
    record = json.loads((here / "out" / "campaign.json").read_text())
    assert record["runs_flown"] == 6 and len(record["spec_sources"]) == 3      # how the runs flew, kept
    assert finished("spec.toml", "out") is not None
    (here / "spec.toml").write_text(SPEC)
    assert finished("spec.toml", "out") is not None                          # the first text still known


def test_a_campaign_run_from_python_is_known_by_its_own_spec_toml(tmp_path):
    out = tmp_path / "out"
    run_campaign(TINY, out, workers=1, progress=False, log=lambda s: None)
    done = finished(out / "spec.toml", out)
    assert done is not None and (done.runs, done.ok) == (TINY.runs, TINY.runs)
    # without its series kept, the command would still fly them: not finished for it
    bare = tmp_path / "bare"
    run_campaign(TINY, bare, workers=1, progress=False, keep_series=False, log=lambda s: None)
    assert finished(bare / "spec.toml", bare) is None


def test_a_resume_without_series_leaves_the_record_as_it_was(tmp_path):
    out = tmp_path / "out"
    run_campaign(TINY, out, workers=1, progress=False, keep_series=False, log=lambda s: None)
    before = _files(out)
    again = run_campaign(TINY, out, workers=1, progress=False, keep_series=False, log=lambda s: None)
    assert again.attrs["runs_flown"] == 0 and _files(out) == before
