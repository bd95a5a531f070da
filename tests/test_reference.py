import numpy as np
import pytest

from auvtrack import reference


def _fd_check(traj, ts, h=1e-5, tol=1e-7):
    for t in ts:
        r, rp, rm = traj(t), traj(t + h), traj(t - h)
        np.testing.assert_allclose(r[1], (rp[0] - rm[0]) / (2 * h), atol=tol)
        np.testing.assert_allclose(r[2], (rp[1] - rm[1]) / (2 * h), atol=tol)


def test_line_is_eq_81():
    traj = reference.line_trajectory()
    t = 12.5
    np.testing.assert_allclose(traj(t)[0],
                               [0.1 * t, 0.1 * t + 0.5, 0.2 * t + 1.5, 0, -np.arctan(np.sqrt(2)), np.pi / 4])
    _fd_check(traj, [0.0, 3.3, 70.0])


def test_helix_is_eq_82():
    traj = reference.helix_trajectory()
    t = 7.0
    np.testing.assert_allclose(traj(t)[0], [np.sin(0.2 * t), np.cos(0.2 * t), 0.1 * t + 1, 0, -np.arctan(0.5), 0.2 * t])
    _fd_check(traj, [0.0, 3.3, 70.0])


def test_reference_block_signals():
    ref = reference.helix(dt=0.01)
    assert ref.ninputs == 0 and ref.nstates == 0
    assert ref.output_labels[:6] == [f"eta_d[{i}]" for i in range(6)]
    assert ref.output_labels[-1] == "eta_d_ddot[5]"
    np.testing.assert_allclose(ref.output(5.0, [], []), ref.parameters["trajectory"](5.0).ravel())


def test_from_function():
    def f(t):
        return (np.full(6, np.sin(t)), np.full(6, np.cos(t)), np.full(6, -np.sin(t)))
    ref = reference.from_function(f)
    _fd_check(ref.parameters["trajectory"], [0.3, 2.0])
    with pytest.raises(ValueError, match="callable"):
        reference.from_function(3)


def test_spline_is_c2_and_pass_through_the_points():
    times = [0, 10, 25, 40]
    pts = np.array([[0, 0, 1, 0, 0, 0], [2, 1, 2, 0, 0.1, 0.5], [3, 4, 2.5, 0, 0, 1.5], [5, 5, 3, 0, 0, 3.5]], float)
    ref = reference.spline(times, pts)
    traj = ref.parameters["trajectory"]
    for tk, p in zip(times, pts, strict=True):
        np.testing.assert_allclose(traj(tk)[0], p, atol=1e-12)
    _fd_check(traj, [1.0, 12.0, 30.0], tol=1e-6)
    # C2: the second derivative is continuous across an inner knot
    for knot in (10, 25):
        np.testing.assert_allclose(traj(knot - 1e-7)[2], traj(knot + 1e-7)[2], atol=1e-5)
    np.testing.assert_allclose(traj(0)[1], 0, atol=1e-12)   # starts at rest
    np.testing.assert_allclose(traj(100)[0], pts[-1])       # holds the last point


@pytest.mark.parametrize("times, pts, match", [
    ([0, 0], np.zeros((2, 6)), "increasing"),
    ([0, 1], np.zeros((2, 5)), "shape"),
    ([0, 1], np.full((2, 6), np.nan), "finite"),
])
def test_spline_bad_input(times, pts, match):
    with pytest.raises(ValueError, match=match):
        reference.spline(times, pts)


def test_reference_wrong_shape_is_reported():
    ref = reference.reference_block(lambda t: np.zeros(6))
    with pytest.raises(ValueError, match=r"shape \(3, 6\)"):
        ref.output(0, [], [])


def test_bad_line_and_helix_parameters_are_refused_by_name():
    from auvtrack.blocks.guidance.reference import helix_trajectory, line_trajectory

    with pytest.raises(ValueError, match="start must be 3 finite numbers"):
        line_trajectory(start=(0.0, 1.0))
    with pytest.raises(ValueError, match="velocity must be 3 finite numbers"):
        line_trajectory(velocity=(0.1, np.nan, 0.2))
    with pytest.raises(ValueError, match="helix_trajectory: .* must be finite"):
        helix_trajectory(radius=np.inf)
