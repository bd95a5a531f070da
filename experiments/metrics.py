"""The metrics of ``metrics.json`` for one run: settling, steady-state errors, saturation,
thrust variation, estimation errors.
"""

import math

import numpy as np
from scipy.stats import chi2

from ..blocks.navigation.ins import (
    AIDING_CHANNELS,
    aiding_of,
    gate_threshold,
    ins_logged_states,
    rotation_vector_between,
)
from ..core.angles import wrap_angle
from ..plant.kinematics import J1
from ..plant.quaternion import quaternion_from_euler

__all__ = ["compute_metrics", "settle_time", "nees_series", "sensor_fault_metrics"]


def settle_time(t, err, band):
    """Time after which ``err`` stays below ``band`` (s); None if it is not below at the end.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times (s).
    err : ndarray, shape (N,)
        The error norm at those times.
    band : float
        The band, in the error's unit.
    """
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
    for eta, ``[linear m/s, angular rad/s]`` for nu; measurements over the samples that exist.
    """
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


def _tracking_split(sig, keep):
    """The position tracking error over ``keep`` split at the estimate the controller reads:
    ``eta - eta_d = (eta - eta_hat) + (eta_hat - eta_d)``, the navigation error and the
    controller's error against its estimate.

    Returns ``est_pos_rms_ss_m`` and ``ctl_pos_rms_ss_m``, the RMS norms of the two (m), and
    ``nav_ctl_correlation_ss``, their correlation ``mean(nav . ctl) / (RMS nav RMS ctl)``: 0 when
    the controller's error is independent of the navigation error, and then the tracking RMS is
    ``sqrt(est^2 + ctl^2)``. Samples without an estimate (NaN) are left out.
    """
    nav = (sig["eta"] - sig["eta_hat"])[:3, keep]
    ctl = (sig["eta_hat"] - sig["eta_d"])[:3, keep]
    ok = np.all(np.isfinite(nav), axis=0)
    if not ok.any():
        return {"est_pos_rms_ss_m": None, "ctl_pos_rms_ss_m": None, "nav_ctl_correlation_ss": None}
    nav, ctl = nav[:, ok], ctl[:, ok]
    nn, cc = float(np.mean(np.sum(nav**2, axis=0))), float(np.mean(np.sum(ctl**2, axis=0)))
    cross = float(np.mean(np.sum(nav * ctl, axis=0)))
    return {"est_pos_rms_ss_m": math.sqrt(nn), "ctl_pos_rms_ss_m": math.sqrt(cc),
            "nav_ctl_correlation_ss": cross / math.sqrt(nn * cc) if nn > 0 and cc > 0 else None}


def _quaternions(euler):
    return np.array([quaternion_from_euler(*e) for e in euler.T])


def nees_series(sig):
    """The inertial filter's normalised estimation error squared at every sample,
    ``e^T P^-1 e`` with ``e = [dp, dv, dtheta, db_a, db_g]`` its true error (15 degrees of
    freedom; the attitude error in the body frame, as the filter's).

    Parameters
    ----------
    sig : dict
        A run's signals with ``ins_state`` (the filter's states) and ``imu_bias``.

    Returns
    -------
    ndarray, shape (N,)
    """
    x, bias = ins_logged_states(sig["ins_state"]), np.asarray(sig["imu_bias"])
    eta, nu = sig["eta"], sig["nu"]
    q_true = _quaternions(eta[3:6])
    q_hat = x["q"].T / np.linalg.norm(x["q"], axis=0)[:, None]
    dtheta = rotation_vector_between(q_hat, q_true)
    R_true = np.array([J1(*e) for e in eta[3:6].T])
    v_true = np.einsum("kij,jk->ki", R_true, nu[:3])
    e = np.concatenate([eta[:3].T - x["p"].T, v_true - x["v"].T, dtheta, bias[:3].T - x["b_a"].T,
                        bias[3:6].T - x["b_g"].T], axis=1)
    return np.einsum("ki,ki->k", e, np.linalg.solve(x["P"], e[:, :, None])[:, :, 0])


def _nees_metrics(t, sig, after):
    keep = t >= after - 1e-9
    nees = nees_series(sig)[keep]
    n = int(nees.size)
    lo, hi = chi2.ppf([0.025, 0.975], 15)
    return {"nees_mean": float(nees.mean()),
            "nees_interval_95": [float(chi2.ppf(0.025, 15 * n) / n), float(chi2.ppf(0.975, 15 * n) / n)],
            "nees_share_inside_95": float(np.mean((nees >= lo) & (nees <= hi)))}


def sensor_fault_metrics(r, fault, settle_s=10.0, span_s=20.0, reference=None):
    """How the inertial filter of run ``r`` met one sensor fault.

    Estimate errors (norms of the linear-velocity and the position error, against truth) over
    three windows: ``span_s`` before the fault, the fault's window, and ``span_s`` from
    ``settle_s`` after its end; the gate's refusals of the aiding the fault hits, in and outside
    the window; and that aiding's normalised innovation squared (NIS).

    Parameters
    ----------
    r : Run
        A run with the inertial filter (its signals hold ``ins_state``).
    fault : SensorFault
    settle_s, span_s : float
        (s).
    reference : Run, optional
        The same run (same scenario otherwise, same seed) without the fault, or, for an
        outlier, with its samples lost instead: the sensors' noise is a pure function of
        (seed, step), so the two differ by what the fault did to the filter and nothing else.

    Returns
    -------
    dict
        ``aiding`` (``fix``, ``depth``, ``attitude`` or ``dvl``), ``vel_est_rms_{before,during,after}``
        (m/s), ``pos_est_rms_{before,during,after}`` and ``pos_est_max_{during,after}`` (m),
        ``refused_in_window``, ``refused_elsewhere``, ``first_refusal_after_onset_s`` (None if
        none), ``nis_median_before``, ``nis_max_during``, ``nis_gate`` (the gate's threshold,
        the chi-square quantile of the filter's ``gate`` probability), and with a
        ``reference``, ``pos_est_change_max`` (m): the largest difference of the position
        estimate from the reference's, from the fault's onset to the end of the "after"
        window (0 against the lost-sample reference when the filter refused the outlier:
        the two loops are then the same to the bit).
    """
    t, sig = r.t, r.signals
    if reference is not None and (reference.t.shape != t.shape or not np.array_equal(reference.t, t)):
        raise ValueError("sensor_fault_metrics: the reference run has other sample times than the faulty run")
    x = ins_logged_states(sig["ins_state"])
    try:
        aiding = aiding_of(fault.channels)
    except ValueError as err:
        raise ValueError(f"sensor fault ({fault.kind}) hits no single aiding: {err}") from None
    a, b = fault.start, fault.end
    vel = np.linalg.norm(sig["nu_hat"][:3] - sig["nu"][:3], axis=0)
    pos = np.linalg.norm(sig["eta_hat"][:3] - sig["eta"][:3], axis=0)
    windows = {"before": (t >= a - span_s) & (t < a), "during": (t >= a) & (t < b),
               "after": (t >= b + settle_s) & (t < b + settle_s + span_s)}
    refused, nis = x[f"refused_{aiding}"], x[f"nis_{aiding}"]
    # the count a state holds is that of the steps before it: the window's refusals are the
    # increase from its first step to the first step after it
    edge = 1e-9 * (t[1] - t[0])
    i_a, i_b = np.searchsorted(t, a - edge), min(np.searchsorted(t, b - edge), t.size - 1)
    in_window = float(refused[i_b] - refused[i_a])
    rising = np.flatnonzero(np.diff(refused[i_a:]) > 0)
    out = {"fault": fault.kind, "aiding": aiding, "window_s": [a, b],
           "refused_in_window": in_window, "refused_elsewhere": float(refused[-1] - in_window),
           "first_refusal_after_onset_s": float(t[i_a + rising[0]] - a) if rising.size else None,
           "nis_median_before": float(np.median(nis[windows["before"]])),
           "nis_max_during": float(nis[windows["during"]].max()),
           "nis_gate": gate_threshold(r.options["gate"], len(AIDING_CHANNELS[aiding]))}
    for name, keep in windows.items():
        out[f"vel_est_rms_{name}"] = _rms(vel[keep])
        out[f"pos_est_rms_{name}"] = _rms(pos[keep])
    out["pos_est_max_during"] = float(pos[windows["during"]].max())
    out["pos_est_max_after"] = float(pos[(t >= b) & (t < b + settle_s + span_s)].max())
    if reference is not None:
        change = np.linalg.norm(sig["eta_hat"][:3] - reference.signals["eta_hat"][:3], axis=0)
        out["pos_est_change_max"] = float(change[(t >= a - edge) & (t < b + settle_s + span_s)].max())
    return out


def compute_metrics(r, steady_from=50.0, sat_after=10.0):
    """The metrics of ``metrics.json`` for one run.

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
    vel = np.linalg.norm(sig["nu_tilde"], axis=0) if "nu_tilde" in sig else None    # ANITSMC's and APISM's (36)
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
        "vel_rms_ss": clean(_rms(vel[ss])) if ss.any() and vel is not None else None,
        "sat_fraction_after_10s": float(at_limit[after].mean()) if after.any() else 0.0,
        "last_saturation_s": float(sat_times[-1]) if sat_times.size else None,
        "thrust_tv_per_s": float(tv.sum() / duration),
        "thrust_tv_per_s_after_10s": float(tv[:, after[1:]].sum() / (t[-1] - sat_after)) if t[-1] > sat_after else None,
        "lam_final": sig["lam"][:, -1].tolist() if "lam" in sig else None,
        **(_estimation_metrics(t, sig, sat_after) if "eta_hat" in sig else {}),
        **(_tracking_split(sig, ss) if "eta_hat" in sig and ss.any() else {}),
        **(_nees_metrics(t, sig, sat_after) if "ins_state" in sig else {}),
        "duration_s": float(t[-1] - t[0]),
        "wall_s": r.wall_s,
        "compile_s": r.compile_s,
        "method": r.method,
        **{k: v for k, v in r.options.items()},
    }
