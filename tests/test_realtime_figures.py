"""The realtime benchmark's figures (:mod:`twosr_mpc.analysis.realtime`) from hand-made rows:
free and charged runs paired by task, failures as infinite times, misses over all the steps, and
the targets checked."""

from __future__ import annotations

import math

import pytest

from twosr_mpc.analysis.realtime import realtime_figures, realtime_table

#: Slack on computed ratios.
RATIO_TOL = 1e-12


def _row(task: str, realtime: bool, time_s: float | None, misses: int = 0, run: int = 0,
         steps: int = 1000, p999_s: float = 0.004, planner: str = "mpc") -> dict:
    return {"task": task, "planner": planner, "model": "exact", "seed": 0, "slip": 0.0,
            "sensors": "ideal", "variation": None, "oracle": False, "realtime": realtime,
            "success": time_s is not None, "status": "reached" if time_s else "stalled",
            "task_time_s": time_s, "deadline_misses": misses, "deadline_miss_run_max": run,
            "compute_steps": steps, "compute_p999_s": p999_s, "compute_max_s": 2 * p999_s,
            "plan_age_p50_s": 0.06 if realtime else 0.0, "plan_age_max_s": 0.3 if realtime
            else 0.0, "modes_latency_max_s": 0.4 if realtime else None,
            "motion_latency_max_s": 0.1 if realtime else None}


ROWS = [
    _row("paper-1", False, 190.0), _row("paper-1", True, 191.0, misses=1, run=1),
    _row("paper-2", False, 200.0), _row("paper-2", True, 202.0),
    _row("uniform-001", False, 100.0), _row("uniform-001", True, None),  # lost with realtime
    _row("uniform-002", False, 300.0),  # no realtime twin: not paired
    _row("paper-1", True, 999.0, planner="greedy"),  # another planner
]


def test_runs_are_paired_by_task_and_a_failure_is_an_infinite_time():
    fig = realtime_figures(ROWS)
    assert fig.reached == ((3, 3), (2, 3))
    assert fig.lost == ("uniform-001",) and fig.gained == ()
    assert sorted(fig.free_s) == [100.0, 190.0, 200.0]
    assert math.isinf(max(fig.realtime_s))
    # medians 190 (free) and 202 (100 lost: inf, 191, 202)
    assert fig.time_ratio == pytest.approx(202.0 / 190.0, abs=RATIO_TOL)
    assert fig.misses == 1 and fig.steps == 3000 and fig.miss_run_max == 1
    assert fig.latency_max_s == {"modes": 0.4, "motion": 0.1}


def test_a_kind_of_task_is_chosen_by_its_prefix():
    fig = realtime_figures(ROWS, prefix="paper-")
    assert fig.reached == ((2, 2), (2, 2))
    assert fig.time_ratio == pytest.approx(196.5 / 195.0, abs=RATIO_TOL)
    assert fig.worst_pair_ratio == pytest.approx(1.01, abs=RATIO_TOL)


def test_the_table_says_which_targets_are_met():
    text = realtime_table(ROWS)
    assert "| paper | 2/2 | 2/2 |" in text
    assert "- NOT met: success unchanged" in text
    assert "- met: deadline misses <= 0.1 % of steps" in text
    assert "reached only with free compute: uniform-001" in text
    assert realtime_table([_row("paper-1", False, 1.0)]).startswith("no task ran both")
