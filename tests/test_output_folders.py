"""The output folders' one rule (auvtrack.experiments.folders), through every command that writes
a folder: someone else's files are refused by name and left byte for byte as they were, before
anything runs; a folder the command wrote is written again; a write that fails leaves the old
file. And the tuner's study: a ``study.db`` that is no study, and a study continued with another
spec, are refused with what to do."""

import json
import sqlite3

import pytest

from auvtrack.apps.cli import main
from auvtrack.apps.reproduce import reproduce
from auvtrack.experiments.benchmark.tuning import open_study, parse_tune_spec, spec_digest, tune
from auvtrack.experiments.folders import MANIFEST, OutputFolder, replacing, write_atomic

TINY_SPEC = """
name = "tiny"
scenarios = ["line"]
draws = 2
validation_draws = 2
duration = 12.0
[cost]
after_s = 5.0
[factors]
"model.mass" = {dist = "uniform", low = 0.8, high = 1.2}
"""


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _theirs(tmp_path, *names):
    """A folder of someone else's files, named as the command's own would be."""
    out = tmp_path / "theirs"
    out.mkdir()
    for name in names:
        (out / name).write_bytes(f"my own {name}\n".encode())
    return out, _files(out)


# -- the rule itself --------------------------------------------------------------------------

def test_new_empty_and_its_own_folders_are_written_and_a_foreign_entry_is_refused_by_name(tmp_path):
    folder = OutputFolder(tmp_path / "new" / "deep", "demo")                     # created, parents too
    write_atomic(folder / "a.txt", "one")
    (folder / "runs").mkdir()
    OutputFolder(tmp_path / "new" / "deep", "demo")                              # its own: written again
    assert json.loads((tmp_path / "new" / "deep" / MANIFEST).read_text())["entries"] == {"a.txt": "demo",
                                                                                       "runs": "demo"}
    (tmp_path / "new" / "deep" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"deep is not empty and is not an auvtrack output folder: it holds "
                                         r"notes\.txt, which no auvtrack command wrote there"):
        OutputFolder(tmp_path / "new" / "deep", "demo")
    # a folder that holds another command's output folder (results/benchmark in results/) is auvtrack's
    OutputFolder(tmp_path / "results" / "benchmark", "benchmark")
    OutputFolder(tmp_path / "results", "reproduce")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        OutputFolder(tmp_path / "file", "demo")


def test_a_folder_written_before_manifests_is_refused_unless_the_command_knows_it(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "summary.md").write_text("an earlier auvtrack's")
    with pytest.raises(ValueError, match="summary.md"):
        OutputFolder(tmp_path / "old", "campaign")
    OutputFolder(tmp_path / "old", "campaign", adopt=True)          # a campaign knows its own spec.toml
    OutputFolder(tmp_path / "old", "campaign")
    (tmp_path / "old" / "stray.txt").write_text("x")
    with pytest.raises(ValueError, match="stray.txt"):               # a manifest now: nothing more is adopted
        OutputFolder(tmp_path / "old", "campaign", adopt=True)


def test_a_write_that_fails_halfway_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "track.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError, match="disk full"), replacing(path) as tmp:
        tmp.write_text("half of the new")
        raise RuntimeError("disk full")
    assert path.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["track.csv"]


# -- every command that writes a folder --------------------------------------------------------

def _spec_file(tmp_path, text=TINY_SPEC):
    path = tmp_path / "tune.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("command, names", [
    (lambda tmp_path, out: ["tune", str(_spec_file(tmp_path)), "--controller", "pid", "--trials", "1", "--out", out],
     ("best.toml", "study.db")),
    (lambda tmp_path, out: ["tune-defaults", "--out", out, "--vehicle", "odin", "--controller", "pid",
                            "--trials", "1"], ("odin",)),
    (lambda tmp_path, out: ["benchmark", "--out", out, "--runs", "1", "--scenario", "line", "--controller", "pid"],
     ("leaderboard.md", "results.json", "results.csv")),
    (lambda tmp_path, out: ["simulate", "--duration", "1", "--out", out], ("open_loop.csv",)),
], ids=["tune", "tune-defaults", "benchmark", "simulate"])
def test_a_command_refuses_a_folder_of_someone_else_s_files_before_it_runs(tmp_path, capsys, command, names):
    out, before = _theirs(tmp_path, *names)
    assert main(command(tmp_path, str(out))) == 2
    err = capsys.readouterr().err
    assert f"--out {out} is not empty" in err and names[0] in err and "give an empty or new folder" in err, err
    assert "Traceback" not in err
    assert _files(out) == before                              # nothing read, overwritten or added
    assert not (out / MANIFEST).exists()


def test_reproduce_refuses_someone_else_s_metrics_before_the_first_run(tmp_path):
    out, before = _theirs(tmp_path, "metrics.json", "claims.md")
    with pytest.raises(ValueError, match=r"holds claims\.md, metrics\.json, which no auvtrack command wrote"):
        reproduce(out=out, extras=False, workers=1)
    assert _files(out) == before


def test_track_refuses_someone_else_s_csv_and_writes_its_own_folder_again(tmp_path, capsys):
    from test_mission_track import write_tlog

    write_tlog(tmp_path / "f.tlog", [(0.0, 0.0, 1.0), (1.0, 0.5, 1.5)], reached=[])
    out, before = _theirs(tmp_path, "track.csv")
    assert main(["track", str(tmp_path / "f.tlog"), "--out", str(out)]) == 2
    assert "track.csv" in capsys.readouterr().err and _files(out) == before
    mine = tmp_path / "mine"
    for _ in range(2):                                          # the second time: its own folder
        assert main(["track", str(tmp_path / "f.tlog"), "--out", str(mine)]) == 0
    assert sorted(p.name for p in mine.iterdir()) == [MANIFEST, "track.csv", "track.png"]


# -- the tuner's study --------------------------------------------------------------------------

def _owned_study_db(tmp_path, data):
    out = tmp_path / "study"
    (OutputFolder(out, "tune") / "study.db").write_bytes(data)      # a folder of auvtrack tune's, its db damaged
    return out


@pytest.mark.parametrize("data, match", [
    (b"not a database at all, but a text someone saved here\n", r"is not an SQLite database .* so not a study"),
    (b"SQLite format 3\x00" + b"\xff" * 200, r"is a damaged or foreign database, not a study auvtrack tune can"),
], ids=["not-sqlite", "damaged-sqlite"])
def test_a_study_db_that_is_no_study_is_refused_with_what_to_do(tmp_path, capsys, data, match):
    out = _owned_study_db(tmp_path, data)
    argv = ["tune", str(_spec_file(tmp_path)), "--controller", "pid", "--trials", "1", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "sqlalchemy" not in err.split("(")[0]
    assert "move it away (or delete it to start the study again), or give another --out" in err
    with pytest.raises(ValueError, match=match):
        open_study(parse_tune_spec(TINY_SPEC), "pid", out)
    assert (out / "study.db").read_bytes() == data


def test_a_study_records_its_spec_s_digest_and_refuses_another_spec_of_the_same_name(tmp_path, capsys):
    spec = parse_tune_spec(TINY_SPEC)
    study, done = open_study(spec, "pid", tmp_path / "s")
    assert done == 0 and study.user_attrs["spec_digest"] == spec_digest(spec)
    other = parse_tune_spec(TINY_SPEC.replace("draws = 2\n", "draws = 3\nseed = 7\n", 1))   # same name, other draws
    assert other.name == spec.name and spec_digest(other) != spec_digest(spec)
    with pytest.raises(ValueError, match=rf"holds the study 'tiny:pid' made by another spec \(digest "
                                         rf"{spec_digest(spec)}; this spec's is {spec_digest(other)}\)"):
        tune(other, "pid", 2, tmp_path / "s", workers=1, progress=False)
    argv = ["tune", str(_spec_file(tmp_path, TINY_SPEC.replace("draws = 2\n", "draws = 3\nseed = 7\n", 1))),
            "--controller", "pid", "--trials", "2", "--out", str(tmp_path / "s")]
    assert main(argv) == 2
    assert "made by another spec" in capsys.readouterr().err
    assert open_study(spec, "pid", tmp_path / "s")[1] == 0      # its own spec continues it


def test_a_study_from_before_digests_is_judged_by_the_spec_it_recorded(tmp_path):
    spec = parse_tune_spec(TINY_SPEC)
    study, _ = open_study(spec, "pid", tmp_path / "s")
    db = sqlite3.connect(tmp_path / "s" / "study.db")          # as an earlier auvtrack left it: the spec, no digest
    with db:
        db.execute("DELETE FROM study_user_attributes WHERE key = 'spec_digest'")
    db.close()
    assert open_study(spec, "pid", tmp_path / "s")[0].user_attrs["spec_digest"] == spec_digest(spec)
    other = parse_tune_spec(TINY_SPEC.replace("draws = 2\n", "draws = 4\n", 1))
    with pytest.raises(ValueError, match="made by another spec"):
        open_study(other, "pid", tmp_path / "s")
