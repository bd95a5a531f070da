"""The command line: bad arguments are refused with a message, errors become exit codes."""

import json

import pytest

from auvtrack.apps.cli import main


@pytest.mark.parametrize("argv, match", [
    (["reproduce", "--workers", "0"], "argument --workers: must be a whole number in 1..64"),
    (["bench", "--repeats", "-1"], "argument --repeats: must be a whole number in 1..1000"),
    (["serve", "--dt", "0"], "argument --dt: must be a finite number >= 1e-05 and <= 1 s"),
    (["serve", "--eta0", "1,2,3"], "6 comma-separated finite numbers"),
    (["serve", "--eta0", "0,0,0,0,0,nan"], "6 comma-separated finite numbers"),
    (["sitl", "--scenario", "circle"], "invalid choice"),
    # issue 11, defect 12: every realtime option and every size checked at parse time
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
