"""The camera sweep's figures (twosr_mpc.analysis.sensing) on rows made by hand."""

from __future__ import annotations

import math

import pytest

from twosr_mpc.analysis.sensing import RUN_COVERAGE_MARK, sensing_figures, sensing_table

#: Ratios and RMS values compare to this (floating point).
FIG_TOL = 1e-12


def _row(task: str, planner: str, seed: int, time_s: float | None, sensors: str = "paper",
         slip: float = 0.0, est: tuple[float, float, float] | None = None, **extra) -> dict:
    row = {"task": task, "planner": planner, "seed": seed, "model": "exact", "slip": slip,
           "variation": None, "oracle": False, "sensors": sensors,
           "success": time_s is not None, "status": "reached" if time_s else "max_time",
           "task_time_s": time_s}
    if est is not None:
        row.update(estimate_final_position_m=est[0], estimate_final_orientation_rad=est[1],
                   estimate_final_curvature_per_m=est[2])
    row.update(extra)
    return row


ROWS = [
    # paper-1, seeds 0 and 1: the camera 2 % and 10 % slower than the ideal sensors
    _row("paper-1", "mpc", 0, 204.0, est=(3e-4, 3e-3, 0.3), estimate_within_3_sigma_min=0.99),
    _row("paper-1", "mpc", 0, 200.0, sensors="ideal"),
    _row("paper-1", "mpc", 1, 220.0, est=(4e-4, 4e-3, 0.4), estimate_within_3_sigma_min=0.95),
    _row("paper-1", "mpc", 1, 200.0, sensors="ideal"),
    _row("paper-1", "greedy", 0, 250.0, estimate_within_3_sigma_min=1.0),
    _row("paper-1", "greedy", 1, None, estimate_within_3_sigma_min=0.5),
    # uniform-001, seed 0: the MPC does not reach; its ideal run does
    _row("uniform-001", "mpc", 0, None, estimate_within_3_sigma_min=0.1),
    _row("uniform-001", "mpc", 0, 300.0, sensors="ideal"),
    _row("uniform-001", "greedy", 0, 320.0),
    # not counted: a sampled robot, an oracle, an ideal greedy run
    _row("paper-1", "mpc", 2, 100.0, variation=3), _row("paper-1", "mpc", 3, 100.0, oracle=True),
    _row("paper-1", "greedy", 0, 240.0, sensors="ideal"),
    # with slip: its own figures
    _row("paper-1", "mpc", 0, 230.0, slip=0.1, est=(1e-3, 1e-2, 0.5)),
]


def test_figures_of_the_paper_tasks():
    f = sensing_figures(ROWS, "paper-")
    assert f.success == {"mpc": (2, 2), "greedy": (1, 2)}
    assert f.rate("greedy") == pytest.approx(0.5)
    assert f.mpc_camera_s == (204.0, 220.0) and f.mpc_ideal_s == (200.0, 200.0)
    assert f.time_ratio == pytest.approx(212.0 / 200.0, abs=FIG_TOL)
    assert f.estimate_rms == pytest.approx(
        (math.sqrt((9e-8 + 16e-8) / 2), math.sqrt((9e-6 + 16e-6) / 2),
         math.sqrt((0.09 + 0.16) / 2)), abs=FIG_TOL)
    assert f.not_reached == ()
    assert f.within_3_sigma == (0.99, 0.95)


def test_pooled_coverage_weights_runs_by_length_and_leaves_out_runs_that_did_not_reach():
    f = sensing_figures(ROWS, "paper-")
    # the MPC: 0.99 over 204 s and 0.95 over 220 s
    assert f.pooled_within_3_sigma("mpc") == pytest.approx(
        (0.99 * 204.0 + 0.95 * 220.0) / 424.0, abs=FIG_TOL)
    assert f.runs_below_mark("mpc") == 1 and 0.95 < RUN_COVERAGE_MARK <= 0.99
    # greedy's run that did not reach (0.5, no length) is left out
    assert f.pooled_within_3_sigma("greedy") == pytest.approx(1.0, abs=FIG_TOL)
    assert f.runs_below_mark("greedy") == 0
    assert f.pooled_within_3_sigma("greedy-weighted") is None
    # the uniform MPC run did not reach: nothing is pooled, but its share is still listed
    u = sensing_figures(ROWS, "uniform-")
    assert u.pooled_within_3_sigma("mpc") is None and u.within_3_sigma == (0.1,)


def test_a_run_that_did_not_reach_counts_as_infinitely_slow():
    f = sensing_figures(ROWS, "uniform-")
    assert f.success == {"mpc": (0, 1), "greedy": (1, 1)}
    assert f.time_ratio == math.inf
    assert f.not_reached == ("uniform-001 seed 0: max_time",)
    everything = sensing_figures(ROWS)
    assert everything.success["mpc"] == (2, 3)
    # the camera times 204, 220, inf against 200, 200, 300: medians 220 and 200
    assert everything.time_ratio == pytest.approx(1.1, abs=FIG_TOL)


def test_slip_keeps_its_own_figures():
    f = sensing_figures(ROWS, "paper-", slip=0.1)
    assert f.success == {"mpc": (1, 1)} and f.time_ratio is None  # no ideal run with slip
    assert f.estimate_rms == pytest.approx((1e-3, 1e-2, 0.5), abs=FIG_TOL)


def test_the_table_gives_each_group_and_slip():
    text = sensing_table(ROWS)
    assert ("| paper | 0 | 2/2 (100.0 %) | 1/2 (50.0 %) | — | 1.060 | 2 | 0.35, 3.54, 0.354 "
            "| 97.0 % / 95.0 % |") in text
    assert "| uniform | 0 | 0/1 (0.0 %) |" in text and "| paper | 0.1 | 1/1 (100.0 %) |" in text
    assert "slip 0: uniform-001 seed 0: max_time" in text
    pooled = (0.99 * 204.0 + 0.95 * 220.0) / 424.0
    assert (f"(runs below 99 %): slip 0: `mpc` {100 * pooled:.1f} % (1), `greedy` 100.0 % (0)"
            in text)
    assert sensing_table([]).count("\n") == 1  # the header alone
