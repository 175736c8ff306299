"""Task suites: the paper's five tasks, validation of suite files, the error measure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_mpc import ConfigError, InputError
from twosr_mpc.config.suites import default_suites, find_case, load_suite
from twosr_mpc.config.tasks import Task, task_error, wrap_angle


def test_paper_suite_has_the_five_experiments(robot):
    suite = default_suites(robot)[0]
    assert [t.name for t in suite.tasks] == [f"paper-{i}" for i in range(1, 6)]
    t3 = find_case("paper-3", robot)
    assert t3.start == (0.231, 0.20, 0.44, -11.0, -13.0)
    assert t3.target == (0.225, 0.245, -0.235, 38.0, 34.0)


def test_unknown_case(robot):
    with pytest.raises(InputError, match="unknown case 'paper-9': known cases are paper-1"):
        find_case("paper-9", robot)


def test_task_error_wraps_heading():
    e = task_error(np.array([0, 0, math.pi - 0.01, 0, 0]), np.array([0.003, 0.004, -math.pi + 0.01,
                                                                        2.0, -5.0]))
    assert e.position_m == pytest.approx(0.005)
    assert e.orientation_rad == pytest.approx(0.02)
    assert e.curvature_per_m == pytest.approx(5.0)
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


SUITE_HEADER = 'name = "s"\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "needs at least one"),
        ('[[task]]\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\n', "'name' must be a non-empty"),
        ('[[task]]\nname = "a"\ntarget = [0,0,0,0,0]\n', "task 'a': missing key 'start'"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0]\ntarget = [0,0,0,0,0]\n', "start must be 5"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,"x",0]\ntarget = [0,0,0,0,0]\n',
         "'start' must be a list of 5 numbers"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,nan,0]\ntarget = [0,0,0,0,0]\n', "must be finite"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,900]\n',
         "kappa2 = 900 1/m is beyond its limit"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\nspeed = 1\n',
         "unknown key 'speed'"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\n'
         '[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\n', "more than once"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\n'
         'tolerances = { position_m = -1 }\n', "tolerance 'position_m' must be a number > 0"),
        ('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0,0,0,0,0]\n'
         'tolerances = { speed = 1 }\n', "unknown tolerance 'speed'"),
        ('[[task]\nname = "a"\n', "invalid TOML"),
    ],
)
def test_invalid_suite_names_the_problem(tmp_path, robot, text, message):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE_HEADER + text)
    with pytest.raises(ConfigError, match=message):
        load_suite(path, robot)


def test_suite_with_tolerance_override(tmp_path, robot):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE_HEADER + '[[task]]\nname = "a"\nstart = [0,0,0,0,0]\n'
                    'target = [0.1,0,0,0,0]\ntolerances = { position_m = 0.01 }\n')
    task = load_suite(path, robot).tasks[0]
    assert task.tol(robot).position_m == 0.01
    assert task.tol(robot).orientation_rad == robot.tolerances.orientation_rad


def _segments_cross(p1, p2, p3, p4) -> bool:
    """Whether segments p1p2 and p3p4 properly intersect (orientation test)."""
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (orient(p1, p2, p3) != orient(p1, p2, p4)) and (orient(p3, p4, p1) != orient(p3, p4, p2))


def _inside(point, square) -> bool:
    """Whether a point is strictly inside a convex polygon given counter- or clockwise."""
    def side(i: int) -> float:
        e, d = square[(i + 1) % 4] - square[i], point - square[i]
        return float(np.sign(e[0] * d[1] - e[1] * d[0]))

    signs = [side(i) for i in range(4)]
    return all(s > 0 for s in signs) or all(s < 0 for s in signs)


@pytest.mark.closed_loop
def test_lu_overlap_matches_an_independent_polygon_test(robot):
    """The separating-axis test against edge crossings and containment, over a grid of shapes
    spanning every curvature up to a full circle."""
    from twosr_mpc.model.collision import lus_overlap
    from twosr_mpc.model.geometry import robot_outline

    limit = 0.999 * 2 * np.pi / robot.geometry.segment_length_m
    grid = np.linspace(-limit, limit, 23)
    found = 0
    for k1 in grid:
        for k2 in grid:
            q = np.array([0.1, -0.2, 0.7, k1, k2])
            out = robot_outline(q, robot, n_arc=2)
            a, b = out["lu1"][:4], out["lu2"][:4]
            crossing = any(_segments_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4])
                           for i in range(4) for j in range(4))
            contained = _inside(a[0], b) or _inside(b[0], a)
            assert lus_overlap(q, robot) == (crossing or contained), (k1, k2)
            found += crossing or contained
    assert 0 < found < grid.size ** 2  # both outcomes occur on the grid


def test_task_with_overlapping_lus_is_refused(robot):
    with pytest.raises(InputError, match="make the two LUs overlap"):
        Task.from_arrays("curled", [0, 0, 0, -58.8, -40.1], [0, 0, 0, 0, 0], robot)
    Task.from_arrays("open", [0, 0, 0, 37.91, 37.91], [0, 0, 0, 0, 0], robot)  # the cube grasp
