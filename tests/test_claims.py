"""claims_report's verdicts on synthetic metrics records: supported, partly, not supported."""

import re

import pytest

from auvtrack.apps.claims import claims_report, metrics_table


def _record(scenario, controller, variant="paper", **changes):
    m = {"scenario": scenario, "controller": controller, "variant": variant, "feedback": "truth",
         "settle_5cm_s": 3.0, "settle_2cm_s": 4.0, "pos_rms_ss_m": 0.01, "pos_max_ss_m": 0.02,
         "att_rms_ss_rad": 0.01, "vel_rms_ss": 0.05, "sat_fraction_after_10s": 0.0, "last_saturation_s": 2.0,
         "max_thrust_N": 150.0, "thrust_tv_per_s": 10.0, "thrust_tv_per_s_after_10s": 5.0, "chatter_ratio": 1.2,
         "lam_final": [1.0, 2.0, 3.0], "wall_s": 0.1, "duration_s": 100.0, "method": "compiled"}
    m.update(changes)
    return m


def _paper(anitsmc=None, apism=None):
    """The four paper runs; ``anitsmc``/``apism`` change every run of that controller."""
    return [_record(s, c, **((anitsmc if c == "anitsmc" else apism) or {}))
            for s in ("line", "helix") for c in ("anitsmc", "apism")]


def _verdict(report, claim):
    line = next(l for l in report.splitlines() if l.startswith(f"{claim}. "))
    return re.search(r"\*\*(supported|partly supported|not supported)\*\*", line).group(1)


def test_anitsmc_better_everywhere_supports_claims_2_and_3():
    rep = claims_report(_paper(anitsmc=dict(settle_5cm_s=2.0, settle_2cm_s=3.0, pos_rms_ss_m=0.005, vel_rms_ss=0.02),
                               apism=dict(settle_5cm_s=5.0, settle_2cm_s=None, pos_rms_ss_m=0.02, vel_rms_ss=0.08)))
    assert _verdict(rep, 2) == "supported" and _verdict(rep, 3) == "supported"
    assert _verdict(rep, 1) == "supported"


def test_mixed_results_are_partly_supported_and_reversed_ones_not():
    # faster into 5 cm, slower into 2 cm: claim 2 in part; APISM closer everywhere: claim 3 not
    rep = claims_report(_paper(anitsmc=dict(settle_5cm_s=2.0, settle_2cm_s=9.0, pos_rms_ss_m=0.03, vel_rms_ss=0.09),
                               apism=dict(settle_5cm_s=5.0, settle_2cm_s=6.0, pos_rms_ss_m=0.01, vel_rms_ss=0.02)))
    assert _verdict(rep, 2) == "partly supported"
    assert _verdict(rep, 3) == "not supported"


def test_claim_1_fails_on_a_run_that_never_settles_and_is_partial_on_velocity():
    never = claims_report(_paper(apism=dict(settle_5cm_s=None, pos_max_ss_m=0.2)))
    assert _verdict(never, 1) == "not supported"
    slow_vel = claims_report(_paper(apism=dict(vel_rms_ss=0.3)))
    assert _verdict(slow_vel, 1) == "partly supported"
    assert "(above 0.1)" in slow_vel


@pytest.mark.parametrize("changes, verdict, note", [
    (dict(), "supported", False),                                      # saturates early, never after 10 s
    (dict(sat_fraction_after_10s=0.2, last_saturation_s=80.0), "not supported", False),
    (dict(last_saturation_s=None, max_thrust_N=76.0), "partly supported", True),    # never saturates at all
])
def test_claim_4_saturation(changes, verdict, note):
    rep = claims_report(_paper(anitsmc=changes, apism=changes))
    assert _verdict(rep, 4) == verdict
    assert ("No thruster reaches its" in rep) == note


def test_claim_5_chattering():
    assert _verdict(claims_report(_paper()), 5) == "supported"
    assert _verdict(claims_report(_paper(anitsmc=dict(chatter_ratio=40.0))), 5) == "partly supported"
    assert _verdict(claims_report(_paper(anitsmc=dict(chatter_ratio=40.0), apism=dict(chatter_ratio=9.0))),
                    5) == "not supported"


def test_optional_sections_and_the_table():
    noisy = [_record(s, c, "noisy", feedback=f, est_rms_eta=[0.01, 0.002], meas_rms_eta=[0.05, 0.004],
                     est_rms_nu=[0.01, 0.001], meas_rms_nu=[0.02, 0.002])
             for s in ("line", "helix") for c in ("anitsmc", "apism") for f in ("raw", "kf")]
    rep = claims_report(_paper() + noisy, estimator_kind="ukf")
    assert "## Noisy feedback" in rep and "the estimate of an UKF" in rep
    assert "## Sensitivity" not in rep
    table = metrics_table([_record("line", "apism", settle_2cm_s=None)])
    assert "| line | apism | paper | 3.00 | never |" in table


def _extension(variant, controller, before, after, wrench, sat=0.0, max_tau_c=100.0):
    return _record("line_fault" if "fault" in variant else "x", controller, variant, pos_rms_10_30_m=before,
                   pos_rms_35_end_m=after, saturation_share=sat, wrench_error_rms_N=wrench, max_tau_c=max_tau_c)


def test_the_extension_section_compares_the_allocators_and_says_what_did_not_track():
    ext = [_extension("fault_naive", "anitsmc", 0.01, 0.03, 30.0),
           _extension("fault_aware", "anitsmc", 0.01, 0.01, 0.0),
           _extension("t200", "apism", 0.1, 1.5, 5e4, sat=0.7, max_tau_c=7.6e5),
           _extension("t200", "anitsmc", 0.01, 0.001, 6.0)]
    rep = claims_report(_paper() + ext)
    assert "## Beyond the paper's water" in rep
    assert "| line, T3 failed at 30 s, pseudo-inverse clipped | anitsmc | 0.0100 | 0.0300 | 0.0% | 30.00 |" in rep
    assert "0.0300 m with the blind allocator, 0.0100 m with the fault-aware one (3.0x smaller)" in rep
    assert "apism on the BlueROV2 with the T200 model does not track (position RMS 1.50 m" in rep
    assert "anitsmc on the BlueROV2" not in rep                     # it tracked
    assert "## Beyond the paper's water" not in claims_report(_paper())


def test_the_inertial_filter_s_targets_met_and_missed():
    est = dict(variant="noisy", feedback="kf", estimator="ins", meas_rms_eta=[0.078, 0.010], meas_rms_nu=[0.017, 0.003],
               est_rms_nu=[0.005, 0.002], nees_mean=15.2, nees_interval_95=[14.9, 15.1], nees_share_inside_95=0.93,
               dt=0.01)
    # the tracking bound reads the position estimate after 50 s: 1.2 sqrt(.01^2 + .015^2) = 0.0216; with
    # the estimate after 10 s (0.010) it would be 0.0170 and the 0.018 of tracking would miss it
    good = _record("line", "anitsmc", est_rms_eta=[0.010, 0.001], est_pos_rms_ss_m=0.015, pos_rms_ss_m=0.018,
                   nav_ctl_correlation_ss=0.25, **est)
    bad = _record("line", "apism", est_rms_eta=[0.030, 0.02], est_pos_rms_ss_m=0.030, pos_rms_ss_m=0.05,
                  nav_ctl_correlation_ss=-0.5, **dict(est, est_rms_nu=[0.009, 0.002]))
    rep = claims_report(_paper() + [good, bad])
    rows = {line.split(" | ")[1]: line for line in rep.splitlines() if line.startswith("| line | ") and "/" in line
            and "NEES" not in line and line.count("(") >= 4}
    assert rows["anitsmc"].count("(met)") == 4
    assert "0.0180 / 0.0216 (met)" in rows["anitsmc"]
    assert rows["apism"].count("(missed)") == 4                    # velocity, position, attitude, tracking
    assert "| line | anitsmc | kf (ins) |" in rep and "15.2 [14.9, 15.1], 93%" in rep
    assert rows["anitsmc"].endswith("| 15.2 | 0.10 | 1000 | +0.25 |")      # NEES, wall, x real time, correlation
    # what the position target can expect of the default suite: its information limit, 0.89 of it
    assert "is 0.0213 m: 0.89 of the target that the fix's and the depth's expected error sets (0.0714 m / 3" in rep
    # over seeds: per target the median of value / bound and how many seeds met it
    seeds = [_record("line", "anitsmc", est_rms_eta=[p, 0.001], est_pos_rms_ss_m=p, pos_rms_ss_m=0.016, seed=k,
                     nav_ctl_correlation_ss=rho, **dict(est, variant="seeds", wall_s=w))
             for k, (p, w, rho) in enumerate([(0.020, 0.4, 0.1), (0.030, 0.5, -0.3), (0.025, 0.2, 0.2)], start=1)]
    rep = claims_report(_paper() + [good, bad] + seeds)         # fix/3 = 0.026
    assert "### Over 3 seeds" in rep
    section = rep.split("### Over 3 seeds")[1].splitlines()
    row = next(line for line in section if line.startswith("| line | anitsmc |"))
    cells = row.split(" | ")
    assert cells[3] == f"{0.025 / (0.078 / 3):.2f} (2/3)"                   # position: 0.020 and 0.025 met it
    assert cells[2] == f"{0.005 / (0.017 / 3):.2f} (3/3)"
    assert cells[-2:] == ["250", "+0.10 [-0.30, +0.20] |"]                # median 0.4 s for 100 s; correlation
    assert "Judged over the seeds (the median of value / bound at most 1): every target's median" in rep
    worse = [dict(m, est_rms_eta=[0.03, 0.001]) for m in seeds]
    assert "the median misses position est / fix (line, anitsmc)." in claims_report(_paper() + [good, bad] + worse)


def _fault(kind, **changes):
    f = {"fault": kind, "aiding": {"dropout": "dvl", "offset": "fix", "stuck": "depth"}[kind], "window_s": [40.0, 60.0],
         "refused_in_window": 0.0, "refused_elsewhere": 0.0, "first_refusal_after_onset_s": None,
         "nis_median_before": 0.5, "nis_max_during": 2.0, "nis_gate": 13.8,
         "vel_est_rms_before": 0.005, "vel_est_rms_during": 0.02, "vel_est_rms_after": 0.006,
         "pos_est_rms_before": 0.02, "pos_est_rms_during": 0.05, "pos_est_rms_after": 0.02,
         "pos_est_max_during": 0.08, "pos_est_max_after": 0.05, "pos_est_change_max": 0.03}
    f.update(changes)
    return f


@pytest.mark.parametrize("fault, verdict", [
    (_fault("dropout"), "met"),
    (_fault("dropout", vel_est_rms_after=0.009), "missed"),                   # has not recovered
    (_fault("dropout", pos_est_max_during=0.4), "missed"),                    # drifted off
    (_fault("offset", refused_in_window=1.0, pos_est_change_max=0.0), "met"),
    (_fault("offset", refused_in_window=0.0, pos_est_change_max=0.5), "missed"),   # the outlier got in
    (_fault("offset", refused_in_window=1.0, pos_est_change_max=1e-6), "missed"),  # refused, yet something moved
    (_fault("offset", refused_in_window=1.0, pos_est_change_max=None), "missed"),  # no fault-free run to tell
    (_fault("stuck", refused_in_window=150.0, first_refusal_after_onset_s=1.2), "met"),
    (_fault("stuck", first_refusal_after_onset_s=None), "missed"),             # never detected
    (_fault("stuck", refused_in_window=150.0, first_refusal_after_onset_s=9.0), "missed"),   # too late
])
def test_the_navigation_fault_verdicts(fault, verdict):
    run = _record("line_x", "anitsmc", variant=fault["fault"], feedback="kf", estimator="ins", sensor_faults=[fault])
    rep = claims_report(_paper() + [run])
    row = next(line for line in rep.splitlines() if line.startswith("| line_x | "))
    assert row.rstrip(" |").endswith("**missed**" if verdict == "missed" else "met")
    assert "## Navigation faults" in rep and f"{fault['fault']} 40-60 s" in row
    assert "## Navigation faults" not in claims_report(_paper())
