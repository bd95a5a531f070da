"""The command line: bad arguments are refused with a message, errors become exit codes."""

import json

import pytest

from auvtrack.apps.cli import main


@pytest.mark.parametrize("argv, match", [
    (["reproduce", "--workers", "0"], "must be a whole number >= 1"),
    (["bench", "--repeats", "-1"], "must be a whole number >= 1"),
    (["serve", "--dt", "0"], "must be a number > 0"),
    (["serve", "--eta0", "1,2,3"], "6 comma-separated numbers"),
    (["sitl", "--scenario", "circle"], "invalid choice"),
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
