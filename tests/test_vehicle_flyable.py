"""Vehicle files that pass are flyable: the whole-matrix physics at load_vehicle, and the stiffness
RK4 can take at the served step (plant.stiffness.check_integrable), checked against RK4's own
stability function and against the plant's real RK4 step, and refused by every endpoint at its
RK4 step (``auvtrack serve`` before it listens), naming the field."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from auvtrack.hil.endpoint import VehicleEndpoint
from auvtrack.hil.servable import check_servable
from auvtrack.plant import check_integrable, load_vehicle, plant_step, vehicle_names
from auvtrack.plant.stiffness import (
    envelope_speeds,
    largest_stable_step,
    rk4_amplification,
)


@pytest.fixture(scope="module")
def odin():
    return load_vehicle("odin")


def _skewed(v, k=1e5):
    """The finding's file: a 6x6 linear damping with a large skew part (it dissipates as before)."""
    D = np.diag(v.D_lin).astype(float)
    D[0, 1], D[1, 0] = k, -k
    return dataclasses.replace(v, D_lin=D)


def _stiff_quadratic(v, value=1e8):
    D = np.array(v.D_quad, dtype=float)
    D[0] = value
    return dataclasses.replace(v, D_quad=D)


# -- load_vehicle: the physics, on the whole matrices -------------------------------------------

def test_a_non_dissipative_damping_hidden_beside_a_large_skew_part_is_refused(odin):
    D = np.array(_skewed(odin, 1e8).D_lin)
    D[2, 2] = -0.01                     # the symmetric part: eigenvalue -0.01, 1e-10 of the skew part's size
    with pytest.raises(ValueError, match=r"'hydrodynamics\.linear_damping'.*dissipative.*symmetric part"):
        dataclasses.replace(odin, D_lin=D)
    dataclasses.replace(odin, D_lin=np.array(_skewed(odin, 1e8).D_lin))     # a skew part alone dissipates nothing


def test_a_numerically_singular_mass_matrix_is_refused(odin):
    # positive definite on paper (1e-13 kg m^2 of roll inertia) and noise once inverted
    with pytest.raises(ValueError, match=r"'hydrodynamics\.added_mass'.*M = M_RB \+ M_A must be symmetric positive "
                                         r"definite.*smallest eigenvalue 1e-13"):
        dataclasses.replace(odin, r_G=np.zeros(3), inertia=np.diag([1e-13, 5.0, 5.0]))


@pytest.mark.parametrize("name", vehicle_names())
def test_every_shipped_vehicle_loads_and_is_integrable_at_its_steps(name):
    v = load_vehicle(name)
    for dt in (0.001, 0.01, 0.09):                       # the endpoint's default step is 0.01 s (docs: to 0.09 s)
        check_integrable(v, dt)
    assert np.all(envelope_speeds(v) > 0)


# -- the stiffness check, against RK4 ------------------------------------------------------------

def test_the_stability_bounds_are_rk4_s():
    # the real-axis bound of classic RK4, 2.78529356..., and the imaginary one, 2 sqrt(2)
    assert largest_stable_step([1.0]) == pytest.approx(2.785293563, rel=1e-8)
    assert largest_stable_step([1j, -1j]) == pytest.approx(2 * np.sqrt(2), rel=1e-8)
    assert largest_stable_step([100.0]) == pytest.approx(0.02785293563, rel=1e-8)
    assert largest_stable_step([0.0]) == np.inf
    z = np.linspace(-2.7, -0.01, 50)
    assert np.all(rk4_amplification(z) < 1) and rk4_amplification(-2.8) > 1


def test_the_envelope_balances_the_thrust_with_the_damping(odin):
    v = envelope_speeds(odin)
    reach = np.abs(odin.B) @ np.maximum(np.abs(odin.u_min), np.abs(odin.u_max))
    d, q = np.diag(odin.D_L), np.diag(odin.D_Q)
    np.testing.assert_allclose(d * v + q * v**2, reach, rtol=1e-12)


@pytest.mark.parametrize("make, field", [(_skewed, "linear_damping"), (_stiff_quadratic, "quadratic_damping")],
                         ids=["skew-linear", "quadratic-1e8"])
def test_the_finding_s_vehicles_are_refused_naming_the_field_and_the_step_that_would_do(odin, make, field):
    v = make(odin)
    with pytest.raises(ValueError, match=rf"field 'hydrodynamics\.{field}': too stiff for RK4 steps of 0\.01 s.*"
                                         r"take a step of at most (\S+) s") as info:
        check_integrable(v, 0.01)
    h = float(info.value.args[0].rsplit("at most ", 1)[1].split(" s")[0])
    check_integrable(v, 0.99 * h)                        # the step it names passes


def test_the_bound_is_where_the_plant_s_own_rk4_step_turns_unstable(odin):
    # free decay of the skewed vehicle from a small sway, through plant_step (the endpoint's and
    # the loops' RK4): below the largest stable step it stays bounded, above it grows without bound
    v = _skewed(odin)
    lam = np.linalg.eigvals(v.M_inv @ v.D_L)
    h = largest_stable_step(lam)
    x0 = np.r_[np.zeros(6), 0.0, 1e-3, 0.0, 0.0, 0.0, 0.0]               # [eta, nu]
    zero = np.zeros(6)

    def surge_sway(step, n=400):
        x = x0.copy()
        with np.errstate(all="ignore"):
            for _ in range(n):
                try:
                    x = plant_step(v.model, x, zero, zero, step, 1)
                except ValueError:                       # the state went non-finite: diverged
                    return np.inf
        return np.abs(x[6:8]).max()

    assert surge_sway(0.98 * h) < 1e-4                   # decayed from 1e-3
    assert surge_sway(1.02 * h) > 1.0                    # grew a thousandfold and more


# -- auvtrack serve: refused before it listens -----------------------------------------------------

def test_serve_refuses_a_vehicle_rk4_cannot_integrate_at_its_dt(tmp_path):
    text = open(load_vehicle("odin").path).read()
    start = text.index("quadratic_damping")
    old = text[start:text.index("]", start) + 1]
    path = tmp_path / "stiff.toml"
    path.write_text(text.replace(old, old.split("[")[0] + "[1e8, 93.0, 93.0, 2.0, 2.0, 2.0]", 1))
    load_vehicle(path)                                   # a file that loads ...
    # ... and is not served (a process of its own: an endpoint that did serve would run until Ctrl-C)
    proc = subprocess.run([sys.executable, "-m", "auvtrack", "serve", "--vehicle", str(path), "--port", "0"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "field 'hydrodynamics.quadratic_damping': too stiff for RK4 steps of 0.01 s" in proc.stderr
    assert "Traceback" not in proc.stderr and "listening" not in proc.stdout


def test_every_endpoint_refuses_what_its_rk4_step_cannot_integrate(odin):
    # check_servable is the one definition: a VehicleEndpoint built from Python refuses the
    # skewed file at the step its RK4 takes, dt / substeps, and serves it in substeps below it
    v = _skewed(odin)
    dt = 1.5 * largest_stable_step(np.linalg.eigvals(v.M_inv @ v.D_L))
    check_integrable(v, dt / 2)
    with pytest.raises(ValueError, match=rf"field 'hydrodynamics\.linear_damping': too stiff for RK4 steps of "
                                         rf"{dt:g} s at rest"):
        VehicleEndpoint(v, dt)
    with pytest.raises(ValueError, match=r"'hydrodynamics\.quadratic_damping': too stiff for RK4 steps of 0\.01 s"):
        check_servable(_stiff_quadratic(odin), 0.01)
    VehicleEndpoint(v, dt, substeps=2).close()
