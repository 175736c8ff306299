"""The hybrid plan's measured ceiling: its schedule meets its constraints, each of its times is
the earliest that does, and it lies between the proven bound and what the MPC reaches."""

from __future__ import annotations

import dataclasses

import pytest

from twosr_mpc.analysis.bounds import task_time_lower_bound
from twosr_mpc.analysis.hybrid_ceiling import (
    cycle_ceiling,
    differential_steps,
    hybrid_schedule_ceiling,
    replay,
    replay_sequential,
    sequential_ceiling,
    setpoint_ceiling_s,
)
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.suites import find_case
from twosr_mpc.errors import InputError

pytestmark = pytest.mark.closed_loop

#: The replay simulates the same model from the same start: the same sample, to rounding.
REPLAY_TOL_S = 1e-9
#: The sequential ceiling of uniform-028 lies below this (greedy's sequential run: 295 s).
SEQUENTIAL_ABOVE_S = 290.0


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



def _replay_cycle(plan, robot, cut_s: float) -> tuple[bool, float]:
    """One segment of the nodal model heated at the soft set-point until ``cut_s``, then at
    the rigid one: whether it is molten at every start of the plan's bend, and its first solid
    sample after the cut, less the slack."""
    import math

    from twosr_mpc.analysis.bounds import THERMAL_SLACK_S
    from twosr_mpc.model.thermal_nodes import NodalFibreThermal

    th = robot.thermal
    dt = CONTROL_PERIOD_S
    melt, cut = round(plan.melt_s / dt), round(cut_s / dt)
    sim = NodalFibreThermal(robot)
    molten = True
    for k in range(round(600.0 / dt)):
        if melt <= k < melt + plan.bend_steps:
            molten = molten and sim.stiffness[0] == "soft"
        if k > cut and sim.stiffness[0] == "rigid":
            return molten, k * dt - THERMAL_SLACK_S
        sp = th.soft_setpoint_c if k < cut else th.rigid_setpoint_c
        sim.step([sp, th.rigid_setpoint_c], dt)
    return molten, math.inf


@pytest.mark.parametrize("name", ["paper-1", "paper-2"])
def test_the_one_cycle_ceiling_is_met_and_its_cut_the_earliest(robot, name, paper_run):
    """paper-1 and paper-2 reshape one segment: the one-cycle plan replayed is molten through
    its bend and done at its done time; cut a sample sooner it is not molten through it; it
    lies between the proven bound and the MPC."""
    task = find_case(name, robot)
    plan = cycle_ceiling(task, robot)
    molten, done = _replay_cycle(plan, robot, plan.cut_s)
    assert molten and done == pytest.approx(plan.done_s, abs=REPLAY_TOL_S)
    assert not _replay_cycle(plan, robot, plan.cut_s - CONTROL_PERIOD_S)[0]
    bound = task_time_lower_bound(task, robot).total_s
    assert bound <= plan.done_s == setpoint_ceiling_s(task, robot)
    assert paper_run(name, "mpc").task_time_s >= plan.done_s


def test_the_setpoint_ceiling_picks_the_plan_of_the_task(robot):
    """A differential task gets the hybrid plan's ceiling; a task that reshapes nothing has
    none; one with a differential part has no one-cycle plan."""
    task = find_case("paper-4", robot)
    assert setpoint_ceiling_s(task, robot) == hybrid_schedule_ceiling(task, robot).done_s
    with pytest.raises(InputError, match="no one bend does it"):
        cycle_ceiling(task, robot)
    still = dataclasses.replace(task, target=task.start)
    assert setpoint_ceiling_s(still, robot) is None
    with pytest.raises(InputError, match="reshapes no segment"):
        cycle_ceiling(still, robot)


def test_a_task_whose_hybrid_collides_gets_the_sequential_ceiling(robot):
    """uniform-028's single bend ends in self-collision whichever segment bends: no hybrid
    plan; its set-point ceiling is the sequential plan's, which meets its constraints when
    replayed, is done at its done time, and lies between the (sequential) bound and greedy's
    sequential 295 s; its b heated a sample later melts a sample after a is solid."""
    task = find_case("uniform-028", robot)
    with pytest.raises(InputError, match="curls the body into itself"):
        hybrid_schedule_ceiling(task, robot)
    plan = sequential_ceiling(task, robot)
    assert setpoint_ceiling_s(task, robot) == plan.done_s
    out = replay_sequential(plan, robot)
    assert out["a_bend"] and out["b_bend"]
    assert out["done_s"] == pytest.approx(plan.done_s, abs=REPLAY_TOL_S)
    assert plan.b_bend_s == plan.a_solid_s  # b molten in time, no later
    late = replay_sequential(dataclasses.replace(plan, b_soft_s=plan.b_soft_s + CONTROL_PERIOD_S),
                             robot)
    assert not late["b_bend"]  # b heated a sample later is not yet molten at a's solid sample
    assert task_time_lower_bound(task, robot).total_s <= plan.done_s < SEQUENTIAL_ABOVE_S
    with pytest.raises(InputError, match="does not reshape both segments"):
        sequential_ceiling(find_case("paper-1", robot), robot)
