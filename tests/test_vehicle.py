import dataclasses
import re

import numpy as np
import pytest

import auvtrack
from auvtrack.plant import coriolis, damping, restoring
from auvtrack.plant.vehicle import VEHICLE_DIR

s, r = np.sin(np.pi / 4), 0.38
ODIN_B = np.array([  # the reconstruction's matrix, as written out by hand
    [-s, -s, s, s, 0, 0, 0, 0],
    [s, -s, -s, s, 0, 0, 0, 0],
    [0, 0, 0, 0, 1, 1, 1, 1],
    [0, 0, 0, 0, 0, r, 0, -r],
    [0, 0, 0, 0, -r, 0, r, 0],
    [r, r, r, r, 0, 0, 0, 0],
])
BLUEROV_B = np.array([  # von Benzon et al. 2022's geometry evaluated by hand (3 decimals)
    [.707, .707, -.707, -.707, 0, 0, 0, 0],
    [-.707, .707, -.707, .707, 0, 0, 0, 0],
    [0, 0, 0, 0, -1, -1, -1, -1],
    [.060, -.060, .060, -.060, -.218, .218, -.218, .218],
    [.060, .060, -.060, -.060, .120, .120, -.120, -.120],
    [-.189, .189, .189, -.189, 0, 0, 0, 0],
])


def test_shipped_vehicles():
    assert auvtrack.vehicle_names() == ["bluerov2_heavy", "odin", "rexrov"]


def test_odin_B_built_from_geometry_equals_the_printed_matrix(odin):
    np.testing.assert_allclose(odin.B, ODIN_B, atol=1e-9)
    np.testing.assert_allclose(np.linalg.svd(odin.B, compute_uv=False),
                               [2, 1.414, 1.414, 0.76, 0.537, 0.537], atol=1e-3)


def test_bluerov_B_built_from_geometry_equals_the_printed_matrix(bluerov):
    np.testing.assert_allclose(bluerov.B, BLUEROV_B, atol=1.5e-3)


@pytest.mark.parametrize("which", ["odin", "bluerov"])
def test_pseudo_inverse(which, request):
    v = request.getfixturevalue(which)
    np.testing.assert_allclose(v.B @ v.B_pinv, np.eye(6), atol=1e-12)
    np.testing.assert_allclose(v.B_pinv, np.linalg.pinv(v.B), atol=1e-12)


def test_odin_numbers_match_the_reconstruction(odin):
    assert odin.mass == 125.0 and odin.weight == pytest.approx(1226.25)
    assert odin.buoyancy == 1227.2
    np.testing.assert_allclose(odin.r_G, [0, 0, 0.05])
    np.testing.assert_allclose(odin.M_A, np.diag([63.95] * 3 + [0] * 3))
    np.testing.assert_allclose(odin.M[:3, :3], (125 + 63.95) * np.eye(3))
    np.testing.assert_allclose(odin.M[3:, 3:], 6 * np.eye(3))
    np.testing.assert_allclose(odin.M[0, 4], 125 * 0.05)  # -m S(r_G): the CG offset couples surge and pitch
    np.testing.assert_allclose(odin.D_quad[:3], 93.0)
    assert np.all(odin.u_max == 150) and np.all(odin.u_min == -150)


def test_bluerov_numbers_match_the_publication(bluerov):
    assert bluerov.weight == pytest.approx(132.57)
    assert bluerov.buoyancy == pytest.approx(131.588)
    np.testing.assert_allclose(np.diag(bluerov.M), [19.86, 20.62, 32.18, 0.449, 0.365, 0.592])


def test_every_odin_number_is_labelled(odin):
    labels = {"paper", "standard", "assumed", "derived", "reconstruction", "tuned"}
    # environment, rigid body, hydrodynamics, thrusters, and the tuner's point of each of 7 controllers
    assert len(odin.sources) == 2 + 6 + 3 + 8 * 4 + 7
    for key, src in odin.sources.items():
        assert src.split(":")[0] in labels, (key, src)


def test_vehicle_is_frozen(odin):
    with pytest.raises(dataclasses.FrozenInstanceError):
        odin.mass = 1.0
    with pytest.raises(ValueError):
        odin.M[0, 0] = 1.0


def test_scaled_multiplies_M_C_D_g(odin, rng):
    v = odin.scaled(0.8)
    assert v.name == "odin x0.8"
    np.testing.assert_allclose(v.M, 0.8 * odin.M, rtol=1e-14)
    np.testing.assert_array_equal(v.B, odin.B)
    np.testing.assert_array_equal(v.r_G, odin.r_G)
    for _ in range(10):
        nu = rng.normal(size=6)
        eta = rng.uniform(-1, 1, 6)
        np.testing.assert_allclose(coriolis(v.M, nu), 0.8 * coriolis(odin.M, nu), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(damping(nu, v.D_lin, v.D_quad), 0.8 * damping(nu, odin.D_lin, odin.D_quad),
                                   rtol=1e-14)
        np.testing.assert_allclose(restoring(eta, v.weight, v.buoyancy, v.r_G, v.r_B),
                                   0.8 * restoring(eta, odin.weight, odin.buoyancy, odin.r_G, odin.r_B),
                                   rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="positive"):
        odin.scaled(-1)


# -- bad input: each broken file raises ValueError naming the file and the field -------------

ODIN_TEXT = (VEHICLE_DIR / "odin.toml").read_text()


def _write(tmp_path, text):
    p = tmp_path / "broken.toml"
    p.write_text(text)
    return p


BROKEN = [
    # (description, substitution (old, new), expected match)
    ("missing field", ('mass = { value = 125.0, unit = "kg", '
                       'source = "assumed: near rho V = 127.9 kg, so W = m g = 1226.25 N" }\n', ""),
     r"broken\.toml.*'rigid_body\.mass'.*missing"),
    ("non-numeric", ("value = 125.0", 'value = "heavy"'), r"'rigid_body\.mass'.*number"),
    ("unknown field", ("[hydrodynamics]\n", "[hydrodynamics]\nlift = { value = 1.0, unit = \"N\", source = \"x\" }\n"),
     r"'hydrodynamics\.lift'.*unknown"),
    ("negative mass", ("value = 125.0", "value = -125.0"), r"'rigid_body\.mass'.*positive"),
    ("inertia not SPD", ("[[6.0, 0.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, 6.0]]",
                         "[[6.0, 0.0, 0.0], [0.0, -6.0, 0.0], [0.0, 0.0, 6.0]]"),
     r"'rigid_body\.inertia'.*positive definite"),
    ("inertia not symmetric", ("[[6.0, 0.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, 6.0]]",
                               "[[6.0, 1.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, 6.0]]"),
     r"'rigid_body\.inertia'.*symmetric"),
    ("zero direction", ("direction = { value = [-1.0, 1.0, 0.0]", "direction = { value = [0.0, 0.0, 0.0]"),
     r"'thrusters\[0\]\.direction'.*zero length"),
    ("u_min >= u_max", ('u_min = { value = -150.0, unit = "N", source = "paper" }',
                        'u_min = { value = 150.0, unit = "N", source = "paper" }'),
     r"'thrusters\[0\]\.u_min'.*below u_max"),
    ("wrong shape", ("r_G = { value = [0.0, 0.0, 0.05]", "r_G = { value = [0.0, 0.05]"), r"'rigid_body\.r_G'.*shape"),
    ("no unit", ('mass = { value = 125.0, unit = "kg", ', 'mass = { value = 125.0, '), r"'rigid_body\.mass'.*unit"),
    ("bare number", ('mass = { value = 125.0, unit = "kg", '
                     'source = "assumed: near rho V = 127.9 kg, so W = m g = 1226.25 N" }', "mass = 125.0"),
     r"'rigid_body\.mass'.*inline table"),
    ("added mass sign", ("value = [63.95, 63.95, 63.95, 0.0, 0.0, 0.0]",
                         "value = [63.95, -63.95, 63.95, 0.0, 0.0, 0.0]"),
     r"'hydrodynamics\.added_mass'.*>= 0"),
]


@pytest.mark.parametrize("desc, sub, match", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_vehicle_file(tmp_path, desc, sub, match):
    old, new = sub
    assert old in ODIN_TEXT, "the test's substitution must apply"
    p = _write(tmp_path, ODIN_TEXT.replace(old, new, 1))
    with pytest.raises(ValueError, match=match):
        auvtrack.load_vehicle(p)


def test_rank_deficient_B(tmp_path):
    # all vertical thrusters on one point: no roll or pitch moment
    text = re.sub(r"value = \[(0\.38, 0\.0|0\.0, 0\.38|-0\.38, 0\.0|0\.0, -0\.38), 0\.0\]", "value = [0.0, 0.0, 0.0]",
                  ODIN_TEXT)
    assert text != ODIN_TEXT
    with pytest.raises(ValueError, match=r"'thrusters'.*rank 4 < 6"):
        auvtrack.load_vehicle(_write(tmp_path, text))


def test_not_toml(tmp_path):
    with pytest.raises(ValueError, match=r"broken\.toml.*not a valid TOML"):
        auvtrack.load_vehicle(_write(tmp_path, "mass = = 3"))


def test_unknown_vehicle_name():
    with pytest.raises(ValueError, match="no such vehicle file.*odin"):
        auvtrack.load_vehicle("nautilus")


def test_volume_gives_buoyancy(tmp_path):
    import re
    text = re.sub(r"(?m)^buoyancy = .*\n", "", ODIN_TEXT)
    assert "buoyancy = " not in text
    v = auvtrack.load_vehicle(_write(tmp_path, text))
    assert v.buoyancy == pytest.approx(1025 * 9.81 * 0.124788)


def test_model_error_per_term(odin):
    v = odin.with_model_error(mass=1.2, inertia=0.9, added_mass=1.1, linear_damping=0.7, quadratic_damping=1.3,
                              cg_offset=(0.0, 0.01, -0.02))
    assert v.mass == odin.mass * 1.2 and v.weight == pytest.approx(odin.weight * 1.2, rel=1e-15)
    assert v.buoyancy - v.weight == pytest.approx(1.2 * (odin.buoyancy - odin.weight), rel=1e-9)   # same trim
    np.testing.assert_array_equal(v.inertia, odin.inertia * 0.9)
    np.testing.assert_array_equal(v.added_mass, odin.added_mass * 1.1)
    np.testing.assert_array_equal(v.D_lin, odin.D_lin * 0.7)
    np.testing.assert_array_equal(v.D_quad, odin.D_quad * 1.3)
    np.testing.assert_allclose(v.r_G, odin.r_G + [0.0, 0.01, -0.02])
    np.testing.assert_array_equal(v.B, odin.B)                                  # geometry untouched
    net = odin.with_model_error(net_buoyancy=2.0)
    assert net.weight == odin.weight and net.buoyancy - net.weight == pytest.approx(2 * (odin.buoyancy - odin.weight))
    assert odin.with_model_error(buoyancy=1.3).buoyancy == odin.buoyancy * 1.3
    assert odin.with_model_error().model.M.tolist() == odin.model.M.tolist()
    with pytest.raises(ValueError, match="unknown term"):
        odin.with_model_error(colour=1.0)
    with pytest.raises(ValueError, match="positive"):
        odin.with_model_error(mass=-1.0)
