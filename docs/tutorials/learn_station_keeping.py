"""
Learning station keeping: a linear policy by random search, then flown as a controller
======================================================================================

A BlueROV2 Heavy holds its pose at 2 m depth in a current of up to 0.3 m/s from any direction,
starting up to a metre away, its model off by up to 20%, under a tenth of the paper's
disturbance: the task ``auvtrack/BlueROV2Heavy-StationKeeping-v0``. Its reward is minus the
benchmark's cost (the time-weighted position error after 10 s, plus the thrust variation), so a
learned policy is scored as the leaderboard scores the classical controllers.

The learner is augmented random search (Mania, Guy and Recht, 2018, V2-t) on a linear policy
of the normalised observation, in numpy: each iteration flies ``2 x directions`` perturbed
policies as one vector environment (each pair on the same draw), and steps along the
directions that did best. A minute or two on two cores. The policy then becomes a controller
block with the signals of every other controller, and ``closed_loop`` flies it. The policy
this trains at its full budget ships with auvtrack as the controller ``learned_station_bluerov2``
(the guide's "The learned policy as a controller").
"""

import time

import matplotlib.pyplot as plt
import numpy as np

import auvtrack
from auvtrack.envs import AuvTrackVectorEnv, LinearPolicy, policy_controller, random_search
from auvtrack.envs.search import evaluate

TASK = {"vehicle": "bluerov2_heavy", "task": "StationKeeping", "action": "wrench"}


def main(iterations=40, directions=8, top=4, seed=0, fly_s=20.0, verbose=True):
    """Train, evaluate on held-out draws and fly the policy in ``closed_loop``.

    Returns the policy, the training curve, the held-out returns before and after, and the
    closed loop's time and position error.
    """
    start = time.perf_counter()

    def progress(it, mean_return, seconds):
        if verbose and (it % 5 == 0 or it == iterations - 1):
            print(f"iteration {it:3d}: mean return {mean_return:10.1f}   ({seconds:.0f} s)")

    policy, history = random_search(iterations=iterations, directions=directions, top=top, step=0.01,
                                    noise=0.01, seed=seed, progress=progress, **TASK)
    # held-out draws: seeds the training never drew from
    held_out = AuvTrackVectorEnv(16, **TASK)
    seeds = list(range(10_000, 10_016))
    before = evaluate(LinearPolicy.zeros(6, policy.W.shape[1]), held_out, seeds)
    after = evaluate(policy, held_out, seeds)
    if verbose:
        print(f"held-out median return: {np.median(before):.1f} commanding nothing, {np.median(after):.1f} learned "
              f"({time.perf_counter() - start:.0f} s in all)")

    # The policy as a controller: closed_loop wires it like ANITSMC, in a 0.2 m/s current
    rov, dt = auvtrack.load_vehicle("bluerov2_heavy"), 0.01
    controller = policy_controller(policy, rov, dt, thruster_dynamics=True)
    hold = auvtrack.reference.from_function(lambda t: (np.r_[0.0, 0.0, 2.0, 0, 0, 0], np.zeros(6), np.zeros(6)),
                                            dt=dt)
    loop = auvtrack.closed_loop(rov, controller, hold, dt=dt, substeps=2,
                                thrusters=auvtrack.thrusters(rov, dt=dt, dynamics=True),
                                allocator=auvtrack.allocator(rov, dt=dt, dynamics=True),
                                disturbance=auvtrack.plant.disturbances.tenth_paper_disturbance,
                                current=auvtrack.current(dt=dt, speed=0.2, direction_deg=90.0))
    t = np.arange(0.0, fly_s + dt / 2, dt)
    x0 = auvtrack.initial_state(loop, np.r_[0.5, -0.5, 2.3, 0.0, 0.0, 0.2, np.zeros(6)])
    res = auvtrack.simulate(loop, t, 0, x0, method="fused")
    error = np.linalg.norm(res.outputs[:3] - np.array([[0.0], [0.0], [2.0]]), axis=0)
    return policy, history, before, after, t, error


if __name__ == "__main__":
    policy, history, before, after, t, error = main()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    ax1.plot(history)
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("mean return of the perturbed policies")
    ax1.set_title("augmented random search")
    ax2.plot(t, error)
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("position error (m)")
    ax2.set_title("the learned policy in closed_loop, 0.2 m/s current")
    fig.tight_layout()
    plt.show()
