"""Swap the controller and nothing else: ANITSMC against APISM on the paper's helix.

closed_loop() builds Fig. 2 around whatever controller block it is given; the table
auvtrack.CONTROLLERS names the two of the paper. Run: python examples/controller_swap.py
"""

import numpy as np

import auvtrack
from auvtrack.sim import simulate


def main(duration=30.0, Ts=0.01):
    odin = auvtrack.load_vehicle("odin")
    helix_gains = auvtrack.Gains(K2=(0.1, 0.1, 0.01, 0.5, 0.5, 0.5))   # Section 5's helix K2
    eta0, nu0 = np.array([0.4, 1.3, 0.6, 0.1, 0.0, 0.2]), np.zeros(6)
    t = np.arange(0, duration + Ts / 2, Ts)
    results = {}
    for name, factory in auvtrack.CONTROLLERS.items():
        ref = auvtrack.reference.helix(dt=Ts)
        ctrl = factory(odin.scaled(0.8), helix_gains, dt=Ts)
        loop = auvtrack.closed_loop(odin, ctrl, ref, dt=Ts)
        r0 = ref.parameters["trajectory"](0.0)
        x0 = auvtrack.initial_state(loop, plant=np.r_[eta0, nu0],
                                    controller=auvtrack.controller_state0(ctrl.parameters["law"], eta0, nu0, r0[0], r0[1]))
        res = simulate(loop, t, 0, x0, method="stepper")          # same result as ct.input_output_response, faster
        eta = res.outputs[:6]
        eta_d = res.outputs[12:18]
        err = np.linalg.norm(eta[:3] - eta_d[:3], axis=0)
        results[name] = err
        print(f"{name:8s} position error RMS over the last 10 s: {np.sqrt(np.mean(err[t >= t[-1] - 10] ** 2)) * 100:.2f} cm")
    return t, results


if __name__ == "__main__":
    main()
