"""
Software in the loop, with a ground station watching
====================================================

The same controller flies a simulated vehicle over MAVLink. ``auvtrack serve`` (started here as
a process on a free loopback port) runs the thrusters, the plant and the disturbance; the
MAVLink link block stands where ``thrusters + plant`` stand in the diagram. A ground station
(here pymavlink, as MAVProxy and QGroundControl use it) listens where the vehicle streams its
telemetry, and reads a parameter. Everything stays on 127.0.0.1 and stops by itself.

Run it: ``python docs/tutorials/sitl_ground_station.py``.
"""

import socket
import time

import matplotlib.pyplot as plt
import numpy as np

from auvtrack.apps.sitl import start_endpoint, stop_endpoint
from auvtrack.experiments import run
from auvtrack.links.messages import mavlink, new_mavlink


class Station:
    """A minimal ground station: a UDP socket on 127.0.0.1 and a MAVLink 2 codec (system 255)."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = new_mavlink(255, 190)
        self.vehicle = None                        # the address the vehicle streams from

    def receive(self, kind, timeout):
        """The next message of type ``kind``, or None after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                data, self.vehicle = self.sock.recvfrom(65536)
            except TimeoutError:
                return None
            try:
                msgs = self.mav.parse_buffer(data) or []
            except mavlink.MAVError:
                continue
            for msg in msgs:
                if msg.get_type() == kind:
                    return msg
        return None

    def send(self, msg):
        """Send a message to the vehicle (after it has been heard)."""
        self.sock.sendto(msg.pack(self.mav), self.vehicle)

    def close(self):
        self.sock.close()


def main(duration=10.0):
    """Fly the line over the link for ``duration`` s; return the run and what the station saw."""
    station = Station()
    proc, address = start_endpoint("line", extra_args=["--out", f"udp:127.0.0.1:{station.port}"])
    seen = {}
    try:
        beat = station.receive("HEARTBEAT", timeout=10.0)
        seen["heartbeat"] = None if beat is None else mavlink.enums["MAV_TYPE"][beat.type].name
        if beat is not None:
            station.send(station.mav.param_request_read_encode(1, 1, b"VEH_MASS", -1))
        param = station.receive("PARAM_VALUE", timeout=5.0)
        seen["VEH_MASS"] = None if param is None else param.param_value
        print(f"ground station: vehicle type {seen['heartbeat']}, VEH_MASS = {seen['VEH_MASS']} kg")
        # lockstep, as fast as the loop goes; a patient link (10 s) for a machine under load
        r = run("line", "anitsmc", duration=duration, link_address=address, link_options={"give_up_s": 10.0})
        deadline, attitudes = time.monotonic() + 2.0, 0
        while time.monotonic() < deadline and station.receive("ATTITUDE", timeout=0.2):
            attitudes += 1
        seen["attitude_messages"] = attitudes
    finally:
        summary, _ = stop_endpoint(proc, timeout=30.0)
        station.close()
    err = np.linalg.norm(r.signals["eta"][:3] - r.signals["eta_d"][:3], axis=0)
    print(f"over the link: {r.t.size} steps, position error {err[-1] * 100:.2f} cm at t = {r.t[-1]:.0f} s; "
          f"the endpoint served {summary.get('sessions_started', 0)} session(s)")
    return r, seen, summary


# %%
# The run over the link tracks as the run in one process does (up to the wire's float32
# rounding):

if __name__ == "__main__":
    r, seen, summary = main()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(r.t, np.linalg.norm(r.signals["eta"][:3] - r.signals["eta_d"][:3], axis=0))
    ax.set_xlabel("vehicle time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("ANITSMC over MAVLink (lockstep)")
    ax.grid(True, which="both", alpha=0.3)
    plt.show()
