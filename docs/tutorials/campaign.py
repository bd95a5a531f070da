"""
A Monte Carlo campaign
======================

One run says how a controller did once. A campaign flies many, each a pure function of the
campaign's seed and the run's number, and says how often the controller succeeds and what it
is sensitive to. This one is the example campaign (ANITSMC against APISM on the line, the
controller's model off by up to 30% term by term, the disturbance and the start varied) cut to
40 runs of 20 s, flown in this process. ``auvtrack campaign spec.toml --out DIR`` runs the same
spec on a Dask ``LocalCluster`` or on your cluster.

Run it: ``python docs/tutorials/campaign.py``.
"""

import dataclasses

import matplotlib.pyplot as plt

import auvtrack
from auvtrack.experiments.campaign import example_spec


def main(runs=40, duration=20.0):
    """Fly the cut-down example campaign; return its table (one row per run)."""
    spec = dataclasses.replace(example_spec(), runs=runs, duration=duration, success_by=15.0, keep_worst=0)
    table = auvtrack.campaign.run(spec, executor="inprocess", progress=False, keep_series=False)
    for controller, rows in table.groupby("controller"):
        print(f"{controller:8s} success {rows['success'].mean():.0%} of {len(rows)} runs, "
              f"median steady position RMS {rows['pos_rms_ss_m'].median() * 100:.2f} cm")
    return table


# %%
# Each point is a run: the tracking against the disturbance's amplitude, one colour per
# controller. The pairs share their draw (the same model error, water and start):

if __name__ == "__main__":
    table = main()
    fig, ax = plt.subplots(figsize=(7, 4))
    for controller, rows in table.groupby("controller"):
        ax.semilogy(rows["disturbance.amplitude"], rows["pos_rms_ss_m"], "o", label=controller.upper())
    ax.set_xlabel("disturbance amplitude (x the paper's)")
    ax.set_ylabel("steady position RMS (m)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    plt.show()
