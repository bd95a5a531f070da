"""Run one closed-loop experiment and measure it (the metrics of ``metrics.json``)."""

import dataclasses
import math
import time

import numpy as np

from .blocks import CONTROLLERS, closed_loop, controller_state0, initial_state, spow
from .blocks import estimator as make_estimator
from .blocks import sensors as make_sensors
from .blocks.reference import reference_block
from .plant import load_vehicle
from .scenarios import get_scenario
from .stepper import continuous_response, fused_response

__all__ = ["Run", "Loop", "build_loop", "run", "compute_metrics", "settle_time"]


@dataclasses.dataclass
class Run:
    """The time series of one run and what it was.

    Attributes
    ----------
    scenario, controller, feedback : str
    dt : float
        Controller sample time (s); 0 for the continuous loop.
    t : ndarray, shape (N,)
    signals : dict of str -> ndarray, shape (k, N)
        ``eta``, ``nu``, ``eta_d``, ``eta_d_dot``, ``tau_c``, ``u``, ``tau``, ``tau_d``,
        ``nu_tilde`` (eq. 36), ``s`` (eq. 37), ``z_eta``, ``z_nu``, ``lam``.
    u_max : ndarray
        Thrust limits (N), for the saturation measure.
    wall_s : float
        Wall time of the simulation (s).
    options : dict
    compile_s : float
        Wall time spent before it compiling (or loading) the compiled loop (s); 0 if none.
    """

    scenario: str
    controller: str
    feedback: str
    dt: float
    t: np.ndarray
    signals: dict
    u_max: np.ndarray
    u_min: np.ndarray
    wall_s: float
    options: dict
    compile_s: float = 0.0


def _signal(resp, labels, name):
    idx = [i for i, lab in enumerate(labels) if lab.split("[")[0] == name]
    return np.asarray(resp)[idx]


FEEDBACKS = ("truth", "raw", "kf")


@dataclasses.dataclass
class Loop:
    """A scenario's closed loop, ready to simulate: the diagram, its initial state and parts."""

    system: object
    x0: np.ndarray
    controller: object
    vehicle: object
    link: object = None


def build_loop(scenario="line", controller="anitsmc", dt=None, zero_s=False, gains=None, feedback="truth",
               estimator_kind="ukf", seed=0, link_address=None, link_options=None):
    """The closed loop of a scenario and its initial state (the parameters as :func:`run`).

    Returns
    -------
    Loop
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose one of {sorted(CONTROLLERS)}")
    dt = sc.Ts if dt is None else float(dt)
    gains = sc.gains if gains is None else gains
    vehicle = load_vehicle(sc.vehicle)
    if feedback not in FEEDBACKS:
        raise ValueError(f"unknown feedback {feedback!r}; choose one of {FEEDBACKS}")
    if feedback != "truth" and dt == 0:
        raise ValueError("noisy feedback needs a sampled loop (dt > 0)")
    nominal = vehicle.scaled(sc.model_factor)
    ctrl = CONTROLLERS[controller](nominal, gains, dt=dt)
    ref = reference_block(sc.trajectory, dt=dt)
    sens = est = None
    if feedback != "truth":
        sens = make_sensors(dt=dt, seed=seed)
        est = (make_estimator(nominal, dt=dt, kind=estimator_kind, bias_std=None if estimator_kind == "kf" else 0.5)
               if feedback == "kf" else None)
    link_block = None
    if link_address is not None:
        from .links import mavlink_link

        link_block = mavlink_link(vehicle, link_address, dt, **(link_options or {}))
    loop = closed_loop(vehicle, ctrl, ref, dt=dt, disturbance=sc.disturbance, substeps=sc.substeps,
                       sensors=sens, estimator=est, plant=link_block,
                       thrusters=False if link_block is not None else None)
    eta0, nu0 = np.array(sc.eta0, float), np.array(sc.nu0, float)
    r0 = sc.trajectory(0.0)
    xc0 = controller_state0(ctrl.law, eta0, nu0, r0[0], r0[1], zero_s=zero_s)
    x_plant = np.concatenate((eta0, nu0))
    if link_block is not None:
        try:
            x_plant = link_block.link.connect()   # the vehicle's own state at its time 0
        except Exception:
            link_block.link.close()
            raise
    extra_states = {}
    if feedback == "raw":
        extra_states["hold"] = x_plant
    elif feedback == "kf":
        extra_states["estimator"] = est.initial_state(x_plant)
    x0 = initial_state(loop, plant=x_plant, controller=xc0, **extra_states)

    return Loop(loop, x0, ctrl, vehicle, link_block)


def run(scenario="line", controller="anitsmc", dt=None, duration=None, zero_s=False, gains=None,
        progress=None, rtol=1e-6, atol=1e-8, feedback="truth", estimator_kind="ukf", seed=0,
        link_address=None, link_options=None):
    """Simulate one scenario with one controller.

    Parameters
    ----------
    scenario : str or Scenario
    controller : {"anitsmc", "apism"}
    dt : float, optional
        Controller (and diagram) sample time (s); None: the scenario's; 0: the continuous loop,
        integrated by ``solve_ivp`` (RK45 with ``rtol``, ``atol``).
    duration : float, optional
        Run length (s); None: the scenario's.
    zero_s : bool, optional
        Start on the manifold, ``s(0) = 0`` (not the paper's set-up).
    gains : Gains, optional
        Replaces the scenario's gains.
    progress : callable, optional
        ``progress(k, N)`` for sampled runs.
    feedback : {"truth", "raw", "kf"}
        What the controller reads: the true state (the paper), the default sensors' raw
        measurements (each channel holding its last sample), or their estimate.
    estimator_kind : {"ukf", "ekf", "kf"}
        The estimator of ``feedback="kf"``.
    seed : int
        The sensors' noise seed.
    link_address : str, optional
        ``udpout:HOST:PORT`` of a lockstep vehicle endpoint (``auvtrack serve``, started with
        the scenario's initial state and ``dt``): the MAVLink link stands for
        ``thrusters + plant`` and the run's ``feedback`` is ``"sitl"``.
    link_options : dict, optional
        Passed to :func:`~auvtrack.links.mavlink_link`.

    Returns
    -------
    Run
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    dt = sc.Ts if dt is None else float(dt)
    T = sc.duration if duration is None else float(duration)
    gains = sc.gains if gains is None else gains
    built = build_loop(sc, controller, dt=dt, zero_s=zero_s, gains=gains, feedback=feedback,
                       estimator_kind=estimator_kind, seed=seed, link_address=link_address,
                       link_options=link_options)
    loop, x0, ctrl, vehicle, link_block = built.system, built.x0, built.controller, built.vehicle, built.link

    step = dt if dt > 0 else sc.Ts
    t = np.arange(0.0, T + step / 2, step)
    start = time.perf_counter()
    compile_s = 0.0
    if dt > 0:
        try:
            resp = fused_response(loop, t, x0, progress=progress)
            compile_s = resp.compile_s
        finally:
            if link_block is not None:
                link_block.link.close()
    else:
        resp = continuous_response(loop, t, x0, rtol=rtol, atol=atol)
    wall = time.perf_counter() - start - compile_s      # the simulation's, not numba's

    labels = loop.output_labels
    names = ["eta", "nu", "eta_d", "eta_d_dot", "tau_c", "u", "tau", "tau_d"]
    if feedback != "truth":
        names += ["eta_m", "nu_m", "eta_hat", "nu_hat"]
    present = {lab.split("[")[0] for lab in labels}
    sig = {name: _signal(resp.outputs, labels, name) for name in names if name in present}
    xs = np.asarray(resp.states)
    xc = xs[[i for i, lab in enumerate(loop.state_labels) if lab.startswith("controller")]]
    sig["z_eta"], sig["z_nu"], sig["lam"] = xc[:6], xc[6:12], xc[12:15]
    law = ctrl.law
    nt = np.empty((6, t.size))
    for k in range(t.size):  # eq. (36) from the logged signals
        nt[:, k] = sig["nu"][:, k] - law.nu_c(sig["eta"][:, k], sig["eta_d"][:, k], sig["eta_d_dot"][:, k],
                                              sig["z_eta"][:, k])
    s = sig["z_nu"] + law.K3[:, None] * spow(nt, law.gains.q1, law.gains.q2)   # (37)
    sig["nu_tilde"], sig["s"] = nt, s
    if link_block is not None:
        feedback = "sitl"
        options_link = dict(link_block.link.stats)
    else:
        options_link = {}
    return Run(scenario=sc.name, controller=controller, feedback=feedback, dt=dt, t=t, signals=sig,
               u_max=vehicle.u_max, u_min=vehicle.u_min, wall_s=wall, compile_s=compile_s,
               options={"zero_s": zero_s, "leakage": gains.leakage, "deadzone": gains.deadzone,
                        "sigma": gains.sigma, **({"link": options_link} if options_link else {})})


def settle_time(t, err, band):
    """Time after which ``err`` stays below ``band`` (s); None if it is not below at the end."""
    above = np.flatnonzero(err >= band)
    if above.size == 0:
        return float(t[0])
    if above[-1] == t.size - 1:
        return None
    return float(t[above[-1] + 1])


def _rms(x):
    return float(np.sqrt(np.mean(x**2)))


def _split_rms(err):
    """RMS of the norm of the first and of the last three rows, NaN samples left out per channel."""
    ms = np.array([np.nanmean(row**2) if np.any(np.isfinite(row)) else np.nan for row in err])
    return [float(np.sqrt(np.nansum(ms[:3]))), float(np.sqrt(np.nansum(ms[3:])))]


def _estimation_metrics(t, sig, after):
    """Estimate and measurement against truth after ``after`` s: ``[position m, attitude rad]``
    for eta, ``[linear m/s, angular rad/s]`` for nu; measurements over the samples that exist."""
    from .blocks.sensors import wrap_angle

    keep = t >= after - 1e-9

    def err(a, b, angles):
        e = (a - b)[:, keep]
        if angles:
            e[3:6] = wrap_angle(e[3:6])
        return e

    return {
        "est_rms_eta": _split_rms(err(sig["eta_hat"], sig["eta"], True)),
        "est_rms_nu": _split_rms(err(sig["nu_hat"], sig["nu"], False)),
        "meas_rms_eta": _split_rms(err(sig["eta_m"], sig["eta"], True)),
        "meas_rms_nu": _split_rms(err(sig["nu_m"], sig["nu"], False)),
    }


def compute_metrics(r, steady_from=50.0, sat_after=10.0):
    """The metrics of ``metrics.json`` for one run (issue 3, item 4).

    Per sample the Euclidean norms of the position error ``eta~[0:3]``, the attitude error
    ``eta~[3:6]`` and the velocity error ``nu~`` (eq. 36); ``*_rms_ss`` is the RMS of a norm
    over ``t >= steady_from``, ``*_max_ss`` its maximum there.

    Parameters
    ----------
    r : Run
    steady_from : float
        Start of the steady state (s).
    sat_after : float
        Saturation is counted after this time (s).

    Returns
    -------
    dict
    """
    t, sig = r.t, r.signals
    e = sig["eta"] - sig["eta_d"]
    pos, att = np.linalg.norm(e[:3], axis=0), np.linalg.norm(e[3:], axis=0)
    vel = np.linalg.norm(sig["nu_tilde"], axis=0)
    ss = t >= steady_from - 1e-9
    u = sig["u"]
    at_limit = np.any((u >= r.u_max[:, None] - 1e-9) | (u <= r.u_min[:, None] + 1e-9), axis=0)
    after = t >= sat_after - 1e-9
    duration = t[-1] - t[0]
    tv = np.abs(np.diff(u, axis=1))
    sat_times = t[at_limit]

    def clean(x):
        return None if x is None or not math.isfinite(x) else x

    return {
        "scenario": r.scenario,
        "controller": r.controller,
        "feedback": r.feedback,
        "dt": r.dt,
        "settle_5cm_s": settle_time(t, pos, 0.05),
        "settle_2cm_s": settle_time(t, pos, 0.02),
        "pos_rms_ss_m": clean(_rms(pos[ss])) if ss.any() else None,
        "pos_max_ss_m": clean(float(pos[ss].max())) if ss.any() else None,
        "att_rms_ss_rad": clean(_rms(att[ss])) if ss.any() else None,
        "vel_rms_ss": clean(_rms(vel[ss])) if ss.any() else None,
        "sat_fraction_after_10s": float(at_limit[after].mean()) if after.any() else 0.0,
        "last_saturation_s": float(sat_times[-1]) if sat_times.size else None,
        "thrust_tv_per_s": float(tv.sum() / duration),
        "thrust_tv_per_s_after_10s": float(tv[:, after[1:]].sum() / (t[-1] - sat_after)) if t[-1] > sat_after else None,
        "lam_final": sig["lam"][:, -1].tolist(),
        **(_estimation_metrics(t, sig, sat_after) if "eta_hat" in sig else {}),
        "wall_s": r.wall_s,
        "compile_s": r.compile_s,
        **{k: v for k, v in r.options.items()},
    }
