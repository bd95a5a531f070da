"""``auvtrack reproduce``: the paper's Section 5, re-run and measured.

Runs the four experiments (line, helix) x (ANITSMC, APISM) as the paper sets them up, plus the
runs that test what the paper leaves open (a continuous-time loop and a 1 kHz controller), the
options of the reaching phase and the adaptation (``s(0) = 0``, leakage, dead-zone) and a thin
boundary layer; writes figures, time series, ``metrics.json`` and ``claims.md``.
"""

import concurrent.futures as cf
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .experiment import compute_metrics, run
from .scenarios import get_scenario

__all__ = ["RunSpec", "PAPER_RUNS", "EXTRA_RUNS", "reproduce"]


@dataclass(frozen=True)
class RunSpec:
    """One run of :func:`reproduce`: scenario, controller and what differs from the paper."""

    scenario: str
    controller: str
    variant: str = "paper"       # "paper", "100Hz_30s", "1kHz_30s", "continuous_30s", "zero_s", ...
    dt: float = None
    zero_s: bool = False
    gains_changes: tuple = ()     # (field, value) pairs applied to the scenario's gains
    duration: float = None        # None: the scenario's (100 s)
    steady_from: float = 50.0     # start of the steady state for the *_ss metrics (s)
    feedback: str = "truth"       # "truth", "raw" (sensors held), "kf" (through the estimator)

    @property
    def label(self):
        return f"{self.scenario}_{self.controller}_{self.variant}" + ("" if self.feedback == "truth" else f"_{self.feedback}")


PAPER_RUNS = tuple(RunSpec(s, c) for s in ("line", "helix") for c in ("anitsmc", "apism"))
# The continuous loop stiffens as lam grows (solve_ivp needs 43 s of wall time for the first
# 20 s at rtol 1e-6, and more than 8 minutes for 100 s), so the timebases are compared over
# the first 30 s, steady state from 20 s.
_SENSITIVITY = dict(duration=30.0, steady_from=20.0)
EXTRA_RUNS = (
    RunSpec("line", "anitsmc", "100Hz_30s", **_SENSITIVITY),
    RunSpec("line", "anitsmc", "1kHz_30s", dt=0.001, **_SENSITIVITY),
    RunSpec("line", "anitsmc", "continuous_30s", dt=0.0, **_SENSITIVITY),
    *(RunSpec("line", c, "zero_s", zero_s=True) for c in ("anitsmc", "apism")),
    *(RunSpec("line", c, "leakage", gains_changes=(("leakage", 0.1),)) for c in ("anitsmc", "apism")),
    *(RunSpec("line", c, "deadzone", gains_changes=(("deadzone", 4.0),)) for c in ("anitsmc", "apism")),
    *(RunSpec("line", c, "thin_layer", gains_changes=(("sigma", 0.01),)) for c in ("anitsmc", "apism")),
)


#: Noisy feedback (``--noisy``): the default sensor suite, raw or through the estimator (an EKF
#: with an acceleration-bias state; the UKF gives the same figures at three times the cost).
NOISY_RUNS = tuple(RunSpec(s, c, "noisy", feedback=f) for s in ("line", "helix") for c in ("anitsmc", "apism")
                   for f in ("raw", "kf"))
ESTIMATOR_KIND = "ekf"


def _execute(spec):
    sc = get_scenario(spec.scenario)
    gains = sc.gains.replace(**dict(spec.gains_changes)) if spec.gains_changes else None
    r = run(sc, spec.controller, dt=spec.dt, duration=spec.duration, zero_s=spec.zero_s, gains=gains,
            rtol=1e-4, atol=1e-6, feedback=spec.feedback, estimator_kind=ESTIMATOR_KIND)
    m = compute_metrics(r, steady_from=spec.steady_from)
    m["variant"] = spec.variant
    m.update(_chatter(r))
    return spec, r, m


def _chatter(r, after=10.0, window_s=1.0):
    """Chattering index: total variation of the thrust after ``after`` divided by that of its
    ``window_s`` moving average (about 1 for a smooth thrust, much larger for chattering)."""
    t, u = r.t, r.signals["u"]
    keep = t >= after
    step = t[1] - t[0]
    w = max(1, int(round(window_s / step)))
    uu = u[:, keep]
    kernel = np.ones(w) / w
    smooth = np.array([np.convolve(row, kernel, mode="valid") for row in uu])
    tv = np.abs(np.diff(uu, axis=1)).sum()
    tv_smooth = np.abs(np.diff(smooth, axis=1)).sum()
    return {"chatter_ratio": float(tv / tv_smooth) if tv_smooth > 0 else None,
            "max_thrust_N": float(np.abs(u).max())}


def _save_run(r, path):
    np.savez_compressed(path, t=r.t, **r.signals)


def _interleaved(specs):
    """``specs`` with the scenarios taken in turn: on a fresh installation each diagram's loop is
    compiled once, and the workers compile different ones (the line and the helix) at once
    instead of the same one twice."""
    by_scenario = {}
    for spec in specs:
        by_scenario.setdefault(spec.scenario, []).append(spec)
    queues = list(by_scenario.values())
    order = []
    while any(queues):
        for q in queues:
            if q:
                order.append(q.pop(0))
    return order


def reproduce(out="results", extras=True, noisy=False, workers=2, stream=sys.stderr):
    """Run the experiments and write everything into ``out``.

    Parameters
    ----------
    out : path
        Output folder (created).
    extras : bool
        Also run :data:`EXTRA_RUNS` (sensitivity and options).
    noisy : bool
        Also run :data:`NOISY_RUNS` (feedback through sensors, raw and estimated).
    workers : int
        Processes to run in parallel.
    stream : file
        Where progress goes.

    Returns
    -------
    list of dict
        The records of ``metrics.json``.
    """
    outdir = Path(out)
    (outdir / "runs").mkdir(parents=True, exist_ok=True)
    specs = list(PAPER_RUNS) + (list(EXTRA_RUNS) if extras else []) + (list(NOISY_RUNS) if noisy else [])
    start = time.perf_counter()
    results = {}
    print(f"auvtrack reproduce: {len(specs)} runs ({len(PAPER_RUNS)} as in the paper"
          f"{', the rest sensitivity and options' if extras else ''}) on {workers} process(es) -> {outdir}/",
          file=stream, flush=True)
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(_execute, s): s for s in _interleaved(specs)}
        last_tick = time.perf_counter()
        while pending:
            done, _ = cf.wait(pending, timeout=5.0, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                spec = pending.pop(fut)
                spec, r, m = fut.result()
                results[spec] = (r, m)
                _save_run(r, outdir / "runs" / f"{spec.label}.npz")
                settle = m["settle_5cm_s"]
                print(f"  [{len(results):2d}/{len(specs)}] {spec.label:28s} {m['wall_s']:6.1f} s   "
                      f"pos rms {m['pos_rms_ss_m']:.4f} m   settle(5 cm) "
                      f"{'never' if settle is None else f'{settle:.2f} s'}", file=stream, flush=True)
            if not done and time.perf_counter() - last_tick > 15:
                running = ", ".join(s.label for s in pending.values())
                print(f"  ... {time.perf_counter() - start:5.0f} s elapsed; waiting for {running}",
                      file=stream, flush=True)
                last_tick = time.perf_counter()
            elif done:
                last_tick = time.perf_counter()

    records = [results[s][1] for s in specs]
    (outdir / "metrics.json").write_text(json.dumps(records, indent=2))

    from .figures import scenario_figures

    figs = []
    for name in ("line", "helix"):
        figs += scenario_figures([results[s][0] for s in PAPER_RUNS if s.scenario == name], outdir)
        if noisy:
            from .figures import noisy_figures

            by_feedback = {(s.controller, s.feedback): results[s][0] for s in PAPER_RUNS + NOISY_RUNS
                           if s.scenario == name}
            figs += noisy_figures(by_feedback, name, outdir)
    (outdir / "claims.md").write_text(claims_report(records))
    total = time.perf_counter() - start
    paper_wall = sum(m["wall_s"] for m in records if m["variant"] == "paper")
    print(f"wrote {outdir}/metrics.json, {outdir}/claims.md, {len(figs)} figures, "
          f"{len(specs)} time series in {outdir}/runs/; the four paper runs took {paper_wall:.1f} s "
          f"of compute, everything {total:.1f} s wall", file=stream, flush=True)
    return records


# --- claims.md ------------------------------------------------------------------------------

_COLUMNS = [("scenario", "{}"), ("controller", "{}"), ("variant", "{}"), ("settle_5cm_s", "{:.2f}"),
            ("settle_2cm_s", "{:.2f}"), ("pos_rms_ss_m", "{:.4f}"), ("pos_max_ss_m", "{:.4f}"),
            ("att_rms_ss_rad", "{:.4f}"), ("vel_rms_ss", "{:.4f}"), ("sat_fraction_after_10s", "{:.3f}"),
            ("max_thrust_N", "{:.1f}"), ("thrust_tv_per_s", "{:.1f}"), ("thrust_tv_per_s_after_10s", "{:.1f}"),
            ("chatter_ratio", "{:.1f}"), ("lam_final", "{}"), ("wall_s", "{:.1f}")]


def _fmt(key, fmt, value):
    if value is None:
        return "never" if key.startswith("settle") else "-"
    if key == "lam_final":
        return "[" + ", ".join(f"{v:.3g}" for v in value) + "]"
    return fmt.format(value)


def metrics_table(records):
    """A Markdown table of metrics records."""
    head = "| " + " | ".join(k for k, _ in _COLUMNS) + " |"
    rule = "|" + "---|" * len(_COLUMNS)
    rows = ["| " + " | ".join(_fmt(k, f, m.get(k)) for k, f in _COLUMNS) + " |" for m in records]
    return "\n".join([head, rule, *rows])


def _find(records, scenario, controller, variant="paper"):
    for m in records:
        if m["scenario"] == scenario and m["controller"] == controller and m["variant"] == variant:
            return m
    return None


def _seconds(x):
    return "never" if x is None else f"{x:.2f} s"


def _verdict(ok):
    return "**supported**" if ok is True else ("**not supported**" if ok is False else "**partly supported**")


def claims_report(records):
    """``claims.md``: the metrics and, for each of the paper's five claims, what these runs say."""
    paper = [m for m in records if m["variant"] == "paper"]
    out = ["# The paper's claims, measured", "",
           "Generated by `auvtrack reproduce`. ODIN is a documented reconstruction (VEHICLES.md), so "
           "the numbers are this model's, not the paper's vehicle's. Set-up: PAPER-SPEC.md (100 s, "
           "100 Hz controller with zero-order hold, RK4 plant, 20% model error, the paper's "
           "disturbance, +-150 N thrusters with pseudo-inverse and clipping). Steady state is "
           "t >= 50 s; `vel_rms_ss` is the RMS of ||nu - nu_c|| (eq. 36); `chatter_ratio` is the "
           "thrust's total variation after 10 s over that of its 1 s moving average (about 1 when "
           "smooth).", "", "## The paper's four runs", "", metrics_table(paper), ""]

    out += ["## Claims", ""]
    scen = ("line", "helix")
    ctrl = ("anitsmc", "apism")

    # 1: tracking in small bounds
    rows, ok = [], True
    for s in scen:
        for c in ctrl:
            m = _find(paper, s, c)
            good = (m["settle_5cm_s"] is not None and m["pos_max_ss_m"] < 0.05 and m["att_rms_ss_rad"] < 0.05)
            vel_ok = m["vel_rms_ss"] < 0.1
            ok = ok and good
            rows.append(f"  - {s} / {c}: position error inside 5 cm from {_seconds(m['settle_5cm_s'])}, "
                        f"steady-state max {m['pos_max_ss_m'] * 100:.2f} cm, attitude RMS {m['att_rms_ss_rad']:.4f} rad, "
                        f"velocity-error RMS {m['vel_rms_ss']:.3f}{'' if vel_ok else ' (above 0.1)'}")
    vel_all = all(_find(paper, s, c)["vel_rms_ss"] < 0.1 for s in scen for c in ctrl)
    out += [f"1. *Both controllers track both trajectories; position and velocity errors settle in small bounds* "
            f"(position norm below 5 cm, attitude RMS below 0.05 rad, velocity-error RMS below 0.1): "
            f"{_verdict(ok if vel_all else (None if ok else False))}.", *rows, ""]

    # 2: ANITSMC converges faster
    rows, oks = [], []
    for s in scen:
        a, p = _find(paper, s, "anitsmc"), _find(paper, s, "apism")
        for band in ("5cm", "2cm"):
            ta, tp = a[f"settle_{band}_s"], p[f"settle_{band}_s"]
            faster = ta is not None and (tp is None or ta < tp)
            oks.append(faster)
            rows.append(f"  - {s}, {band[0]} cm band: ANITSMC {_seconds(ta)}, APISM {_seconds(tp)}")
    out += [f"2. *ANITSMC converges faster than APISM* (time after which the position-error norm stays in the band): "
            f"{_verdict(all(oks) or (None if any(oks) else False))}.", *rows, ""]

    # 3: ANITSMC smaller steady-state errors
    rows, oks = [], []
    for s in scen:
        a, p = _find(paper, s, "anitsmc"), _find(paper, s, "apism")
        for k, unit in (("pos_rms_ss_m", "m"), ("vel_rms_ss", "")):
            oks.append(a[k] < p[k])
            rows.append(f"  - {s}, {k}: ANITSMC {a[k]:.4f} {unit}, APISM {p[k]:.4f} {unit} (ratio {a[k] / p[k]:.2f})")
    out += [f"3. *ANITSMC's steady-state position and velocity errors are smaller than APISM's*: "
            f"{_verdict(all(oks) or (None if any(oks) else False))}.", *rows, ""]

    # 4: saturation only in the first seconds
    rows = []
    after = all(m["sat_fraction_after_10s"] == 0 for m in paper)
    ever = [m for m in paper if m["last_saturation_s"] is not None]
    for m in paper:
        rows.append(f"  - {m['scenario']} / {m['controller']}: largest thrust {m['max_thrust_N']:.1f} N, last sample at a limit "
                    f"{_seconds(m['last_saturation_s'])}, share of samples at a limit after 10 s "
                    f"{m['sat_fraction_after_10s']:.3f}")
    note = ("" if ever else " No thruster reaches its +-150 N limit at all with this ODIN reconstruction: the "
            "claim's 'only after' half holds, its 'saturate in the first seconds' half is not reproduced.")
    out += [f"4. *Thrusters saturate only in the first seconds*: {_verdict(None if after and not ever else after)}.{note}",
            *rows, ""]

    # 5: no chattering
    rows, oks = [], []
    for m in paper:
        smooth = m["chatter_ratio"] is not None and m["chatter_ratio"] < 3
        oks.append(smooth)
        rows.append(f"  - {m['scenario']} / {m['controller']}: thrust TV after 10 s {m['thrust_tv_per_s_after_10s']:.1f} N/s, "
                    f"chatter ratio {m['chatter_ratio']:.1f}{'' if smooth else ' (chattering)'}")
    base = _find(records, "line", "anitsmc", "100Hz_30s")
    cont = _find(records, "line", "anitsmc", "continuous_30s")
    fast = _find(records, "line", "anitsmc", "1kHz_30s")
    thin = [_find(records, "line", c, "thin_layer") for c in ctrl]
    extra = []
    if base and cont and fast:
        extra.append(f"  - where it comes from: line / ANITSMC over the first 30 s, thrust TV from 10 s on: 100 Hz "
                     f"{base['thrust_tv_per_s_after_10s']:.1f} N/s, 1 kHz "
                     f"{fast['thrust_tv_per_s_after_10s']:.1f} N/s, continuous-time loop {cont['thrust_tv_per_s_after_10s']:.1f} N/s "
                     f"(chatter ratio {base['chatter_ratio']:.0f}, {fast['chatter_ratio']:.0f}, {cont['chatter_ratio']:.0f}). "
                     "The chattering shrinks with the sample time but does not vanish: it is driven by "
                     "tau1 = -(q2/q1) M K3^-1 nu~^(1/3) (eq. 40), whose slope is unbounded as nu~ -> 0, "
                     "which APISM (exponent 1) does not have; the boundary layer of tau2 cannot remove it.")
    if all(thin):
        extra.append("  - boundary layer (sigma = 0.01 instead of 1.5), line: " + ", ".join(
            f"{m['controller']} TV after 10 s {m['thrust_tv_per_s_after_10s']:.1f} N/s, chatter ratio {m['chatter_ratio']:.1f}"
            for m in thin))
        ap, ap_thin = _find(paper, "line", "apism"), thin[1]
        if ap["chatter_ratio"] < 3 <= ap_thin["chatter_ratio"]:
            extra.append("  - so for APISM the boundary layer is what keeps the thrust smooth: with sigma = 0.01 its "
                         f"chatter ratio rises from {ap['chatter_ratio']:.1f} to {ap_thin['chatter_ratio']:.0f}.")
    out += [f"5. *The boundary layer keeps the thrust from chattering* (chatter ratio below 3): "
            f"{_verdict(all(oks) or (None if any(oks) else False))}.", *rows, *extra, ""]

    sens = [m for m in records if m["variant"].endswith("_30s")]
    if sens:
        out += ["## Sensitivity to what the paper does not state (line, ANITSMC)", "",
                "The paper states neither its sample time nor its integrator. The same loop at 100 Hz, at 1 kHz "
                "and in continuous time (solve_ivp RK45, rtol 1e-4), over the first 30 s with the steady state "
                "taken from 20 s: the continuous loop stiffens as `lam` grows and 100 s of it take more than "
                "8 minutes to integrate.", "",
                metrics_table(sens), ""]
    noisy = [m for m in records if m["variant"] == "noisy"]
    if noisy:
        cols = [("scenario", "{}"), ("controller", "{}"), ("feedback", "{}"), ("settle_5cm_s", "{:.2f}"),
                ("pos_rms_ss_m", "{:.4f}"), ("att_rms_ss_rad", "{:.4f}"), ("vel_rms_ss", "{:.4f}"),
                ("thrust_tv_per_s_after_10s", "{:.1f}"), ("chatter_ratio", "{:.1f}")]
        rows = []
        for m in sorted(paper + noisy, key=lambda m: (m["scenario"], m["controller"], ["truth", "raw", "kf"].index(m["feedback"]))):
            est = "" if "est_rms_eta" not in m else (
                f" | {m['est_rms_eta'][0]:.4f} / {m['meas_rms_eta'][0]:.4f} | {m['est_rms_eta'][1]:.4f} / {m['meas_rms_eta'][1]:.4f}"
                f" | {m['est_rms_nu'][0]:.4f} / {m['meas_rms_nu'][0]:.4f} | {m['est_rms_nu'][1]:.4f} / {m['meas_rms_nu'][1]:.4f}")
            rows.append("| " + " | ".join(_fmt(k, f, m.get(k)) for k, f in cols) + (est if est else " | - | - | - | -") + " |")
        out += ["## Noisy feedback (`--noisy`)", "",
                "The default sensor suite (`auvtrack.blocks.sensors.DEFAULT_SUITE`: position fix 5 cm at 1 Hz, depth 1 cm "
                "at 10 Hz, AHRS 0.0035 / 0.0087 rad at 100 Hz, DVL 1 cm/s at 5 Hz, gyro 0.0017 rad/s at 100 Hz). "
                "`raw`: the controller reads the measurements, each channel holding its last sample; `kf`: it reads "
                f"the estimate of an {ESTIMATOR_KIND.upper()} (filterpy) on the nominal model with an acceleration-bias "
                "state. The last four columns are estimate / measurement RMS against truth after 10 s: position (m), "
                "attitude (rad), linear (m/s) and angular (rad/s) velocity.", "",
                "| " + " | ".join(k for k, _ in cols) + " | position est / meas | attitude est / meas | linear vel est / meas | angular vel est / meas |",
                "|" + "---|" * (len(cols) + 4), *rows, ""]
    opts = [m for m in records if m["variant"] in ("zero_s", "leakage", "deadzone", "thin_layer")]
    if opts:
        out += ["## Reaching phase and adaptation drift (line)", "",
                "Under the paper's set-up `s(0) = K3 nu~(0)^(q1/q2) != 0` and the adaptive gains `lam` only grow "
                "(eqs. 43-45 have no leakage). Options, all off in the paper's runs: `zero_s` starts on the manifold "
                "(`z_nu(0) = -K3 nu~(0)^(q1/q2)`); `leakage` 0.1/s adds `-0.1 (lam - lam(0))` to the adaptation; "
                "`deadzone` stops adaptation while `||s|| < 4` (under the paper's law `||s||` does not go to zero: it grows from about 7 to 17 under ANITSMC and settles near 3 under APISM, because `int(nu~)` integrates the bias that the weak `tau2` leaves in `nu~`; a dead-zone below that level never engages); `thin_layer` is `sigma = 0.01`.", "",
                metrics_table([_find(paper, "line", c) for c in ctrl] + opts), ""]
    return "\n".join(out)
