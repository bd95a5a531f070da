"""
Theorem 1 on a first-order system
=================================

Section 3 of the paper proves its control law on a first-order system
``x_dot = f^(x) + f~(x) + d(t) + b u``: the controller knows the nominal ``f^`` and ``b`` only,
and its adaptive gains ``h^`` learn a bound of the unknown ``f~ + d``. The first-order ANITSMC
and plant are blocks like any other; a plain python-control system serves as the reference.

Run it: ``python docs/tutorials/first_order_demo.py``.
"""

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from auvtrack.blocks.control.first_order import anitsmc_first_order, first_order_plant
from auvtrack.sim import simulate


def f_hat(x):
    """The nominal model the controller knows."""
    return -x + 0.5 * np.sin(x)


def f_true(t, x):
    """The true right-hand side: the nominal model, a model error ``0.3 x`` and a disturbance."""
    return f_hat(x) + 0.3 * x + 0.5 * np.sin(3 * t)


def main(duration=10.0, Ts=1e-3):
    """Track ``sin t``; return the time, the tracking error and the adaptive gains' history."""
    b = 2.0
    ref = ct.nlsys(None, lambda t, x, u, p: np.array([np.sin(t), np.cos(t)]), inputs=0,
                   outputs=["x_d", "x_d_dot"], dt=Ts, name="reference")
    ctrl = anitsmc_first_order(f_hat, b, alpha=0.5, p1=5, p2=3, rho=(20.0, 20.0, 20.0),
                               h0=(0.01, 0.01, 0.01), boundary_layer=0.02, dt=Ts)
    plant = first_order_plant(f_true, b, dt=Ts, substeps=2)
    loop = ct.interconnect([ref, ctrl, plant], inplist=[], outlist=["x", "x_d", "u"])
    t = np.arange(0, duration + Ts / 2, Ts)
    res = simulate(loop, t, 0, np.r_[ctrl.initial_state(), 1.0], method="stepper")
    e = res.outputs[0] - res.outputs[1]
    print(f"tracking error {abs(e[0]):.2f} at t = 0, max |e| over the last 2 s {np.abs(e[t > t[-1] - 2]).max():.4f}; "
          f"h^ = {np.round(res.states[1:4, -1], 3).tolist()}")
    return t, e, res


# %%
# The state follows the reference within a few milliseconds' worth of error once the gains
# have grown to the bound they need:

if __name__ == "__main__":
    t, e, res = main()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, res.outputs[1], "k--", label="x_d")
    axes[0].plot(t, res.outputs[0], label="x")
    axes[0].legend()
    axes[1].plot(t, e)
    axes[1].set_ylabel("e")
    axes[2].plot(t, res.states[1:4].T)
    axes[2].set_ylabel("h^_0..2")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    plt.show()
