"""
Write your own block with a kernel
==================================

A block of auvtrack is a ``control.NonlinearIOSystem``: any python-control system runs in a
diagram, under ``control.input_output_response`` and under ``simulate(method="fused")``. To
run in the compiled loop as well (``simulate(method="compiled")``, the whole diagram as one
numba function), a block carries a *kernel*: its output and update written as compiled
functions of plain arrays and a named tuple of constants. The rules are in
``auvtrack.core.block``; :func:`auvtrack.core.kernel_block` checks them and builds the
block, whose Python path calls the same kernels, so every method gives the same numbers.

Here we write a first-order low-pass filter on the controller's command ``tau_c``: a
controller's output smoothed before the allocator, as a limited actuator bandwidth would,

.. math::

    x_{k+1} = x_k + a\\,(u_k - x_k), \\qquad y_k = x_k, \\qquad a = 1 - e^{-T_s / T},

the exact zero-order-hold discretisation of ``T x' = u - x``. Its output reads the state only,
so the block has no direct feedthrough.

Run from the repository root: ``python docs/tutorials/custom_block.py``.
"""

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import auvtrack  # noqa: E402
from auvtrack.core import signal_labels  # noqa: E402
from auvtrack.sim import simulate  # noqa: E402

# %%
# The kernel
# ----------
# The block lives in ``low_pass.py``, beside this script: a named tuple of constants
# (``LowPassParams``, one number), two functions of ``(t, x, u, params)`` that return new
# arrays, compiled with auvtrack's :func:`~auvtrack.core.jit.njit` (numba's nopython mode,
# cached on disk), and a factory that hands them to :func:`~auvtrack.core.kernel_block`. They
# are in a module, not in this script, because the compiled loop is cached on disk and imports
# them by name (rule 3); run from ``__main__`` they would work in every Python method, and
# ``method="compiled"`` would say why it cannot cache them.

# low_pass.py sits beside this script, wherever it runs from (the docs' build runs it in its folder)
here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
sys.path.insert(0, str(here))
from low_pass import low_pass  # noqa: E402

# %%
# Into the paper's loop
# ---------------------
# The controller's output is renamed ``tau_cmd``; the filter reads it and writes ``tau_c``,
# which the allocator reads: :func:`auvtrack.closed_loop` wires every block by signal name,
# and the filter goes in as an extra block.

Ts = 0.01
odin = auvtrack.load_vehicle("odin")
controller = auvtrack.anitsmc(odin.scaled(0.8), dt=Ts)
controller.update_names(outputs=signal_labels("tau_cmd", 6))
loop = auvtrack.closed_loop(odin, controller, auvtrack.reference.line(dt=Ts), dt=Ts,
                            extra=[low_pass(time_constant=0.1, dt=Ts)])
eta0 = np.array([0.3, 0.2, 1.0, 0.0, 0.0, 0.3])
x0 = auvtrack.initial_state(loop, np.r_[eta0, np.zeros(6)])

# %%
# Compiled and fused
# ------------------
# ``method="compiled"`` composes the blocks' kernels into one numba function (compiled once per
# diagram, then loaded from the cache); ``method="fused"`` runs the blocks' own Python
# functions in one loop. They call the same kernels, so they agree to the bit.

T = np.arange(0, 20.0 + Ts / 2, Ts)
compiled = simulate(loop, T, 0, x0, method="compiled")
fused = simulate(loop, T, 0, x0, method="fused")
assert compiled.method == "compiled" and compiled.replayed_from is None
np.testing.assert_array_equal(compiled.states, fused.states)
np.testing.assert_array_equal(compiled.outputs, fused.outputs)
print("compiled == fused, to the bit:", compiled.states.shape[1], "steps")

# %%
# What the filter does
# --------------------
# The command the allocator receives, and the tracking error of the position.

labels = list(loop.output_labels)
rows = {name: labels.index(name) for name in labels}
tau_c = compiled.outputs[[rows[f"tau_c[{i}]"] for i in range(3)]]
error = compiled.outputs[[rows[f"eta[{i}]"] for i in range(3)]] - compiled.outputs[[rows[f"eta_d[{i}]"]
                                                                                   for i in range(3)]]
fig, (ax_tau, ax_err) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
for i, axis in enumerate("XYZ"):
    ax_tau.plot(T, tau_c[i], label=f"{axis} (N)")
    ax_err.plot(T, error[i] * 100, label=f"{'xyz'[i]}")
ax_tau.set_ylabel("filtered command tau_c")
ax_tau.legend(loc="upper right")
ax_err.set_ylabel("position error (cm)")
ax_err.set_xlabel("time (s)")
ax_err.legend(loc="upper right")
fig.suptitle("ANITSMC on the paper's line, command low-pass filtered (T = 0.1 s)")
fig.tight_layout()
out = Path(os.environ.get("AUVTRACK_TUTORIAL_OUTPUT", "results"))
out.mkdir(parents=True, exist_ok=True)
fig.savefig(out / "custom_block.png", dpi=100)
print("figure:", out / "custom_block.png")
