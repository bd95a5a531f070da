"""The command line: bad arguments are refused with a message, errors become exit codes."""

import json

import pytest

from auvtrack.apps.cli import main
from auvtrack.testing import free_udp_port


@pytest.mark.parametrize("argv, match", [
    (["reproduce", "--workers", "0"], "argument --workers: must be a whole number in 1..64"),
    (["bench", "--repeats", "-1"], "argument --repeats: must be a whole number in 1..1000"),
    (["serve", "--dt", "0"], "argument --dt: must be a finite number >= 1e-05 and <= 1 s"),
    (["serve", "--eta0", "1,2,3"], "6 comma-separated finite numbers"),
    (["serve", "--eta0", "0,0,0,0,0,nan"], "6 comma-separated finite numbers"),
    (["sitl", "--scenario", "circle"], "invalid choice"),
    # every realtime option and every size checked at parse time
    *[(["serve", "--command-timeout", v], "argument --command-timeout: must be a finite number > 0 and <= 60 s")
      for v in ("0", "-1", "nan", "inf")],
    *[(["serve", "--publish-rate", v], "argument --publish-rate: must be a finite number > 0 and <= 1000 Hz")
      for v in ("0", "-5", "nan")],
    *[(["serve", "--port", v], "argument --port: must be a whole number in 0..65535") for v in ("-1", "70000")],
    *[(["serve", "--dt", v], "argument --dt: must be a finite number >= 1e-05 and <= 1 s")
      for v in ("inf", "1e6", "1e-300", "x")],
    (["serve", "--session-timeout", "0"], "argument --session-timeout"),
    *[(["sitl", "--address", v], "the port must be in 1..65535")
      for v in ("udpout:127.0.0.1:99999", "udpout:127.0.0.1:0")],
    *[(["sitl", "--duration", v], "argument --duration: must be a finite number > 0 and <= 10000 s")
      for v in ("inf", "1e12", "-1")],
])
def test_bad_arguments_are_refused(argv, match, capsys):
    with pytest.raises(SystemExit) as exc:   # argparse's own exit, outside the library
        main(argv)
    assert exc.value.code == 2
    assert match in capsys.readouterr().err


def test_library_errors_become_exit_code_2(tmp_path, capsys):
    assert main(["simulate", "--vehicle", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert "no such vehicle file" in capsys.readouterr().err


def test_simulate_writes_its_results(tmp_path):
    assert main(["simulate", "--duration", "2", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "open_loop.json").read_text())
    assert result["vehicle"] == "odin" and len(result["final_eta"]) == 6
    assert (tmp_path / "open_loop.png").stat().st_size > 10_000
    assert (tmp_path / "open_loop.csv").read_text().startswith("t,eta[0]")


def test_a_lost_link_is_one_line_and_an_incomplete_record(tmp_path, capsys):
    # nothing listens there: exit 1, one line naming the address, and the record marked incomplete
    address = f"udpout:127.0.0.1:{free_udp_port()}"
    assert main(["sitl", "--address", address, "--duration", "1", "--out", str(tmp_path)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("auvtrack sitl: link lost")]
    assert len(err) == 1 and address.replace("udpout", "udp") in err[0] and "no vehicle time yet" in err[0]
    (record,) = json.loads((tmp_path / "sitl.json").read_text())
    assert record["complete"] is False and record["vehicle_time_s"] is None and "gone" in record["error"]


@pytest.mark.parametrize("setup, match", [
    (lambda out: (out / "sitl.json").write_text("{not json"), r"sitl.json is not a readable JSON file"),
    (lambda out: (out / "sitl.json").write_text('{"a": 1}'), r"sitl.json holds a JSON dict"),
    (lambda out: (out / "sitl.json").mkdir(), r"sitl.json is a folder"),
])
def test_sitl_outputs_are_checked_before_the_run(tmp_path, capsys, setup, match):
    setup(tmp_path)
    start = __import__("time").monotonic()
    assert main(["sitl", "--out", str(tmp_path), "--address", f"udpout:127.0.0.1:{free_udp_port()}"]) == 2
    assert __import__("time").monotonic() - start < 1.0          # refused before any link is tried
    assert __import__("re").search(match, capsys.readouterr().err)


def test_unwritable_outputs_are_refused_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["bench", "--json", str(blocker / "bench.json"), "--no-sitl"]) == 2
    assert "cannot write" in capsys.readouterr().err
    assert main(["sitl", "--out", str(blocker), "--address", f"udpout:127.0.0.1:{free_udp_port()}"]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    from auvtrack.apps.outputs import write_json
    path = tmp_path / "metrics.json"
    write_json(path, [1, 2])
    with pytest.raises(TypeError):
        write_json(path, [object()])                               # fails while serialising
    assert json.loads(path.read_text()) == [1, 2] and sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_sitl_with_a_signing_key(tmp_path):
    key = tmp_path / "key"
    key.write_text("correct horse battery staple\n")
    assert main(["sitl", "--scenario", "line", "--duration", "1", "--signing-key", str(key),
                 "--out", str(tmp_path)]) == 0
    (record,) = json.loads((tmp_path / "sitl.json").read_text())
    assert record["complete"] and record["link_steps"] == 101
    assert record["endpoint"]["rejected"] == 0 and record["endpoint"]["applied"] == 101


@pytest.mark.slow
def test_sitl_in_real_time_follows_the_vehicle_clock(tmp_path):
    # ODOMETRY at 50 Hz, the controller sampling at 100 Hz: paced by the vehicle's clock, 3 s of
    # controller time take 3 s of wall time (paced by the telemetry, they took 6)
    import time

    from auvtrack.apps.sitl import start_endpoint, stop_endpoint
    proc, address = start_endpoint("line", mode="realtime", extra_args=["--publish-rate", "50"])
    start = time.monotonic()
    try:
        assert main(["sitl", "--mode", "realtime", "--duration", "3", "--address", address,
                     "--out", str(tmp_path)]) == 0
    finally:
        stop_endpoint(proc)
    wall = time.monotonic() - start
    (record,) = json.loads((tmp_path / "sitl.json").read_text())
    assert record["complete"] and record["link_mode"] == "realtime" and record["link_steps"] == 301
    assert 2.9 < record["wall_s"] < 4.5 and wall < 15
    assert record["link_retransmissions"] == 0


def _subparsers():
    from auvtrack.apps.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.choices and hasattr(a, "_name_parser_map")]
    return parser, sub.choices


def test_every_option_of_every_command_is_documented_with_its_default():
    import argparse

    from auvtrack.apps.cli import _Formatter

    parser, commands = _subparsers()
    assert sorted(commands) == ["bench", "benchmark", "campaign", "reproduce", "serve", "simulate", "sitl", "track",
                                "tune", "tune-defaults", "warm"]
    undocumented = []
    for name, sub in commands.items():
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            text = _Formatter(f"auvtrack {name}")._expand_help(action) if action.help else ""
            # a flag's default is off; a positional argument without a default has none to show
            no_default = isinstance(action, argparse._StoreTrueAction) or (not action.option_strings
                                                                             and action.default is None)
            if not text or not (no_default or "default" in text):
                undocumented.append(f"{name} {'/'.join(action.option_strings) or action.dest}: {text!r}")
    assert not undocumented, undocumented


@pytest.mark.parametrize("argv, shown", [
    (["simulate", "--help"], ["(default: odin)", "(default: 20.0)", "(default: results)"]),
    (["reproduce", "--help"], ["(default: 2)"]),
    (["serve", "--help"], ["(default: lockstep)", "(default: 127.0.0.1)", "(default: none)", "tenth",
                           "(default: 14560)", "(default: 0,0,0,0,0,0)", "21.3069,-157.867,0"]),
    (["sitl", "--help"], ["(default: line)", "(default: anitsmc)"]),
])
def test_each_commands_help_is_plain_text_and_shows_the_defaults(argv, shown, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())           # argparse wraps lines
    for item in shown:
        assert item in text, item
    for markup in ("``", ":func:", ":mod:", ":data:"):
        assert markup not in text


def test_the_top_level_help_and_the_version(capsys):
    from importlib import metadata

    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "``" not in text and "thin wrapper" in text and all(c in text for c in ("simulate", "serve", "warm"))
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"auvtrack {metadata.version('auvtrack')}"


def test_the_command_lines_choices_are_the_librarys():
    from auvtrack.apps import cli
    from auvtrack.apps.tune_defaults import TRIALS
    from auvtrack.apps.warm import WARM_GROUPS
    from auvtrack.blocks import CONTROLLERS
    from auvtrack.experiments import SCENARIOS
    from auvtrack.experiments.benchmark.suite import DEFAULT_RUNS, SUITE
    from auvtrack.experiments.benchmark.tuning import TUNE_SPECS
    from auvtrack.experiments.campaign import EXECUTORS
    from auvtrack.hil.endpoint import MODES
    from auvtrack.hil.flat_earth import DEFAULT_ORIGIN
    from auvtrack.plant.disturbances import DISTURBANCES

    assert sorted(cli.SCENARIOS) == sorted(SCENARIOS) and sorted(cli.CONTROLLERS) == sorted(CONTROLLERS)
    assert tuple(cli.EXECUTORS) == tuple(EXECUTORS) and sorted(cli.DISTURBANCES) == sorted(DISTURBANCES)
    assert tuple(cli.WARM_GROUPS) == tuple(WARM_GROUPS) and tuple(cli.MODES) == tuple(MODES)
    assert tuple(cli.DEFAULT_ORIGIN) == tuple(DEFAULT_ORIGIN)
    assert tuple(cli.BENCHMARK_SUITE) == tuple(SUITE) and cli.BENCHMARK_RUNS == DEFAULT_RUNS
    assert sorted(cli.TUNE_VEHICLES) == sorted(TUNE_SPECS) and cli.TUNE_DEFAULTS_TRIALS == TRIALS
    from auvtrack.experiments.runs import LINK_PROTOCOLS
    from auvtrack.links.ardusub import COMMANDS
    assert tuple(cli.LINK_PROTOCOLS) == LINK_PROTOCOLS and tuple(cli.LINK_COMMANDS) == COMMANDS


# What the console script runs (`auvtrack = auvtrack.apps.cli:main`), then the modules it imported
_HELP_CHILD = r"""
import contextlib, io, json, sys
from auvtrack.apps.cli import main
out = io.StringIO()
for argv in [["--help"]] + [[name, "--help"] for name in sys.argv[1:]]:
    with contextlib.redirect_stdout(out):
        try:
            main(argv)
        except SystemExit as exc:
            assert exc.code == 0, (argv, exc.code)
heavy = ["control", "numba", "scipy", "matplotlib", "pymavlink", "dask", "numpy", "auvtrack.plant", "auvtrack.core"]
print(json.dumps([m for m in heavy if m in sys.modules]))
"""


def test_help_imports_none_of_the_heavy_layers():
    import subprocess
    import sys

    commands = ["simulate", "reproduce", "bench", "campaign", "serve", "sitl", "warm"]
    proc = subprocess.run([sys.executable, "-c", _HELP_CHILD, *commands], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout.splitlines()[-1]) == []


def test_an_unknown_vehicle_is_named_without_a_path(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--vehicle", "odn"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unknown vehicle 'odn': the shipped vehicles are bluerov2_heavy, odin" in err
    assert "/" not in err.splitlines()[-1]


def test_simulate_says_what_it_wrote_and_the_files_get_the_umask(tmp_path, capsys):
    import os

    old = os.umask(0o022)
    try:
        assert main(["simulate", "--duration", "0.5", "--out", str(tmp_path)]) == 0
    finally:
        os.umask(old)
    out = capsys.readouterr().out
    written = [tmp_path / name for name in ("open_loop.csv", "open_loop.png", "open_loop.json")]
    assert out.strip() == "auvtrack simulate: wrote " + ", ".join(map(str, written))
    for path in written:
        assert path.stat().st_mode & 0o777 == 0o644, path


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_writes_get_the_users_umask(tmp_path, umask):
    import os

    from auvtrack.apps.outputs import write_atomic
    path = tmp_path / "claims.md"
    old = os.umask(umask)
    try:
        write_atomic(path, "text")
        write_atomic(path, "again")                                # and over an existing file
    finally:
        os.umask(old)
    assert path.read_text() == "again" and path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["claims.md"]


@pytest.mark.parametrize("only, said", [
    (["pid=,"], "name at least one scenario"),
    (["pid=nope"], "unknown scenario 'nope'"),
])
def test_benchmark_only_refuses_an_empty_or_unknown_scenario_list(only, said, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["benchmark", "--out", str(tmp_path / "b"), *[f"--only={o}" for o in only]])
    assert exc.value.code == 2 and said in capsys.readouterr().err


def test_benchmark_only_refuses_a_controller_named_twice(tmp_path, capsys):
    assert main(["benchmark", "--out", str(tmp_path / "b"), "--only", "pid=line", "--only", "pid=helix"]) == 2
    assert "given twice" in capsys.readouterr().err
