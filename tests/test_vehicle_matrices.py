"""Vehicle files with full matrices: the plant against Fossen's equations written out here, the
RexROV against uuv_simulator's published allocation matrix, and every bad file refused by name."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import auvtrack
from auvtrack.plant import current_force_balance, damping_force, model_forces, state_derivative
from auvtrack.plant.vehicle import VEHICLE_DIR, thrust_direction_from_rpy

DATA = Path(__file__).parent / "data"
REXROV_TEXT = (VEHICLE_DIR / "rexrov.toml").read_text()
T6 = np.diag([1.0, -1, -1, 1, -1, -1])          # FLU <-> FRD on a wrench


@pytest.fixture(scope="module")
def rexrov():
    return auvtrack.load_vehicle("rexrov")


# --- an independent transcription of Fossen's model (numpy only, no auvtrack kernels) ----------

def S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def fossen_terms(v, added_mass, D_L, D_Q, eta, nu):
    """``M`` and the terms of ``C_RB nu + C_A nu + D nu + g`` from the vehicle's numbers, as Fossen
    writes them.

    ``M_RB`` (Fossen 2011, eq. 3.44); ``C_RB`` in the parametrisation independent of the linear
    velocity (Fossen 2011, ch. 3: ``[[m S(w), -m S(w) S(r_G)], [m S(r_G) S(w), -S(I_o w)]]``), not
    the form from ``M nu`` that the kernels use; ``C_A`` of a full added-mass matrix (Fossen 2011,
    eq. 6.43); ``D(nu) = D_L + D_Q diag(|nu|)``; ``g(eta)`` as the weight and the buoyancy rotated
    into the body and their moments about the origin (Fossen 2011, sec. 4.1), not the expanded
    trigonometric form the kernels use.
    """
    m, r_G, r_B, Io = v.mass, np.asarray(v.r_G), np.asarray(v.r_B), np.asarray(v.inertia)
    A = 0.5 * (added_mass + added_mass.T)
    M_RB = np.block([[m * np.eye(3), -m * S(r_G)], [m * S(r_G), Io]])
    nu1, w = nu[:3], nu[3:]
    C_RB = np.block([[m * S(w), -m * S(w) @ S(r_G)], [m * S(r_G) @ S(w), -S(Io @ w)]])
    a = A[:3, :3] @ nu1 + A[:3, 3:] @ w
    b = A[3:, :3] @ nu1 + A[3:, 3:] @ w
    C_A = np.block([[np.zeros((3, 3)), -S(a)], [-S(a), -S(b)]])
    D = D_L + D_Q @ np.diag(np.abs(nu))
    R = rotation(*eta[3:])
    f_g, f_b = R.T @ [0, 0, m * v.g], R.T @ [0, 0, -v.buoyancy]
    g = -np.concatenate((f_g + f_b, np.cross(r_G, f_g) + np.cross(r_B, f_b)))
    return {"M": M_RB + A, "C_RB": C_RB @ nu, "C_A": C_A @ nu, "D": D @ nu, "g": g}


def fossen_forces(t):
    return t["C_RB"] + t["C_A"] + t["D"] + t["g"]


def rotation(phi, theta, psi):
    Rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    Ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]])
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def fossen_xdot(v, added_mass, D_L, D_Q, x, tau):
    eta, nu = x[:6], x[6:]
    phi, theta = eta[3], eta[4]
    T = np.array([[1, np.sin(phi) * np.tan(theta), np.cos(phi) * np.tan(theta)],
                  [0, np.cos(phi), -np.sin(phi)],
                  [0, np.sin(phi) / np.cos(theta), np.cos(phi) / np.cos(theta)]])
    t = fossen_terms(v, added_mass, D_L, D_Q, eta, nu)
    return np.concatenate((rotation(*eta[3:]) @ nu[:3], T @ nu[3:], np.linalg.solve(t["M"], tau - fossen_forces(t))))


def random_state(rng):
    return np.concatenate((rng.normal(size=3) * 5, rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3, 1),
                           rng.normal(size=6) * [1, 1, 1, 0.5, 0.5, 0.5]))


def coupled(v, rng):
    """``v`` with full, dissipative linear and quadratic damping (off-diagonal terms everywhere)."""
    d_l, d_q = np.asarray(v.D_lin), np.asarray(v.D_quad)
    G = rng.normal(size=(6, 6))
    D_L = (np.diag(d_l) + 0.2 * np.sqrt(np.outer(d_l, d_l)) * (G + G.T) / 8
           + 0.05 * np.sqrt(np.outer(d_l, d_l)) * (G - G.T))
    D_L += np.eye(6) * max(0.0, -np.linalg.eigvalsh(0.5 * (D_L + D_L.T)).min())
    D_Q = np.diag(d_q) + 0.01 * np.sqrt(np.outer(d_q, d_q)) * rng.uniform(-1, 1, (6, 6)) * (1 - np.eye(6))
    return dataclasses.replace(v, D_lin=D_L, D_quad=D_Q)


def test_rexrov_plant_equals_fossen_written_out(rexrov, rng):
    A = np.asarray(rexrov.added_mass)
    assert A.shape == (6, 6) and abs(A[1, 3]) > 400          # sway-roll coupling of the published matrix
    for _ in range(20):
        x, tau = random_state(rng), rng.normal(size=6) * 2000
        want = fossen_xdot(rexrov, A, np.diag(rexrov.D_lin), np.diag(rexrov.D_quad), x, tau)
        got = state_derivative(rexrov.model, x, tau, np.zeros(6))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_full_damping_plant_equals_fossen_written_out(rexrov, bluerov, rng):
    for v in (coupled(rexrov, rng), coupled(bluerov, rng)):
        assert v.model.damping_coupled
        for _ in range(20):
            x, tau = random_state(rng), rng.normal(size=6) * v.mass
            want = fossen_xdot(v, np.asarray(v.M_A), np.asarray(v.D_lin), np.asarray(v.D_quad), x, tau)
            got = state_derivative(v.model, x, tau, np.zeros(6))
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
            forces = fossen_forces(fossen_terms(v, np.asarray(v.M_A), np.asarray(v.D_lin), np.asarray(v.D_quad),
                                                x[:6], x[6:]))
            np.testing.assert_allclose(model_forces(v.model, x[:6], x[6:]), forces, rtol=0,
                                       atol=1e-12 * np.abs(forces).max())   # the controllers' nominal C nu + D nu + g


def test_full_damping_in_a_current_equals_fossen_written_out(rexrov, rng):
    # Fossen 2021, sec. 10.3: rigid body on nu, added mass and damping on nu_r = nu - [R^T v_c; 0]
    v = coupled(rexrov, rng)
    for _ in range(10):
        x, tau, v_c = random_state(rng), rng.normal(size=6) * 2000, rng.normal(size=3)
        eta, nu = x[:6], x[6:]
        c = rotation(*eta[3:]).T @ v_c
        nu_r = nu - np.r_[c, 0, 0, 0]
        on_nu = fossen_terms(v, np.asarray(v.M_A), np.asarray(v.D_lin), np.asarray(v.D_quad), eta, nu)
        on_nu_r = fossen_terms(v, np.asarray(v.M_A), np.asarray(v.D_lin), np.asarray(v.D_quad), eta, nu_r)
        c_dot = -np.cross(nu[3:], c)                      # d/dt of R^T v_c for v_c constant in NED
        want = (tau - on_nu["C_RB"] - on_nu_r["C_A"] - on_nu_r["D"] - on_nu["g"]
                + np.asarray(v.M_A)[:, :3] @ c_dot)
        got = current_force_balance(v.model, eta, nu, tau, np.zeros(6), v_c)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())


def test_full_damping_dissipates(rexrov, rng):
    v = coupled(rexrov, rng)
    for _ in range(200):
        nu = rng.normal(size=6) * rng.uniform(0.01, 3)
        assert nu @ damping_force(v.model, nu) >= 0


def test_diagonal_vehicle_keeps_the_vector_path(odin, bluerov, rexrov):
    for v in (odin, bluerov, rexrov):
        assert not v.model.damping_coupled
        np.testing.assert_array_equal(v.D_L, np.diag(v.D_lin))
    as_matrices = dataclasses.replace(odin, D_lin=np.diag(odin.D_lin), D_quad=np.diag(odin.D_quad),
                                      added_mass=np.diag(odin.added_mass))
    assert not as_matrices.model.damping_coupled
    x = np.r_[0.1, 0.2, 0.3, 0.2, -0.1, 0.5, 0.3, -0.2, 0.1, 0.05, -0.1, 0.2]
    assert state_derivative(as_matrices.model, x, np.ones(6), np.zeros(6)).tolist() == \
        state_derivative(odin.model, x, np.ones(6), np.zeros(6)).tolist()


def test_rexrov_thrusters_equal_uuv_simulators_allocation_matrix(rexrov):
    published = json.loads((DATA / "rexrov_tam.json").read_text())
    tam_frd = T6 @ np.array(published["tam"])
    # the TAM was computed from the xacro's rpy through tf quaternions: 2.4e-7 apart
    np.testing.assert_allclose(rexrov.B, tam_frd, rtol=0, atol=1e-6)
    assert np.linalg.matrix_rank(rexrov.B) == 6


def test_rexrov_carries_the_published_numbers(rexrov):
    assert rexrov.mass == 1862.87 and rexrov.rho == 1028.0
    assert rexrov.buoyancy == pytest.approx(1028.0 * 9.81 * 1.83826)
    np.testing.assert_array_equal(rexrov.r_B, [0, 0, -0.3])
    P = np.diag([1.0, -1, -1])
    urdf = np.array([[525.39, 1.44, 33.41], [1.44, 794.20, 2.6], [33.41, 2.6, 691.23]])
    np.testing.assert_array_equal(rexrov.inertia, P @ urdf @ P)
    np.testing.assert_array_equal(rexrov.D_lin, -np.array([-74.82, -69.48, -728.4, -268.8, -309.77, -105]))
    np.testing.assert_array_equal(rexrov.D_quad, -np.array([-748.22, -992.53, -1821.01, -672, -774.44, -523.27]))
    assert rexrov.added_mass[2, 5] == 10.774 and rexrov.added_mass[5, 2] == 10.775      # as printed
    np.testing.assert_array_equal(rexrov.M_A, rexrov.M_A.T)
    for key, src in rexrov.sources.items():
        assert src.startswith(("published:", "standard:")), key


def test_rpy_is_urdfs_convention():
    rng = np.random.default_rng(3)
    for _ in range(20):
        r, p, y = rng.uniform(-np.pi, np.pi, 3)
        want = rotation(r, p, y)[:, 0]                      # R = Rz(y) Ry(p) Rx(r), thrust along the x axis
        np.testing.assert_allclose(thrust_direction_from_rpy(r, p, y), want, atol=1e-15)
        # FLU -> FRD: P R P has angles (r, -p, -y)
        P = np.diag([1.0, -1, -1])
        np.testing.assert_allclose(P @ rotation(r, p, y) @ P, rotation(r, -p, -y), atol=1e-14)


def test_rpy_in_degrees_equals_the_direction(tmp_path, rexrov):
    text = REXROV_TEXT.replace('rpy = { value = [0.0, 0.0, -45.0], unit = "deg"',
                               'direction = { value = [0.7071067811865476, -0.7071067811865476, 0.0], unit = "1"', 1)
    assert text != REXROV_TEXT
    v = auvtrack.load_vehicle(_write(tmp_path, text))
    np.testing.assert_allclose(v.B, rexrov.B, atol=1e-15)


def test_scaled_and_model_error_with_full_matrices(rexrov, rng):
    v = coupled(rexrov, rng)
    s = v.scaled(0.8)
    np.testing.assert_allclose(s.M, 0.8 * np.asarray(v.M), rtol=1e-15, atol=0)
    x = random_state(rng)
    np.testing.assert_allclose(model_forces(s.model, x[:6], x[6:]), 0.8 * model_forces(v.model, x[:6], x[6:]),
                               rtol=1e-13, atol=1e-10)
    e = v.with_model_error(added_mass=1.1, linear_damping=0.7, quadratic_damping=1.3)
    np.testing.assert_allclose(e.M_A, 1.1 * np.asarray(v.M_A), rtol=1e-15, atol=0)
    np.testing.assert_allclose(e.D_L, 0.7 * np.asarray(v.D_L), rtol=1e-15, atol=0)
    np.testing.assert_allclose(e.D_Q, 1.3 * np.asarray(v.D_Q), rtol=1e-15, atol=0)
    assert e.model.damping_coupled


def test_replace_with_a_full_added_mass(odin):
    A = np.diag(odin.added_mass)
    A[0, 1] = A[1, 0] = A[1, 2] = A[2, 1] = 5.0          # couplings within the translational block
    v = dataclasses.replace(odin, added_mass=A)
    np.testing.assert_array_equal(v.M_A, A)
    with pytest.raises(ValueError, match=r"'hydrodynamics\.added_mass'.*positive semi-definite"):
        dataclasses.replace(odin, added_mass=A - 80 * np.eye(6))
    with pytest.raises(ValueError, match=r"'hydrodynamics\.linear_damping'.*>= 0"):
        dataclasses.replace(odin, D_lin=-np.asarray(odin.D_lin))       # uuv_simulator's signs
    with pytest.raises(ValueError, match=r"'rigid_body\.inertia'.*shape"):
        dataclasses.replace(odin, inertia=np.eye(2))


# --- bad files: each refused, naming the file's field ---------------------------------------------

def _write(tmp_path, text):
    p = tmp_path / "broken.toml"
    p.write_text(text)
    return p


ADDED_ROW_2 = "[-103.32, 51.29, 3659.9, 6.1112, -386.42, 10.774],"
BAD = [
    ("added mass not symmetric", (ADDED_ROW_2, "[-103.32, 51.29, 3659.9, 6.1112, -386.42, 12.0],"),
     r"'hydrodynamics\.added_mass'.*symmetric to 0\.0001.*\[2\]\[5\]"),
    ("added mass not positive", ("[779.79, -6.8773,", "[-779.79, -6.8773,"),
     r"'hydrodynamics\.added_mass'.*positive semi-definite"),
    ("M not positive definite", ("[-7.8033, 62.726, 10.775, 21.019, -1.1162, 224.32]",
                                 "[-7.8033, 62.726, 10.775, 21.019, -1.1162, -2000.0]"),
     r"'hydrodynamics\.added_mass'.*positive semi-definite"),
    ("M_RB not positive definite", ("r_G = { value = [0.0, 0.0, 0.0]", "r_G = { value = [0.0, 0.0, 1.0]"),
     r"'rigid_body\.inertia'.*M_RB.*positive definite"),
    ("damping as uuv_simulator writes it", ("value = [74.82, 69.48,", "value = [-74.82, -69.48,"),
     r"'hydrodynamics\.linear_damping'.*positive magnitudes"),
    ("linear damping not dissipative", ("linear_damping = { value = [74.82, 69.48, 728.4, 268.8, 309.77, 105.0]",
                                        "linear_damping = { value = [[74.82, 500, 0, 0, 0, 0], "
                                        "[500, 69.48, 0, 0, 0, 0], [0, 0, 728.4, 0, 0, 0], [0, 0, 0, 268.8, 0, 0], "
                                        "[0, 0, 0, 0, 309.77, 0], [0, 0, 0, 0, 0, 105.0]]"),
     r"'hydrodynamics\.linear_damping'.*dissipative"),
    ("quadratic damping not dissipative", ("quadratic_damping = { value = "
                                           "[748.22, 992.53, 1821.01, 672.0, 774.44, 523.27]",
                                           "quadratic_damping = { value = [[748.22, 0, 0, 0, 0, 0], "
                                           "[0, 992.53, 0, 0, 0, 0], [0, 0, 1821.01, 0, 0, 0], [0, 0, 0, 672, 0, 0], "
                                           "[0, 0, 0, 0, 774.44, 0], [0, 0, 0, 0, 3000, 523.27]]"),
     r"'hydrodynamics\.quadratic_damping'.*dissipative.*k = 4"),
    ("ragged inertia", ("[[525.39, -1.44, -33.41], [-1.44, 794.2, 2.6],", "[[525.39, -1.44, -33.41], [-1.44, 794.2],"),
     r"'rigid_body\.inertia'.*ragged"),
    ("ragged added mass", (ADDED_ROW_2, "[-103.32, 51.29, 3659.9, 6.1112, -386.42],"),
     r"'hydrodynamics\.added_mass'.*ragged"),
    ("mass 1e308", ("value = 1862.87", "value = 1e308"), r"'rigid_body\.mass'.*at most 1e\+12"),
    ("inertia 1e308", ("[[525.39, -1.44", "[[1e308, -1.44"), r"'rigid_body\.inertia'.*at most 1e\+12"),
    ("quadratic damping 1e308", ("value = [748.22, 992.53,", "value = [1e308, 992.53,"),
     r"'hydrodynamics\.quadratic_damping'.*at most 1e\+12"),
    ("damping 5-vector", ("linear_damping = { value = [74.82, 69.48, 728.4, 268.8, 309.77, 105.0]",
                             "linear_damping = { value = [74.82, 69.48, 728.4, 268.8, 309.77]"),
     r"'hydrodynamics\.linear_damping'.*shape \(6,\) or \(6, 6\).*\(5,\)"),
    ("added mass rows of 5", ("[779.79, -6.8773, -103.32, 8.5426, -165.54, -7.8033],\n"
                              "    [-6.8773, 1222.0, 51.29, 409.44, -5.8488, 62.726],",
                              "[779.79, -6.8773, -103.32, 8.5426, -165.54],\n"
                              "    [-6.8773, 1222.0, 51.29, 409.44, -5.8488],"),
     r"'hydrodynamics\.added_mass'.*ragged"),
    ("rpy unit", ('unit = "deg", source = "published: uuv_descriptions/urdf/rexrov_actuators.xacro@30413ef line 35',
                  'unit = "grad", source = "published: uuv_descriptions/urdf/rexrov_actuators.xacro@30413ef line 35'),
     r"'thrusters\[0\]\.rpy'.*'rad' or 'deg'"),
    ("direction and rpy", ('rpy = { value = [0.0, 74.53, 53.21]',
                           'direction = { value = [1, 0, 0], unit = "1", source = "x" }\n'
                           'rpy = { value = [0.0, 74.53, 53.21]'),
     r"'thrusters\[0\]\.direction'.*exactly one"),
]


@pytest.mark.parametrize("desc, sub, match", BAD, ids=[b[0] for b in BAD])
def test_bad_vehicle_file(tmp_path, desc, sub, match):
    old, new = sub
    assert old in REXROV_TEXT, "the test's substitution must apply"
    with pytest.raises(ValueError, match=match):
        auvtrack.load_vehicle(_write(tmp_path, REXROV_TEXT.replace(old, new, 1)))


def test_whole_matrix_of_6x6_shapes_is_checked(odin):
    with pytest.raises(ValueError, match=r"'hydrodynamics\.quadratic_damping'.*shape"):
        dataclasses.replace(odin, D_quad=np.ones((6, 5)))
    with pytest.raises(ValueError, match=r"'hydrodynamics\.added_mass'.*number array"):
        dataclasses.replace(odin, added_mass=[[1.0] * 6, [1.0] * 5])


def test_a_full_damping_vehicle_is_checked_for_serving(rexrov, rng):
    from auvtrack.hil.servable import check_servable

    check_servable(coupled(rexrov, rng), dt=0.01)
    D = np.diag(np.asarray(rexrov.D_lin) * 1e4)
    D[0, 1] = D[1, 0] = 10.0
    with pytest.raises(ValueError, match=r"hydrodynamics\.linear_damping\[3\] = 2\.688e\+06 .*lower --dt"):
        check_servable(dataclasses.replace(rexrov, D_lin=D), dt=0.1)
