"""The hybrid plan's measured ceiling: its schedule meets its constraints, each of its times is
the earliest that does, and it lies between the proven bound and what the MPC reaches."""

from __future__ import annotations

import dataclasses

import pytest

from twosr_mpc.analysis.bounds import task_time_lower_bound
from twosr_mpc.analysis.hybrid_ceiling import (
    differential_steps,
    hybrid_schedule_ceiling,
    replay,
)
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.suites import find_case
from twosr_mpc.errors import InputError

pytestmark = pytest.mark.closed_loop

#: The replay simulates the same model from the same start: the same sample, to rounding.
REPLAY_TOL_S = 1e-9


@pytest.fixture(scope="module")
def paper5(robot):
    task = find_case("paper-5", robot)
    return task, hybrid_schedule_ceiling(task, robot)


def test_the_schedule_meets_every_constraint_when_replayed(robot, paper5):
    _, plan = paper5
    out = replay(plan, robot)
    assert out["b_solid_in_single"] and out["a_molten_in_single"]
    assert out["both_molten_in_joint"]
    assert out["done_s"] == pytest.approx(plan.done_s, abs=REPLAY_TOL_S)


@pytest.mark.parametrize(("field", "broken"), [
    ("b_soft_s", "b_solid_in_single"),  # b heated a sample sooner melts into the single bend
    ("cut_a_s", "both_molten_in_joint"),  # a cut a sample sooner is not molten to the end
    ("cut_b_s", "both_molten_in_joint"),
])
def test_each_time_is_the_earliest_that_meets_its_constraint(robot, paper5, field, broken):
    _, plan = paper5
    earlier = dataclasses.replace(plan, **{field: getattr(plan, field) - CONTROL_PERIOD_S})
    assert not replay(earlier, robot)[broken]


def test_the_ceiling_lies_between_the_bound_and_the_mpc(robot, paper5, paper_run):
    task, plan = paper5
    bound = task_time_lower_bound(task, robot).total_s
    assert plan.done_s >= bound
    mpc = paper_run("paper-5", "mpc")
    assert mpc.status == "reached"
    assert mpc.task_time_s >= plan.done_s  # it keeps the switch bound and the set-points


def test_a_task_without_a_differential_part_has_no_hybrid_plan(robot):
    # paper-1 reshapes one segment only
    with pytest.raises(InputError, match="no hybrid plan"):
        differential_steps(find_case("paper-1", robot), robot)
    with pytest.raises(InputError, match="no hybrid plan"):
        hybrid_schedule_ceiling(find_case("paper-1", robot), robot)

