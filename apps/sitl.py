"""``auvtrack sitl``: the controller in this process, the vehicle behind MAVLink in another."""

import json
import math
import select
import subprocess
import sys
from pathlib import Path

from ..experiments import compute_metrics, get_scenario, run, scenario_for
from ..experiments.best_gains import load_best, read_best
from ..links import LinkError
from ..links.messages import load_signing_key
from ..plant.disturbances import DISTURBANCES
from .outputs import check_writable, read_records, write_json

__all__ = ["sitl", "sitl_record", "check_duration", "start_endpoint", "stop_endpoint"]


def start_endpoint(scenario, mode="lockstep", extra_args=(), timeout=120.0):
    """Start ``auvtrack serve`` for a scenario on a free loopback port.

    Parameters
    ----------
    scenario : str or Scenario
    mode : {"lockstep", "realtime"}
    extra_args : sequence of str
        More ``auvtrack serve`` options.
    timeout : float
        Seconds to wait for it to listen. The endpoint compiles its physics before it
        listens; on a fresh installation (no numba cache yet) that takes tens of seconds.

    Returns
    -------
    (subprocess.Popen, str)
        The process and its ``udpout:127.0.0.1:PORT`` address.

    Raises
    ------
    RuntimeError
        If it exits or does not listen within ``timeout`` (it is killed then).
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    disturbance = next((name for name, f in DISTURBANCES.items() if f is sc.disturbance), None)
    if disturbance is None:
        raise ValueError(f"scenario {sc.name!r}: its disturbance is none that auvtrack serve applies "
                         f"({', '.join(sorted(DISTURBANCES))})")
    cmd = [sys.executable, "-m", "auvtrack", "serve", "--vehicle", sc.vehicle, "--mode", mode, "--port", "0",
           "--dt", repr(sc.Ts), "--eta0", ",".join(repr(v) for v in sc.eta0), "--disturbance", disturbance,
           *extra_args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], timeout)     # never wait forever for a line
    line = proc.stdout.readline() if ready else f"(nothing within {timeout:g} s)"
    if not line.startswith("listening on"):
        proc.kill()
        err = proc.stderr.read()
        raise RuntimeError(f"the vehicle endpoint did not start: {line.strip()} {err.strip()}")
    port = int(line.split()[2].rsplit(":", 1)[1])
    return proc, f"udpout:127.0.0.1:{port}"


def stop_endpoint(proc, timeout=20.0):
    """SIGTERM, wait, and return the endpoint's summary (dict) and its exit code."""
    proc.terminate()
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    summary = {}
    for line in out.splitlines():
        if line.startswith("stopped: "):
            summary = json.loads(line[len("stopped: "):])
    return summary, proc.returncode


def check_duration(scenario, duration):
    """The run length of ``sitl`` (s): ``duration``, or the scenario's if None.

    Raises
    ------
    ValueError
        For a duration that is not finite or is shorter than one of the scenario's steps.
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if duration is None:
        return float(sc.duration)
    value = float(duration)
    if not math.isfinite(value):
        raise ValueError(f"duration {duration!r} is not a finite number of seconds; give --duration {sc.Ts:g} or more")
    if value < sc.Ts:
        raise ValueError(f"duration {value:g} s is shorter than one step of scenario {sc.name!r} (dt = {sc.Ts:g} s); "
                         f"give --duration {sc.Ts:g} or more")
    return value


def sitl_record(scenario, controller, mode, address, endpoint, r=None, error=None, vehicle_time=None,
                gains_file=None, vehicle=None, protocol="auvtrack", command=None):
    """The record of one ``sitl`` run (one JSON object of ``sitl.json``).

    Parameters
    ----------
    scenario, controller, mode, address : str
        What ran, the link's mode and the endpoint's ``udpout:HOST:PORT``.
    endpoint : dict
        The endpoint's summary when ``sitl`` started it, else ``{}``.
    r : Run, optional
        The run, if it reached its end.
    error : str, optional
        Why it did not (:class:`~auvtrack.links.LinkError`'s message).
    vehicle_time : float, optional
        The last vehicle time the link received (s), if it did not.
    gains_file : str, optional
        The ``best.toml`` whose gains the controller flew.
    vehicle : str, optional
        The vehicle flown.
    protocol : {"auvtrack", "ardusub"}
        The link's protocol.
    command : {"wrench", "thrusters"}, optional
        What the ArduSub profile sent (None for the auvtrack protocol).

    Returns
    -------
    dict
        Every record has these fields:

        ======================= ===================================================================
        field                   meaning
        ======================= ===================================================================
        scenario, controller    what ran
        gains_file              the ``best.toml`` whose gains the controller flew (null: its
                                default gains)
        vehicle                 the vehicle flown
        link_protocol           ``"auvtrack"`` (HIL_ACTUATOR_CONTROLS and ODOMETRY) or
                                ``"ardusub"`` (ArduSub's messages: :func:`~auvtrack.links.ardusub_link`)
        link_command            the ArduSub profile's command, ``"wrench"`` (pilot axes) or
                                ``"thrusters"`` (RC passthrough); null for the auvtrack protocol
        variant                 ``"sitl"``
        link_mode               ``"lockstep"`` or ``"realtime"``
        complete                true when the run reached its end and the vehicle applied the
                                link's commands throughout, as far as it said: no refusal, no
                                mode other than EXTERNAL, no warning (a failsafe)
        error                   why it is not complete (null when it is)
        endpoint_address        ``udpout:HOST:PORT`` of the vehicle
        endpoint                the endpoint's summary when ``sitl`` started it, else ``{}``:
                                datagrams ``received``; ``applied``, ``repeated`` (a command
                                again, its reply lost) and ``rejected`` commands, the latter by
                                reason (``rejected_by_reason``); ``hello`` (HEARTBEATs
                                answered), ``armed``, ``disarmed``, ``acked``, ``answered``,
                                ``piloted``; ``sessions_started``, ``sessions_ended`` (by
                                reason), ``resets``, ``vehicle_time_s``, ``physics_steps``,
                                ``published`` (ODOMETRY), ``sent_by_message``, ``peers``,
                                ``session_active``, ``flight_mode``
        vehicle_time_s          the last vehicle time the link received (s; null: none)
        vehicle_warnings        ``[t_s, text]`` of each STATUSTEXT warning during the run (``t_s``
                                the last vehicle time received before it, s)
        ======================= ===================================================================

        A run that reached its end has the link's counts (:attr:`MavlinkLink.stats
        <auvtrack.links.MavlinkLink>`) and the run's metrics as well:

        =========================== ===============================================================
        field                       meaning
        =========================== ===============================================================
        link_steps                  commands answered (one per sample)
        link_retransmissions        datagrams sent again: the arming and the mode command whose
                                    answer had not come within 0.25 s, thruster commands whose
                                    ODOMETRY had not come within 20 ms (lockstep)
        link_keepalives             HEARTBEATs the link sent to keep its session alive between
                                    arming and the first step (while the loop was compiled)
        link_ignored                datagrams received that were not a valid frame of the
                                    vehicle's (a stranger's, a forgery, garbage)
        link_unawaited              the vehicle's frames that no exchange waited for: HEARTBEATs,
                                    STATUSTEXTs, COMMAND_ACKs, ground-station telemetry before the
                                    first command, the answers to keep-alives, ODOMETRY of another
                                    time (a repeat, or a realtime state older than the newest)
        link_wait_s                 wall time spent waiting for the vehicle in the steps (s)
        link_steps_per_s            ``link_steps / wall_s``
        feedback, dt                ``"sitl"``, the sample time (s)
        settle_5cm_s, settle_2cm_s  time after which the position error norm stays below 5 cm,
                                    2 cm (s; null: not below at the end)
        pos_rms_ss_m, pos_max_ss_m  RMS and maximum of the position error norm from t = 50 s (m;
                                    null for a shorter run)
        att_rms_ss_rad              RMS of the attitude error norm from t = 50 s (rad)
        vel_rms_ss                  RMS of the velocity error norm (eq. 36) from t = 50 s (m/s and
                                    rad/s in one norm)
        sat_fraction_after_10s      the share of samples from t = 10 s with a thruster at its limit
        last_saturation_s           the last time a thruster was at its limit (s; null: never)
        thrust_tv_per_s             total variation of the thrust commands per second (N/s)
        thrust_tv_per_s_after_10s   the same from t = 10 s (N/s)
        lam_final                   the adaptive gains at the end
        duration_s, wall_s          simulated and wall time of the run (s)
        compile_s, method           compile time (s) and the simulation method
        zero_s, leakage, deadzone,  the controller's options (:class:`~auvtrack.blocks.Gains`)
        sigma, allocation           and the allocation
        =========================== ===============================================================
    """
    record = {"scenario": scenario, "controller": controller, "gains_file": gains_file, "variant": "sitl",
              "vehicle": vehicle, "link_protocol": protocol, "link_command": command, "link_mode": mode,
              "complete": False, "error": error, "endpoint_address": address, "endpoint": endpoint,
              "vehicle_time_s": vehicle_time, "vehicle_warnings": []}
    if r is None:
        return record
    metrics = compute_metrics(r)
    metrics.pop("link", None)
    link, warnings = r.options["link"], r.options["link"]["warnings"]
    record.update(metrics)
    record.update({"vehicle_time_s": link["vehicle_time_s"],
                   "vehicle_warnings": [list(w) for w in warnings],
                   "link_steps": link["steps"], "link_retransmissions": link["retransmissions"],
                   "link_keepalives": link["keepalives"], "link_ignored": link["ignored"],
                   "link_unawaited": link["unawaited"], "link_wait_s": link["wall_s"],
                   "link_steps_per_s": link["steps"] / r.wall_s if r.wall_s > 0 else None})
    if warnings:
        said = [f"{text} (t = {t:.3f} s)" if t is not None else text for t, text in warnings[:3]]
        more = f"; and {len(warnings) - 3} more" if len(warnings) > 3 else ""
        record["error"] = "the vehicle warned during the run: " + "; ".join(said) + more
    else:
        record["complete"] = True
    return record


def _endpoint_line(summary, started_here, address):
    if not started_here:
        return f"the endpoint at {address} was not started here: its counts are in its own summary"
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(summary.get("rejected_by_reason", {}).items()))
    return (f"endpoint: {summary.get('applied', 0)} applied, {summary.get('rejected', 0)} rejected"
            + (f" ({reasons})" if reasons else ""))


def sitl(scenario="line", controller="anitsmc", address=None, out="results", duration=None, signing_key_file=None,
         mode="lockstep", json_path=None, stream=None, gains_file=None, vehicle=None, protocol="auvtrack",
         command="wrench"):
    """Run one scenario over the link and append its record to ``out/sitl.json``.

    Parameters
    ----------
    scenario, controller : str
    address : str, optional
        ``udpout:HOST:PORT`` of a running endpoint; None starts one (and stops it after).
    out : path
        Output folder of ``sitl.json``.
    duration : float, optional
        Simulated seconds (default: the scenario's); at least one of its steps.
    signing_key_file : path, optional
        MAVLink 2 signing key file: the link signs and accepts only signed frames (and the
        endpoint started here requires them).
    mode : {"lockstep", "realtime"}
        Lockstep runs as fast as the loop goes; real time takes the scenario's duration in wall
        time, the controller sampling the vehicle's clock.
    json_path : path, optional
        The records' file instead of ``out/sitl.json``; checked (writable, a list of records if
        it exists) before anything runs.
    stream : file, optional
        Progress and the closing line (default ``sys.stderr``).
    gains_file : path, optional
        A ``best.toml`` of ``auvtrack tune`` (or its folder): the controller flies its gains,
        for this scenario's model; it must have been tuned for ``controller``.
    vehicle : str, optional
        A vehicle's name or file: it flies the scenario (its own version of it, if it has one:
        :func:`~auvtrack.experiments.scenario_for`); None: the scenario's vehicle.
    protocol : {"auvtrack", "ardusub"}
        The link's protocol: auvtrack's own, or ArduSub's messages (the endpoint started here
        then runs ``--firmware ardusub``).
    command : {"wrench", "thrusters"}
        ``protocol="ardusub"``: the controller's wrench as pilot axes, or the allocator's thrust
        as passthrough PWM (an endpoint started here has its ``SERVOn_FUNCTION`` set to RC
        passthrough by the link; a vehicle at ``address`` must have them set already).

    Returns
    -------
    dict
        The record appended (:func:`sitl_record`); ``record["complete"]`` is false when the
        vehicle warned during the run (``record["error"]`` says what).

    Raises
    ------
    ValueError
        For a duration shorter than one step, an output file that cannot be written, or a
        gains file that is not a ``best.toml`` of ``controller``.
    LinkError
        When the endpoint cannot serve the run (gone, busy, refusing, in a mode in which it
        does not apply the link's thrust); the record of what was known then is appended first.
    """
    stream = sys.stderr if stream is None else stream
    sc = scenario_for(scenario, vehicle)
    scenario = sc.name
    duration = check_duration(sc, duration)
    path = check_writable(Path(json_path) if json_path is not None else Path(out) / "sitl.json")
    records = read_records(path)                       # a corrupt file is named now, not after the run
    key = load_signing_key(signing_key_file) if signing_key_file else None
    gains = None
    if gains_file is not None:
        gains_file = str(gains_file)
        tuned_for = read_best(gains_file)["controller"]
        if tuned_for != controller:
            raise ValueError(f"{gains_file}: gains tuned for {tuned_for}, not {controller}: pass --controller "
                             f"{tuned_for}, or the best.toml of a study of {controller}")
        gains = load_best(gains_file, scenario)
    proc, started_here = None, address is None
    if started_here:
        extra = (["--signing-key", str(signing_key_file)] if key else []) + (
            ["--firmware", "ardusub"] if protocol == "ardusub" else [])
        proc, address = start_endpoint(sc, mode=mode, extra_args=extra)
    options = {"mode": mode, "protocol": protocol, **({"signing_key": key} if key else {})}
    if protocol == "ardusub":
        options.update(command=command, set_passthrough=started_here)
    else:
        command = None
    about = {"vehicle": sc.vehicle, "protocol": protocol, "command": command}
    summary = {}
    try:
        print(f"auvtrack sitl: {scenario} / {controller} against the vehicle at {address}", file=stream, flush=True)
        try:
            r = run(sc, controller, duration=duration, gains=gains, link_address=address, link_options=options,
                    progress=lambda k, n: print(f"\r  step {k}/{n}", end="", file=stream, flush=True))
        except LinkError as exc:
            print(file=stream)
            if proc is not None:
                summary, _ = stop_endpoint(proc)
                proc = None
            records.append(sitl_record(scenario, controller, mode, address, summary, error=str(exc),
                                       vehicle_time=exc.vehicle_time, gains_file=gains_file, **about))
            write_json(path, records)
            raise
        print(file=stream)
    finally:
        if proc is not None:
            summary, _ = stop_endpoint(proc)
    record = sitl_record(scenario, controller, mode, address, summary, r=r, gains_file=gains_file, **about)
    records.append(record)
    write_json(path, records)
    print(f"  {record['link_steps']} steps, {record['link_steps_per_s'] or 0:.0f} steps/s, "
          f"{record['link_retransmissions']} retransmissions; {_endpoint_line(summary, started_here, address)}"
          f"; appended to {path}", file=stream)
    if not record["complete"]:
        print(f"auvtrack sitl: not complete: {record['error']}", file=stream)
    return record
