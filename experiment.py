"""Run one closed-loop experiment and measure it (the metrics of ``metrics.json``)."""

import dataclasses
import math
import time

import numpy as np

from .blocks import CONTROLLERS, closed_loop, controller_state0, initial_state
from .blocks.reference import reference_block
from .plant import load_vehicle
from .scenarios import get_scenario
from .stepper import continuous_response, fused_response

__all__ = ["Run", "run", "compute_metrics", "settle_time"]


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
    options : dict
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


def _signal(resp, labels, name):
    idx = [i for i, lab in enumerate(labels) if lab.split("[")[0] == name]
    return np.asarray(resp)[idx]


def run(scenario="line", controller="anitsmc", dt=None, duration=None, zero_s=False, gains=None,
        progress=None, rtol=1e-6, atol=1e-8):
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

    Returns
    -------
    Run
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose one of {sorted(CONTROLLERS)}")
    dt = sc.Ts if dt is None else float(dt)
    T = sc.duration if duration is None else float(duration)
    gains = sc.gains if gains is None else gains
    vehicle = load_vehicle(sc.vehicle)
    ctrl = CONTROLLERS[controller](vehicle.scaled(sc.model_factor), gains, dt=dt)
    ref = reference_block(sc.trajectory, dt=dt)
    loop = closed_loop(vehicle, ctrl, ref, dt=dt, disturbance=sc.disturbance, substeps=sc.substeps)
    eta0, nu0 = np.array(sc.eta0, float), np.array(sc.nu0, float)
    r0 = sc.trajectory(0.0)
    xc0 = controller_state0(ctrl.law, eta0, nu0, r0[0], r0[1], zero_s=zero_s)
    x0 = initial_state(loop, plant=np.concatenate((eta0, nu0)), controller=xc0)

    step = dt if dt > 0 else sc.Ts
    t = np.arange(0.0, T + step / 2, step)
    start = time.perf_counter()
    if dt > 0:
        resp = fused_response(loop, t, x0, progress=progress)
    else:
        resp = continuous_response(loop, t, x0, rtol=rtol, atol=atol)
    wall = time.perf_counter() - start

    labels = loop.output_labels
    sig = {name: _signal(resp.outputs, labels, name)
           for name in ("eta", "nu", "eta_d", "eta_d_dot", "tau_c", "u", "tau", "tau_d")}
    xs = np.asarray(resp.states)
    xc = xs[[i for i, lab in enumerate(loop.state_labels) if lab.startswith("controller")]]
    sig["z_eta"], sig["z_nu"], sig["lam"] = xc[:6], xc[6:12], xc[12:15]
    law = ctrl.law
    nt = np.empty((6, t.size))
    s = np.empty((6, t.size))
    for k in range(t.size):  # eqs. (36), (37) from the logged signals
        _, nu_c, _ = law.virtual_velocity(sig["eta"][:, k], sig["nu"][:, k], sig["eta_d"][:, k],
                                          sig["eta_d_dot"][:, k], np.zeros(6), sig["z_eta"][:, k])
        nt[:, k] = sig["nu"][:, k] - nu_c
    from .blocks.controller import spow
    s = sig["z_nu"] + law.K3[:, None] * spow(nt, gains.q1 if controller == "anitsmc" else 1,
                                              gains.q2 if controller == "anitsmc" else 1)
    sig["nu_tilde"], sig["s"] = nt, s
    return Run(scenario=sc.name, controller=controller, feedback="truth", dt=dt, t=t, signals=sig,
               u_max=vehicle.u_max, u_min=vehicle.u_min, wall_s=wall,
               options={"zero_s": zero_s, "leakage": gains.leakage, "deadzone": gains.deadzone,
                        "sigma": gains.sigma})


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
        "thrust_tv_per_s_after_10s": float(tv[:, after[1:]].sum() / (t[-1] - sat_after)) if after.any() else None,
        "lam_final": sig["lam"][:, -1].tolist(),
        "wall_s": r.wall_s,
        **{k: v for k, v in r.options.items()},
    }
