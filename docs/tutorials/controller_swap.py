"""
Swap the controller
===================

``auvtrack.closed_loop`` builds Fig. 2 around whatever controller block it is given. The table
``auvtrack.PAPER_CONTROLLERS`` names the paper's two, ANITSMC and its reduced form APISM
(``auvtrack.CONTROLLERS`` adds the baselines, each with gains of its own type); swapping one
for the other changes nothing else in the diagram. Here both fly the paper's helix (eq. 82),
simulated by ``auvtrack.simulate`` (python-control's answer, computed faster).

Run it: ``python docs/tutorials/controller_swap.py``.
"""

import matplotlib.pyplot as plt
import numpy as np

import auvtrack


def main(duration=30.0, Ts=0.01):
    """Fly the helix with each controller; return the time and each one's position error (m)."""
    odin = auvtrack.load_vehicle("odin")
    helix_gains = auvtrack.Gains(K2=(0.1, 0.1, 0.01, 0.5, 0.5, 0.5))   # Section 5's helix K2
    eta0, nu0 = np.array([0.4, 1.3, 0.6, 0.1, 0.0, 0.2]), np.zeros(6)
    t = np.arange(0, duration + Ts / 2, Ts)
    results = {}
    for name, factory in auvtrack.PAPER_CONTROLLERS.items():
        ref = auvtrack.reference.helix(dt=Ts)
        ctrl = factory(odin.scaled(0.8), helix_gains, dt=Ts)
        loop = auvtrack.closed_loop(odin, ctrl, ref, dt=Ts)
        r0 = ref.parameters["trajectory"](0.0)
        x0 = auvtrack.initial_state(loop, plant=np.r_[eta0, nu0],
                                    controller=auvtrack.controller_state0(ctrl.parameters["law"], eta0, nu0,
                                                                          r0[0], r0[1]))
        res = auvtrack.simulate(loop, t, 0, x0, method="stepper")   # input_output_response's answer
        eta, eta_d = res.outputs[:6], res.outputs[12:18]
        err = np.linalg.norm(eta[:3] - eta_d[:3], axis=0)
        results[name] = err
        last = np.sqrt(np.mean(err[t >= t[-1] - 10] ** 2))
        print(f"{name:8s} position error RMS over the last 10 s: {last * 100:.2f} cm")
    return t, results


# %%
# ANITSMC's fractional power ``q1/q2 = 5/3`` converges faster and tracks closer than APISM's
# exponent 1:

if __name__ == "__main__":
    t, results = main()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name, err in results.items():
        ax.semilogy(t, err, label=name.upper())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    plt.show()
