"""The sampled-robot figures (twosr_mpc.analysis.true_robots) on rows made by hand."""

from __future__ import annotations

import pytest

from twosr_mpc.analysis.true_robots import (
    HEATER_SWITCHES_PER_SEGMENT,
    per_robot_table,
    targets_table,
    true_robot_figures,
)

#: Ratios compare to this (floating point).
RATIO_TOL = 1e-12


def _row(task: str, planner: str, robot: int, time_s: float | None, oracle: bool = False,
         switches: int = 2, status: str | None = None, moved: int = 0) -> dict:
    return {"task": task, "planner": planner, "seed": 0, "model": "exact", "slip": 0.0,
            "variation": robot, "oracle": oracle, "success": time_s is not None,
            "status": status or ("reached" if time_s is not None else "max_time"),
            "task_time_s": time_s if time_s is not None else float("nan"),
            "heater_switches_max": switches, "part_molten_moves": moved}


ROWS = [
    # robot 0, task a: the MPC 10 % over its oracle, faster than both greedy
    _row("a", "mpc", 0, 220.0), _row("a", "mpc", 0, 200.0, oracle=True),
    _row("a", "greedy", 0, 250.0), _row("a", "greedy-weighted", 0, 240.0),
    # robot 0, task b: the MPC equal to its oracle, slower than the faster greedy, 3 switches
    _row("b", "mpc", 0, 300.0, switches=3), _row("b", "mpc", 0, 300.0, oracle=True),
    _row("b", "greedy", 0, 290.0), _row("b", "greedy-weighted", 0, None, moved=4),
    # robot 1, task a: the MPC ran out of time; greedy failed too (no pair)
    _row("a", "mpc", 1, None), _row("a", "mpc", 1, 210.0, oracle=True),
    _row("a", "greedy", 1, None, status="stalled"), _row("a", "greedy-weighted", 1, None),
]


def test_figures_of_a_sweep():
    f = true_robot_figures(ROWS)
    assert (f.mpc_runs, f.reached, f.max_time) == (3, 2, 1)
    assert f.over_switches == 1 and HEATER_SWITCHES_PER_SEGMENT == 2
    assert sorted(f.oracle_ratios) == pytest.approx([1.0, 1.1], abs=RATIO_TOL)
    assert f.ratio_median == pytest.approx(1.05, abs=RATIO_TOL)
    assert f.ratio_max == pytest.approx(1.1, abs=RATIO_TOL)
    # paired only where the faster greedy reached: robot 0's a (no slower) and b (slower)
    assert (f.no_slower, f.paired) == (1, 2)
    assert f.no_slower_share == pytest.approx(0.5)
    assert f.part_molten_moves == 4
    assert len(f.not_reached) == 4
    assert "a greedy robot 1 (stalled)" in f.not_reached


def test_figures_of_nothing():
    f = true_robot_figures([])
    assert f.mpc_runs == 0 and f.ratio_median is None and f.no_slower_share is None
    text = targets_table([])
    assert "| MPC / oracle, median | — |" in text


def test_tables(robot):
    text = targets_table(ROWS, robot)
    assert "| MPC success | 2/3 |" in text
    assert "| MPC no slower than the faster greedy | 1/2 (50.0 %) |" in text
    assert "Runs that did not reach: " in text
    per = per_robot_table(ROWS, robot).splitlines()
    # robot 0: ratios 1.1 and 1.0 to its oracle; 220/240 and 300/290 to the faster greedy
    assert per[2].startswith("| 0 |")
    assert per[2].endswith("| 1.050 (1.100) | 0.976 (1.034) | 2 |")
    assert len(per) == 3  # robot 1: no MPC run that reached


def test_the_oracle_pairs_only_with_the_run_of_its_sensors_and_seed():
    # the same robot and task under the camera (its own seed) beside the ideal rows of ROWS:
    # each MPC run is judged against the oracle that saw what it saw
    camera = [dict(r, seed=5, sensors="paper") for r in (
        _row("a", "mpc", 0, 231.0), _row("a", "mpc", 0, 210.0, oracle=True),
        _row("a", "greedy", 0, 260.0))]
    f = true_robot_figures(ROWS + camera)
    assert f.mpc_runs == 4
    assert sorted(f.oracle_ratios) == pytest.approx([1.0, 1.1, 1.1], abs=RATIO_TOL)
    alone = true_robot_figures(camera)
    assert alone.oracle_ratios == pytest.approx((1.1,), abs=RATIO_TOL)
    # an MPC run whose oracle ran with other sensors has no ratio
    assert true_robot_figures(camera[:1] + ROWS[1:2]).oracle_ratios == ()
