"""The examples a user copies still run and still do what they say (short durations)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fig2_by_hand_converges():
    err = load("fig2_by_hand").main(duration=8.0)
    assert err[0] > 0.5 and err[-1] < 0.05


def test_controller_swap_anitsmc_beats_apism():
    t, res = load("controller_swap").main(duration=15.0)
    last = t >= 10
    rms = {k: np.sqrt(np.mean(v[last] ** 2)) for k, v in res.items()}
    assert rms["anitsmc"] < rms["apism"] < 0.05


def test_bluerov2_helix_tracks_within_limits():
    t, err, u = load("bluerov2_helix").main(duration=30.0, plot=False)
    assert err[-1] < 0.01
    assert np.abs(u).max() <= 30.4 + 1e-9


@pytest.mark.parametrize("duration", [6.0])
def test_first_order_demo_tracks(duration):
    t, e = load("first_order_demo").main(duration=duration, plot=False)
    assert np.abs(e[t > duration - 1]).max() < 0.03
