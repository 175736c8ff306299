"""Both planners on generated tasks through the thermal plant: they terminate within their caps
with a named status, never send or record a non-finite number, and the MPC's closed-loop cost
(its own objective: time, heater energy and switches) is never above greedy's.

The tasks are drawn by hypothesis from the paper's workspace (positions, any heading, curvatures
within the limits of mode [1, 0] / [0, 1], each segment reshaped or not); each example runs both
planners in closed loop, so the number of examples is small.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from twosr_mpc.config.random_tasks import WORKSPACE
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import MPCOptions
from twosr_mpc.model.collision import self_collision
from twosr_mpc.model.modes import curvature_limit
from twosr_mpc.simulate import solve

pytestmark = pytest.mark.closed_loop

#: Generated tasks per run (each runs both planners through the thermal plant, 1–10 s).
N_EXAMPLES = 3
#: Simulated-time cap of one run (s): far above the slowest shipped task (~480 s for greedy).
MAX_TIME_S = 1500.0
#: Wall-time cap of one run (s), with the margin of a loaded 2-core machine.
MAX_WALL_S = 120.0
#: The MPC's closed-loop cost may exceed greedy's by at most this (s): floating point only.
COST_SLACK_S = 1e-6
#: Statuses a run may end with (no fault is injected here; a task whose bends must curl the
#: LUs into each other in either order ends in lu_collision, like the far corners below).
STATUSES = {"reached", "max_time", "stalled", "iteration_cap", "wall_time", "lu_collision"}

_OPTIONS = MPCOptions()


def _cost(res) -> float:
    """The MPC's objective evaluated on a closed-loop result."""
    return (res.task_time_s + _OPTIONS.energy_weight_s_per_j * res.heater_energy_j
            + _OPTIONS.switch_cost_s * res.stiffness_switches)


def _task(robot, start_pose, target_pose, k_start, k_target, reshape) -> Task:
    k_end = [k_target[j] if reshape[j] else k_start[j] for j in (0, 1)]
    # a shape that runs the body into itself is not a task (Task refuses it)
    assume(self_collision([*start_pose, *k_start], robot) is None)
    assume(self_collision([*target_pose, *k_end], robot) is None)
    return Task.from_arrays("generated", [*start_pose, *k_start], [*target_pose, *k_end], robot)


def _poses():
    (x0, x1), (y0, y1) = WORKSPACE["x_m"], WORKSPACE["y_m"]
    return st.tuples(st.floats(x0, x1), st.floats(y0, y1), st.floats(-math.pi, math.pi))


@pytest.fixture(scope="module")
def limit(robot) -> float:
    """Curvature bound of the generated tasks: the one-segment modes' limit, less a margin."""
    return 0.9 * min(curvature_limit((1, 0), robot.geometry),
                     curvature_limit((0, 1), robot.geometry))


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(start_pose=_poses(), target_pose=_poses(),
       k_start=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       k_target=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       reshape=st.tuples(st.booleans(), st.booleans()))
@example(start_pose=(0.22, 0.19, -math.pi + 1e-3), target_pose=(0.30, 0.31, math.pi - 1e-3),
         k_start=(1.0, -1.0), k_target=(-1.0, 1.0), reshape=(True, True))  # far corners: no
# order of the two bends keeps the LUs apart
@example(start_pose=(0.26, 0.25, 0.0), target_pose=(0.26, 0.25, 3.0),
         k_start=(0.0, 0.0), k_target=(0.0, 0.0), reshape=(False, False))  # turning on the spot
def test_planners_terminate_finite_and_mpc_costs_no_more(robot, limit, start_pose, target_pose,
                                                        k_start, k_target, reshape):
    task = _task(robot, start_pose, target_pose, [limit * k for k in k_start],
                 [limit * k for k in k_target], reshape)
    results = {}
    for planner in ("greedy", "mpc"):
        t0 = time.perf_counter()
        res = solve(task, robot, planner, max_time_s=MAX_TIME_S, max_wall_s=MAX_WALL_S)
        wall = time.perf_counter() - t0
        assert res.status in STATUSES, (planner, res.status)
        assert wall < MAX_WALL_S + 1.0  # the cap is checked every step (steps take < 1 s)
        assert res.t[-1] <= MAX_TIME_S + 1e-9
        for arr in (res.q, res.v, res.wheel_speed_rad_s, res.compute_s):
            assert np.all(np.isfinite(arr)), planner
        results[planner] = res
    mpc, greedy = results["mpc"], results["greedy"]
    assert mpc.success or mpc.status == "lu_collision", mpc.status
    assert mpc.planner_status.get("greedy", 0) == 0
    if greedy.success:
        assert mpc.success
        assert _cost(mpc) <= _cost(greedy) + COST_SLACK_S
