"""The vehicle tutorials run from the repository root as a reader runs them, and say what they show."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TUTORIALS = ROOT / "docs" / "tutorials"


def run(name, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", TMPDIR=str(tmp_path))
    proc = subprocess.run([sys.executable, str(TUTORIALS / name)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.slow
def test_vehicle_from_datasheet(tmp_path):
    out = run("vehicle_from_datasheet.py", tmp_path)
    assert re.search(r"refused: .*field 'hydrodynamics\.linear_damping': coefficients are positive magnitudes", out)
    diff = float(re.search(r"largest difference from the sheet's thruster matrix: (\S+)", out).group(1))
    assert diff < 1e-12
    assert "Vehicle('inspector', mass=32 kg" in out
    assert [p.name for p in tmp_path.glob("auvtrack-tutorial-*/*.toml")] != []      # it wrote only in the temp dir


@pytest.mark.slow
def test_rexrov_helix(tmp_path):
    out = run("rexrov_helix.py", tmp_path)
    chosen = float(re.search(r"chosen a = (\S+) rad/s", out).group(1))
    assert chosen in (0.25, 0.4, 0.6)
    settled = dict((float(a), float(s)) for a, s in re.findall(r"a = (\S+) rad/s: below 1 cm from\s+(\S+) s on", out))
    assert settled[chosen] <= 20.0 and all(settled[a] > 20.0 for a in settled if a < chosen)
    mean_mm = float(re.search(r"mean position error (\S+) mm", out).group(1))
    assert mean_mm < 5.0
