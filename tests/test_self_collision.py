"""The body's self-collision check against an independent one (matplotlib's path intersection),
and task validation by it (the plants' stop is in test_plant.py)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path

from twosr_mpc import InputError
from twosr_mpc.config.tasks import Task
from twosr_mpc.model.collision import _polylines_cross, lus_overlap, self_collision
from twosr_mpc.model.geometry import robot_outline

#: Grid points per curvature axis (up to 0.999 of the full circle) and random configurations.
GRID = 33
RANDOM = 300


def _reference(q, robot) -> bool:
    """Any block through the other block, the other half's segment or end link, or the middle
    link; or the segments across each other: by matplotlib's Path.intersects_path."""
    o = robot_outline(q, robot, n_arc=25)
    blocks = {j: Path(o[f"lu{j}"], closed=True) for j in (1, 2)}
    if blocks[1].intersects_path(blocks[2], filled=True):
        return True
    for j, other in ((1, 2), (2, 1)):
        for part in (f"segment{other}", f"end_link{other}", "middle_link"):
            if blocks[j].intersects_path(Path(o[part]), filled=True):
                return True
    return Path(o["segment1"]).intersects_path(Path(o["segment2"]), filled=False)


def _limit(robot) -> float:
    return 0.999 * 2 * np.pi / robot.geometry.segment_length_m


@pytest.mark.closed_loop
def test_matches_an_independent_intersection_test_on_a_grid(robot):
    ks = np.linspace(-_limit(robot), _limit(robot), GRID)
    outcomes = set()
    for k1 in ks:
        for k2 in ks:
            q = np.array([0.1, -0.2, 0.7, k1, k2])
            hit = self_collision(q, robot)
            assert (hit is not None) == _reference(q, robot), (k1, k2, hit)
            assert (hit == "lu1/lu2") == lus_overlap(q, robot), (k1, k2, hit)
            outcomes.add(hit.split("/")[1] if hit else None)
    # free shapes, blocks through blocks and blocks through the other half all occur
    assert {None, "lu2", "segment1", "segment2"} <= outcomes, outcomes


def test_matches_an_independent_intersection_test_at_random(robot):
    rng = np.random.default_rng(7)
    lim = _limit(robot)
    hits = 0
    for _ in range(RANDOM):
        q = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-lim, lim, 2)]
        hit = self_collision(q, robot)
        assert (hit is not None) == _reference(q, robot), (q, hit)
        hits += hit is not None
    assert 0 < hits < RANDOM


def test_only_the_shape_counts(robot):
    shape = [-78.0, -8.0]  # VSS1 curled back by half a turn: LU1 across segment 2
    assert not lus_overlap([0, 0, 0, *shape], robot)
    names = {self_collision([x, y, phi, *shape], robot)
             for x, y, phi in ((0, 0, 0), (0.3, -0.1, 2.0), (-5.0, 7.0, -3.0))}
    assert names == {"lu1/segment2"}
    assert self_collision([0.25, 0.25, 0.3, 37.91, 37.91], robot) is None  # the cube grasp
    assert self_collision([0.25, 0.25, 0.3, 0.0, 0.0], robot) is None


def test_polylines_cross():
    a = np.array([[0.0, 0.0], [1.0, 1.0]])
    assert _polylines_cross(a, np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert not _polylines_cross(a, np.array([[2.0, 0.0], [3.0, 1.0]]))
    assert not _polylines_cross(a, np.array([[1.0, 1.0], [2.0, 0.0]]))  # touching at an end


def test_task_through_itself_is_refused(robot):
    with pytest.raises(InputError, match=r"make lu1 and segment2 pass through each other"):
        Task.from_arrays("curled", [0, 0, 0, -78.0, -8.0], [0, 0, 0, 0, 0], robot)
    with pytest.raises(InputError, match=r"target: .* make lu2 and segment1 pass through"):
        Task.from_arrays("curled", [0, 0, 0, 0, 0], [0, 0, 0, 8.0, 78.0], robot)
