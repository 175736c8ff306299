"""The shipped task suites: paper, the two random (generated) suites and the paper's scenarios."""

from __future__ import annotations

import importlib.util
import math
from collections import Counter
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from twosr_mpc.config.random_tasks import random_tasks
from twosr_mpc.config.suites import DEFAULT_SUITE_FILES, default_suites, load_suite
from twosr_mpc.errors import InputError
from twosr_mpc.model.geometry import robot_outline

ROOT = Path(__file__).resolve().parent.parent
MODELS = resources.files("twosr_mpc.config.data")
KIND_TOL = 1.0  # 1/m: a curvature change below this is "not reshaped"


def _load_script():
    spec = importlib.util.spec_from_file_location(
        "make_random_suite", ROOT / "benchmarks" / "make_random_suite.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _suite(name: str, robot):
    with resources.as_file(MODELS.joinpath(name)) as p:
        return load_suite(p, robot)


def _limit(robot) -> float:
    return 2.0 * math.pi / robot.geometry.segment_length_m


def _kind(task) -> int:
    d = np.abs(task.target_q[3:] - task.start_q[3:]) >= KIND_TOL
    return int(d[0]) + 2 * int(d[1])


def _poly_dist(p: np.ndarray, q: np.ndarray) -> float:
    """Smallest distance between two closed polylines (vertex-to-edge, both ways)."""
    best = math.inf
    for a_pts, b_pts in ((p, q), (q, p)):
        for v in a_pts[:-1]:
            for a, b in zip(b_pts[:-1], b_pts[1:], strict=True):
                ab = b - a
                t = np.clip(np.dot(v - a, ab) / np.dot(ab, ab), 0.0, 1.0)
                best = min(best, float(np.linalg.norm(v - (a + t * ab))))
    return best


def lu_gap_m(q, robot) -> float:
    o = robot_outline(q, robot)
    return _poly_dist(o["lu1"], o["lu2"])


@pytest.mark.parametrize("fname", DEFAULT_SUITE_FILES)
def test_each_shipped_suite_loads(fname, robot):
    suite = _suite(fname, robot)
    assert suite.tasks
    lim = _limit(robot)
    for task in suite.tasks:
        assert np.all(np.abs(task.start_q[3:]) <= lim)
        assert np.all(np.abs(task.target_q[3:]) <= lim)


def test_new_suites_are_shipped_by_default(robot):
    assert {"random_tasks.toml", "uniform_tasks.toml", "scenarios.toml"} <= set(
        DEFAULT_SUITE_FILES)
    names = [s.name for s in default_suites(robot)]
    assert names == ["paper", "random", "uniform", "scenarios"]
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '"twosr_mpc.config.data" = ["*.toml"]' in pyproject


def test_random_suite_size_names_limits_and_kinds(robot):
    suite = _suite("random_tasks.toml", robot)
    n = len(suite.tasks)
    assert n >= 50
    assert len({t.name for t in suite.tasks}) == n
    lim = _limit(robot)
    for t in suite.tasks:
        assert np.all(np.abs(np.r_[t.start_q[3:], t.target_q[3:]]) <= min(lim, 40.0))
    counts = Counter(_kind(t) for t in suite.tasks)
    # a quarter each: none, VSS1 only, VSS2 only, both
    assert all(abs(counts[k] - n / 4) <= 1 for k in range(4)), counts
    assert counts == {0: 15, 1: 15, 2: 15, 3: 15}
    # reshaped segments really need reshaping (>= 3 1/m, less the 0.01 rounding)
    for t in suite.tasks:
        d = np.abs(t.target_q[3:] - t.start_q[3:])
        assert np.all((d == 0.0) | (d >= 2.99))


def test_uniform_suite_draws_whole_configurations(robot):
    suite = _suite("uniform_tasks.toml", robot)
    n = len(suite.tasks)
    assert n >= 50
    assert all(t.name == f"uniform-{i + 1:03d}" for i, t in enumerate(suite.tasks))
    lo, hi = -40.0, 40.0
    for t in suite.tasks:
        q = np.r_[t.start_q, t.target_q]
        assert np.all((q[[3, 4, 8, 9]] >= lo) & (q[[3, 4, 8, 9]] <= hi))
        assert np.all((q[[0, 5]] >= 0.22) & (q[[0, 5]] <= 0.30))
        assert np.all((q[[1, 6]] >= 0.19) & (q[[1, 6]] <= 0.31))
        assert np.all((q[[2, 7]] >= -1.0) & (q[[2, 7]] <= 1.0))
    # independent draws: reshaping one segment only is rare and reshaping none rarer still
    counts = Counter(_kind(t) for t in suite.tasks)
    assert counts[3] >= 0.9 * n, counts
    # and not the kinds suite's tasks again
    kinds = _suite("random_tasks.toml", robot)
    assert not {t.start for t in suite.tasks} & {t.start for t in kinds.tasks}


@pytest.mark.parametrize(("mix", "fname"), [("kinds", "random_tasks.toml"),
                                            ("uniform", "uniform_tasks.toml")])
def test_shipped_random_file_equals_fresh_generation(robot, tmp_path, mix, fname):
    script = _load_script()
    shipped = MODELS.joinpath(fname).read_text(encoding="utf-8")
    assert script.render(robot, mix=mix) == shipped
    out = tmp_path / "r.toml"
    assert script.main(["--mix", mix, "--out", str(out)]) == 0
    first = out.read_bytes()
    assert script.main(["--mix", mix, "--out", str(out)]) == 0
    assert out.read_bytes() == first == shipped.encode("utf-8")
    assert f"seed={script.SEED}" in shipped and f'Distribution, mix="{mix}":' in shipped


def test_random_tasks_refuses_an_unknown_mix(robot):
    with pytest.raises(InputError, match="unknown mix 'stratified'"):
        random_tasks(robot, 4, seed=1, mix="stratified")


@pytest.mark.parametrize(("name", "j", "r"), [
    ("cylinder-vss1-r30", 0, 0.030), ("cylinder-vss1-r50", 0, 0.050),
    ("cylinder-vss2-r30", 1, 0.030), ("cylinder-vss2-r50", 1, 0.050),
])
def test_cylinder_scenarios_conform_with_curvature_one_over_r(name, j, r, robot):
    task = _suite("scenarios.toml", robot).get(name)
    assert task.target_q[3 + j] == pytest.approx(1.0 / r, abs=1e-3)
    assert task.target_q[3 + (1 - j)] == 0.0
    assert np.all(task.start_q[3:] == 0.0)
    # the body moves only slightly to reach the object
    assert np.hypot(*(task.target_q[:2] - task.start_q[:2])) <= 0.02


def test_cube_grasp_gap_matches_cube_side_and_carry_is_rigid(robot):
    suite = _suite("scenarios.toml", robot)
    grasp, carry = suite.get("cube-grasp"), suite.get("cube-carry")
    k = grasp.target_q[3:]
    assert k[0] == k[1] > 0.0
    assert lu_gap_m(grasp.target_q, robot) == pytest.approx(0.040, abs=0.002)
    assert lu_gap_m(grasp.start_q, robot) > 0.060  # open (straight) before the grasp
    # carry: starts where the grasp ends, curvatures unchanged, 10 cm rigid translation
    np.testing.assert_array_equal(carry.start_q, grasp.target_q)
    np.testing.assert_array_equal(carry.target_q[2:], carry.start_q[2:])
    assert np.hypot(*(carry.target_q[:2] - carry.start_q[:2])) == pytest.approx(0.10, abs=1e-9)
