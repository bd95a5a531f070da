"""Theorem 1's first-order ANITSMC on x_dot = f^(x) + f~(x) + d(t) + b u (Section 3).

The controller knows f^ and b only; the adaptive gains h^ learn a bound of f~ + d.
Run: python examples/first_order_demo.py  (writes results/examples/first_order.png)
"""

from pathlib import Path

import control as ct
import numpy as np

from auvtrack.blocks.control.first_order import anitsmc_first_order, first_order_plant
from auvtrack.sim import simulate


def main(duration=10.0, Ts=1e-3, plot=True):
    f_hat = lambda x: -x + 0.5 * np.sin(x)                         # the nominal model
    f_true = lambda t, x: f_hat(x) + 0.3 * x + 0.5 * np.sin(3 * t)  # + f~(x) + d(t), unknown to it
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
    if plot:
        from auvtrack.apps.figures import new_figure, save_figure

        out = Path("results/examples")
        out.mkdir(parents=True, exist_ok=True)
        fig, axes = new_figure(3, 1, figsize=(8, 7), sharex=True)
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
        save_figure(fig, out / "first_order.png")
    return t, e


if __name__ == "__main__":
    main()
