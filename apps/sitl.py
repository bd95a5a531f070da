"""``auvtrack sitl``: the controller in this process, the vehicle behind MAVLink in another."""

import json
import select
import subprocess
import sys
from pathlib import Path

from ..experiments import compute_metrics, get_scenario, run
from ..links import LinkError
from ..links.messages import load_signing_key
from .outputs import check_writable, read_records, write_json

__all__ = ["sitl", "start_endpoint"]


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
    cmd = [sys.executable, "-m", "auvtrack", "serve", "--vehicle", sc.vehicle, "--mode", mode, "--port", "0",
           "--dt", repr(sc.Ts), "--eta0", ",".join(repr(v) for v in sc.eta0), *extra_args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], timeout)     # never wait forever for a line
    line = proc.stdout.readline() if ready else f"(nothing within {timeout:g} s)"
    if not line.startswith("listening on"):
        proc.kill()
        err = proc.stderr.read()
        raise RuntimeError(f"the vehicle endpoint did not start: {line.strip()} {err.strip()}")
    port = int(line.split()[2].rsplit(":", 1)[1])
    return proc, f"udpout:127.0.0.1:{port}"


def stop_endpoint(proc, timeout=5.0):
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


def sitl(scenario="line", controller="anitsmc", address=None, out="results", duration=None, signing_key_file=None,
         mode="lockstep", stream=sys.stderr):
    """Run one scenario over the link and append its record to ``out/metrics.json``.

    Parameters
    ----------
    scenario, controller : str
    address : str, optional
        ``udpout:HOST:PORT`` of a running endpoint; None starts one (and stops it after).
    out : path
        Output folder; checked (writable, any ``metrics.json`` there a list of records) before
        anything runs.
    duration : float, optional
        Simulated seconds (default: the scenario's).
    signing_key_file : path, optional
        MAVLink 2 signing key file: the link signs and accepts only signed frames (and the
        endpoint started here requires them).
    mode : {"lockstep", "realtime"}
        Lockstep runs as fast as the loop goes; real time takes the scenario's duration in wall
        time, the controller sampling the vehicle's clock.
    stream : file
        Progress and the closing line.

    Returns
    -------
    dict
        The record appended.

    Raises
    ------
    LinkError
        When the endpoint cannot serve the run; the record of what was measured up to then,
        ``"complete": false``, is appended first.
    """
    path = check_writable(Path(out) / "metrics.json")
    records = read_records(path)                       # a corrupt file is named now, not after the run
    key = load_signing_key(signing_key_file) if signing_key_file else None
    proc = None
    if address is None:
        proc, address = start_endpoint(scenario, mode=mode,
                                       extra_args=["--signing-key", str(signing_key_file)] if key else ())
    options = {"mode": mode, **({"signing_key": key} if key else {})}
    try:
        print(f"auvtrack sitl: {scenario} / {controller} against the vehicle at {address}", file=stream, flush=True)
        try:
            r = run(scenario, controller, duration=duration, link_address=address, link_options=options,
                    progress=lambda k, n: print(f"\r  step {k}/{n}", end="", file=stream, flush=True))
        except LinkError as exc:
            print(file=stream)
            records.append({"scenario": scenario, "controller": controller, "variant": "sitl", "complete": False,
                            "error": str(exc), "endpoint_address": address, "vehicle_time_s": exc.vehicle_time})
            write_json(path, records)
            raise
        print(file=stream)
    finally:
        summary, code = stop_endpoint(proc) if proc is not None else ({}, 0)
    m = compute_metrics(r)
    link = r.options["link"]
    m.update({"variant": "sitl", "link_mode": mode, "complete": True, "link_steps": link["steps"],
              "link_retransmissions": link["retransmissions"], "link_ignored": link["ignored"],
              "link_steps_per_s": link["steps"] / r.wall_s, "endpoint": summary})
    records.append(m)
    write_json(path, records)
    print(f"  {link['steps']} steps, {m['link_steps_per_s']:.0f} steps/s, {link['retransmissions']} retransmissions; "
          f"endpoint rejected {summary.get('rejected', '?')}; appended to {path}", file=stream)
    return m
