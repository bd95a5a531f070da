"""The experiment runner and its metrics; short versions of the paper's runs as a regression.

Regenerate the stored values (after a deliberate change of the model or the law) with
``python tests/test_experiment.py``.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from auvtrack.core.jit import JIT_ENABLED
from auvtrack.experiments import SCENARIOS, Run, compute_metrics, get_scenario, run, settle_time

STORED = Path(__file__).parent / "data" / "short_runs.json"
SHORT = 15.0           # s
KEYS = ("settle_5cm_s", "pos_rms_ss_m", "att_rms_ss_rad", "vel_rms_ss", "thrust_tv_per_s")


def test_settle_time():
    t = np.linspace(0, 10, 101)
    err = np.exp(-t)                               # below 0.05 after ln(20) = 2.996 s
    assert settle_time(t, err, 0.05) == pytest.approx(3.0)
    err2 = err.copy()
    err2[60] = 1.0                                 # a late excursion resets it
    assert settle_time(t, err2, 0.05) == pytest.approx(6.1)
    assert settle_time(t, np.ones_like(t), 0.05) is None


def _synthetic():
    t = np.arange(0, 100.0 + 1e-9, 0.01)
    n = t.size
    sig = {k: np.zeros((6, n))
           for k in ("eta", "eta_d", "eta_d_dot", "nu", "tau_c", "tau", "tau_d", "nu_tilde", "s", "z_eta", "z_nu")}
    sig["eta"][0] = 0.03                           # a constant 3 cm error in x
    sig["eta"][4] = 0.04                           # and 0.04 rad in pitch
    sig["nu_tilde"][1] = np.where(t >= 50, 0.02, 1.0)
    u = np.zeros((8, n))
    u[0] = np.where(t < 5, 150.0, 10.0)            # at its limit for the first 5 s
    u[1] = np.where((np.arange(n) % 2) == 0, 1.0, -1.0)  # a square wave of +-1 N every sample
    sig["u"] = u
    sig["lam"] = np.ones((3, n))
    return Run("line", "anitsmc", "truth", 0.01, t, sig, np.full(8, 150.0), np.full(8, -150.0), 1.0, {})


def test_metrics_on_synthetic_signals():
    m = compute_metrics(_synthetic())
    assert m["pos_rms_ss_m"] == pytest.approx(0.03)
    assert m["pos_max_ss_m"] == pytest.approx(0.03)
    assert m["att_rms_ss_rad"] == pytest.approx(0.04)
    assert m["vel_rms_ss"] == pytest.approx(0.02)
    assert m["settle_5cm_s"] == 0.0 and m["settle_2cm_s"] is None
    assert m["sat_fraction_after_10s"] == 0.0
    assert m["last_saturation_s"] == pytest.approx(4.99)
    # thruster 1 steps 140 N once; thruster 2 moves 2 N every sample
    assert m["thrust_tv_per_s"] == pytest.approx((140 + 2 * 10000) / 100.0)


def test_the_tracking_error_split_at_the_estimate():
    # eta - eta_d = (eta - eta_hat) + (eta_hat - eta_d): a navigation error of 2 cm amplitude in x and
    # a controller's error of 1 cm, in phase after 50 s (correlation +1) and in quadrature before
    r = _synthetic()
    t = r.t
    nav = 0.02 * np.sin(2 * np.pi * t)
    ctl = 0.01 * np.where(t >= 50, np.sin(2 * np.pi * t), np.cos(2 * np.pi * t))
    sig = dict(r.signals, eta=np.zeros((6, t.size)), eta_d=np.zeros((6, t.size)), eta_hat=np.zeros((6, t.size)),
               eta_m=np.zeros((6, t.size)), nu_m=np.zeros((6, t.size)), nu_hat=np.zeros((6, t.size)))
    sig["eta"][0], sig["eta_hat"][0] = nav + ctl, ctl
    m = compute_metrics(dataclasses.replace(r, feedback="kf", signals=sig))
    e, c, rho = m["est_pos_rms_ss_m"], m["ctl_pos_rms_ss_m"], m["nav_ctl_correlation_ss"]
    assert e == pytest.approx(0.02 / np.sqrt(2), rel=1e-3) and c == pytest.approx(0.01 / np.sqrt(2), rel=1e-3)
    assert rho == pytest.approx(1.0, abs=1e-9)
    assert m["pos_rms_ss_m"] ** 2 == pytest.approx(e * e + c * c + 2 * rho * e * c, rel=1e-9)  # they make it up
    before = compute_metrics(dataclasses.replace(r, feedback="kf", signals=sig), steady_from=0.0)
    assert before["nav_ctl_correlation_ss"] == pytest.approx(0.5, abs=1e-3)          # in quadrature half the run
    assert "nav_ctl_correlation_ss" not in compute_metrics(r)                       # no estimate, no split


def test_unknown_names():
    with pytest.raises(ValueError, match="unknown scenario 'circle'.*helix.*line"):
        get_scenario("circle")
    with pytest.raises(ValueError, match="unknown controller 'lqr'.*anitsmc.*pid"):
        run("line", "lqr")


def test_scenarios_are_section_5():
    assert SCENARIOS["line"].eta0 == (0.5, 1.1, 1.0, 0.2, 0.0, 0.5)
    assert SCENARIOS["helix"].eta0 == (0.4, 1.3, 0.6, 0.1, 0.0, 0.2)
    np.testing.assert_array_equal(SCENARIOS["helix"].gains.K2, [.1, .1, .01, .5, .5, .5])
    assert SCENARIOS["line"].model_factor == 0.8 and SCENARIOS["line"].duration == 100.0


def _short_metrics():
    out = {}
    for sc in ("line", "helix"):
        for c in ("anitsmc", "apism"):
            m = compute_metrics(run(sc, c, duration=SHORT, method="fused"), steady_from=10.0)
            out[f"{sc}/{c}"] = {k: m[k] for k in KEYS} | {"lam_final": m["lam_final"]}
    return out


@pytest.fixture(scope="module")
def short_metrics():
    return _short_metrics()


@pytest.mark.parametrize("case", ["line/anitsmc", "line/apism", "helix/anitsmc", "helix/apism"])
def test_short_runs_converge_and_match_stored_values(case, short_metrics):
    got, want = short_metrics[case], json.loads(STORED.read_text())[case]
    # they converge: inside 5 cm within a few seconds and a small error in [10, 15] s
    assert got["settle_5cm_s"] is not None and got["settle_5cm_s"] < 10
    assert got["pos_rms_ss_m"] < 0.05
    # regression: the deterministic 100 Hz loop is reproducible to rounding. The values are the
    # compiled kernels'; run as Python (no numba) the small products go through BLAS, whose
    # other summation order ANITSMC's chattering (nu~^(1/3)) amplifies to a few 1e-6, and to a
    # few per cent in the chattering thrust's total variation itself.
    rel, rel_tv = (1e-6, 1e-3) if JIT_ENABLED else (1e-4, 5e-2)
    for k in KEYS:
        assert got[k] == pytest.approx(want[k], rel=rel if k != "thrust_tv_per_s" else rel_tv), k
    np.testing.assert_allclose(got["lam_final"], want["lam_final"], rtol=rel)


if __name__ == "__main__":
    STORED.write_text(json.dumps(_short_metrics(), indent=2) + "\n")
    print(f"wrote {STORED}")
