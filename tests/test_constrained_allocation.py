"""Thruster dynamics and faults, and the constrained fault-aware allocator: against
scipy's lsq_linear, the pseudo-inverse where it is feasible, clipping where it is not."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import auvtrack
from auvtrack.blocks.control.allocation import allocator, constrained_allocation
from auvtrack.core.box_qp import box_qp
from auvtrack.plant import thrusters
from auvtrack.plant.propulsion import parse_faults, thruster_health


def test_box_qp_equals_scipy_lsq_linear(rng):
    for _ in range(300):
        m, n = int(rng.integers(6, 16)), int(rng.integers(2, 10))
        A, b = rng.normal(size=(m + n, n)), rng.normal(scale=3, size=m + n)
        lo = -rng.uniform(0.05, 1.0, n)
        hi = rng.uniform(0.05, 1.0, n)
        fixed = rng.random(n) < 0.1
        hi[fixed] = lo[fixed] = 0.0                                        # a failed thruster
        ref = np.zeros(n)                                                  # scipy wants lo < hi: without it
        keep = ~fixed
        if keep.any():
            ref[keep] = lsq_linear(A[:, keep], b, bounds=(lo[keep], hi[keep]), method="bvls", tol=1e-15).x
        x = box_qp(A.T @ A, A.T @ b, lo, hi)
        np.testing.assert_allclose(x, ref, atol=1e-8)


def _params(vehicle):
    return allocator(vehicle, 0.01, saturation="constrained").kernel.params


@pytest.mark.parametrize("name", ["odin", "bluerov2_heavy"])
def test_equals_the_pseudo_inverse_where_that_is_feasible(name, rng):
    v = auvtrack.load_vehicle(name)
    p = _params(v)
    for _ in range(200):
        tau = rng.normal(size=6) * np.r_[v.u_max[:3].mean(), v.u_max[:3].mean(), v.u_max[:3].mean(), 1, 1, 1] * 0.3
        u_pinv = v.B_pinv @ tau
        if np.all((u_pinv >= v.u_min) & (u_pinv <= v.u_max)):
            np.testing.assert_array_equal(constrained_allocation(tau, np.ones(v.n_thrusters), p),
                                          auvtrack.allocator(v, 0.01).kernel.output(0, None, tau, auvtrack.allocator(
                                              v, 0.01).kernel.params))


def test_a_smaller_wrench_error_than_clipping_when_it_saturates(odin, rng):
    p = _params(odin)
    better = 0
    for _ in range(300):
        tau = rng.normal(size=6) * np.r_[600, 600, 600, 150, 150, 150]
        u_clip = np.clip(odin.B_pinv @ tau, odin.u_min, odin.u_max)
        u_qp = constrained_allocation(tau, np.ones(8), p)
        assert np.all(u_qp >= odin.u_min - 1e-9) and np.all(u_qp <= odin.u_max + 1e-9)
        e_clip, e_qp = np.linalg.norm(odin.B @ u_clip - tau), np.linalg.norm(odin.B @ u_qp - tau)
        assert e_qp <= e_clip + 1e-6 * (1 + np.linalg.norm(u_clip))
        better += e_qp < 0.99 * e_clip
    assert better > 200


def test_fault_aware_allocation_leaves_the_failed_thruster_and_still_delivers(odin, rng):
    p = _params(odin)
    health = np.ones(8)
    health[2] = 0.0                                                       # T3 failed
    for _ in range(100):
        tau = rng.normal(size=6) * np.r_[40, 40, 40, 10, 10, 10]
        u = constrained_allocation(tau, health, p)
        assert u[2] == 0.0
        np.testing.assert_allclose(odin.B @ (health * u), tau, atol=1e-6)   # 7 thrusters still span 6 DOF
    reversed_ = np.ones(8)
    reversed_[0] = -1.0
    tau = np.array([30.0, -20, 10, 5, -4, 3])
    u = constrained_allocation(tau, reversed_, p)
    np.testing.assert_allclose(odin.B @ (reversed_ * u), tau, atol=1e-6)    # the sign reversal compensated


def test_thruster_faults_as_data(odin):
    faults = [{"thruster": 3, "at": 1.0, "kind": "failed"}, {"thruster": 1, "at": 0.5, "kind": "weakened", "gain": 0.5},
              {"thruster": 5, "at": 0.0, "kind": "stuck", "value": 20.0},
              {"thruster": 8, "at": 2.0, "kind": "reversed"}]
    block, monitor = thrusters(odin, 0.01, faults=faults), thruster_health(odin, 0.01, faults)
    u = np.full(8, 10.0)
    for t, f in [(0.2, [10, 10, 10, 10, 20, 10, 10, 10]), (0.7, [5, 10, 10, 10, 20, 10, 10, 10]),
                 (1.5, [5, 10, 0, 10, 20, 10, 10, 10]), (2.5, [5, 10, 0, 10, 20, 10, 10, -10])]:
        np.testing.assert_allclose(block.outfcn(t, [], u, {}), odin.B @ np.array(f, float), atol=1e-12)
    np.testing.assert_array_equal(monitor.outfcn(2.5, [], [], {}), [0.5, 1, 0, 1, 0, 1, 1, -1])
    for bad, match in [([{"thruster": 0, "kind": "failed"}], r"faults\[0\]\.thruster: a thruster number 1\.\.8"),
                       ([{"thruster": 2, "kind": "melted"}], r"faults\[0\]\.kind"),
                       ([{"thruster": 2, "kind": "weakened", "gain": 2}], r"faults\[0\]\.gain"),
                       ([{"thruster": 2, "kind": "failed", "when": 3}], r"unknown key")]:
        with pytest.raises(ValueError, match=match):
            parse_faults(bad, 8)


def test_t200_dynamics_from_the_vehicle_file(bluerov):
    bluerov2 = bluerov
    model = bluerov2.thruster_model
    assert model["u_max"] == 51.5 and model["u_min"] == -39.9
    assert "data sheet" in bluerov2.sources["thruster_model.u_max"]
    assert bluerov2.sources["thruster_model.rate_limit"].startswith("assumed")
    block = thrusters(bluerov2, 0.01, dynamics=True)
    x = np.zeros(8)
    for _ in range(100):                                                  # full forward, then reverse
        x = block.updfcn(0, x, np.full(8, 1e3), {})
    np.testing.assert_allclose(x, 51.5)                                   # the forward limit, not 30.4
    assert np.allclose(block.updfcn(0, np.zeros(8), np.full(8, -1e3), {}), -2.0)   # 200 N/s at 100 Hz
    assert np.all(block.updfcn(0, np.zeros(8), np.full(8, 0.1), {}) == 0)          # inside the dead band
    assert auvtrack.load_vehicle("odin").thruster_model == {}                      # nothing sourced for ODIN


@pytest.mark.slow
def test_told_the_failure_the_allocator_gives_back_the_wrench_and_the_tracking():
    # the "line_fault" extension, compiled: T3 fails at 30 s
    from auvtrack.experiments import run
    runs = {a: run("line_fault", "anitsmc", allocation=a) for a in ("naive", "fault_aware")}
    after = {a: r.t >= 35 for a, r in runs.items()}
    err = {a: np.sqrt(np.mean(np.sum((r.signals["eta"][:3] - r.signals["eta_d"][:3])[:, after[a]] ** 2, 0)))
           for a, r in runs.items()}
    wrench = {a: np.abs(r.signals["tau"] - r.signals["tau_c"])[:, after[a]].max() for a, r in runs.items()}
    assert all(r.method == "compiled" for r in runs.values())
    assert err["fault_aware"] < 0.5 * err["naive"]
    assert wrench["fault_aware"] < 1e-6 < 1.0 < wrench["naive"]
    assert np.all(runs["fault_aware"].signals["u"][2, after["fault_aware"]] == 0)     # T3 left alone
