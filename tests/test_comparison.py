"""The MPC against the greedy baselines (twosr_mpc.analysis.comparison): the per-task faster
greedy, pairing by task, seed, model and slip, and the table the bench and the README use."""

from __future__ import annotations

import pytest

from twosr_mpc.analysis.bench import summarise
from twosr_mpc.analysis.comparison import (
    BASELINES,
    FASTER_GREEDY,
    baseline_row,
    compare,
    comparison_table,
    faster_greedy_rows,
)

#: Savings are computed in floating point from round task times.
SAVING_TOL = 1e-12


def row(task, planner, t, ok=True, seed=0, slip=0.0, switches=2):
    return {"task": task, "planner": planner, "seed": seed, "model": "exact", "slip": slip,
            "success": ok, "task_time_s": t if ok else None,
            "ratio_to_bound": t / 100 if ok else None, "switches": switches,
            "heater_energy_j": 500.0, "compute_p95_s": 0.002}


ROWS = [
    # a: Algorithm 1 faster; b: the weighted variant faster; c: only the weighted one reached
    row("paper-a", "greedy", 300.0), row("paper-a", "greedy-weighted", 400.0),
    row("paper-a", "mpc", 150.0, switches=4),
    row("paper-b", "greedy", 200.0), row("paper-b", "greedy-weighted", 190.0),
    row("paper-b", "mpc", 190.0),
    row("paper-c", "greedy", 0, ok=False), row("paper-c", "greedy-weighted", 250.0),
    row("paper-c", "mpc", 200.0),
    # another group, and a seed that only one planner ran
    row("uniform-a", "greedy", 100.0), row("uniform-a", "mpc", 110.0),
    row("uniform-a", "mpc", 90.0, seed=1),
]


def test_the_faster_greedy_is_chosen_per_task():
    rows = {(r["task"], r["baseline_planner"]): r for r in faster_greedy_rows(ROWS)}
    assert set(rows) == {("paper-a", "greedy"), ("paper-b", "greedy-weighted"),
                         ("paper-c", "greedy-weighted"), ("uniform-a", "greedy")}
    assert all(r["planner"] == FASTER_GREEDY for r in rows.values())
    assert rows["paper-b", "greedy-weighted"]["task_time_s"] == 190.0


def test_when_no_greedy_reached_the_baseline_is_a_failure():
    runs = {"greedy": row("x", "greedy", 0, ok=False),
            "greedy-weighted": row("x", "greedy-weighted", 0, ok=False)}
    assert baseline_row(runs, FASTER_GREEDY) is runs["greedy"]
    assert baseline_row({"mpc": row("x", "mpc", 1.0)}, FASTER_GREEDY) is None
    assert baseline_row(runs, "greedy-weighted") is runs["greedy-weighted"]


def test_compare_against_each_baseline():
    best = compare(ROWS, FASTER_GREEDY, "paper", "paper-")
    assert best is not None and best.pairs == 3
    assert best.mpc_success == 1.0 and best.baseline_success == 1.0
    assert best.slower == ()
    assert best.mean_saving == pytest.approx((0.5 + 0.0 + 0.2) / 3, abs=SAVING_TOL)
    assert best.more_switches == 1            # paper-a: 4 against 2
    assert best.baseline_mean_s == pytest.approx((300.0 + 190.0 + 250.0) / 3)
    alg1 = compare(ROWS, "greedy", "paper", "paper-")
    assert alg1 is not None and alg1.baseline_success == pytest.approx(2 / 3)
    assert alg1.mean_saving == pytest.approx((0.5 + 0.05) / 2, abs=SAVING_TOL)
    weighted = compare(ROWS, "greedy-weighted", "paper", "paper-")
    assert weighted is not None
    assert weighted.mean_saving == pytest.approx((0.625 + 0.0 + 0.2) / 3, abs=SAVING_TOL)
    # the uniform group: seed 0 is slower than greedy, seed 1 has no greedy run beside it
    uni = compare(ROWS, FASTER_GREEDY, "uniform", "uniform-")
    assert uni is not None and uni.pairs == 1 and uni.slower == ("uniform-a",)
    assert compare(ROWS, FASTER_GREEDY, "none", "scenario-") is None


def test_unknown_baseline():
    with pytest.raises(ValueError, match="unknown baseline 'astar'"):
        compare(ROWS, "astar")


def test_the_table_has_a_line_per_group_and_baseline():
    text = comparison_table(ROWS, [("paper", "paper-"), ("uniform", "uniform-")])
    lines = [line for line in text.splitlines() if line.startswith("| paper |")]
    assert [line.split("|")[2].strip() for line in lines] == list(BASELINES)
    assert "| paper | faster greedy | 3 | 246.7 | 23.3% | yes | no (1) | 100% | 100% |" in text
    assert "| uniform | faster greedy | 1 | 100.0 | -10.0% | no (1) | yes | 100% | 100% |" in text
    # greedy-weighted never ran on the uniform task: no line for it
    assert "| uniform | greedy-weighted |" not in text


def test_the_bench_summary_carries_the_comparison():
    text = summarise(ROWS)
    assert "The MPC against the greedy baselines" in text
    assert "| paper | faster greedy | 3 |" in text
    alone = summarise([r for r in ROWS if r["planner"] != "mpc"])
    assert "against the greedy baselines" not in alone


def test_runs_under_the_camera_pair_only_with_runs_under_the_camera():
    from twosr_mpc.analysis.comparison import pair_runs

    rows = [row("paper-a", "greedy", 300.0), row("paper-a", "mpc", 150.0),
            {**row("paper-a", "mpc", 160.0), "sensors": "paper"},
            {**row("paper-a", "greedy", 310.0), "sensors": "paper"}]
    pairs = pair_runs(rows)
    assert len(pairs) == 2  # rows without the column are the ideal sensors'
    by_sensors = {key[6]: group for key, group in pairs.items()}
    assert by_sensors["ideal"]["mpc"]["task_time_s"] == 150.0
    assert by_sensors["paper"]["greedy"]["task_time_s"] == 310.0


def test_runs_with_compute_charged_pair_only_with_runs_with_compute_charged():
    """A realtime MPC run is compared with realtime greedy runs, never with free ones (a
    sweep may hold both, as the realtime benchmark's does)."""
    from twosr_mpc.analysis.comparison import pair_runs

    rows = [row("paper-a", "greedy", 300.0), row("paper-a", "mpc", 150.0),
            {**row("paper-a", "mpc", 151.0), "realtime": True},
            {**row("paper-a", "greedy", 300.5), "realtime": True}]
    pairs = pair_runs(rows)
    assert len(pairs) == 2  # rows without the column had free compute
    by_compute = {key[-1]: group for key, group in pairs.items()}
    assert by_compute[False]["mpc"]["task_time_s"] == 150.0
    assert by_compute[True]["mpc"]["task_time_s"] == 151.0
    assert by_compute[True]["greedy"]["task_time_s"] == 300.5
    table = comparison_table(rows)
    assert table.count("| all | faster greedy | 2 |") == 1  # two pairs, none mixed


def test_the_key_of_a_run_keeps_its_old_form_with_the_ideal_sensors(robot):
    from twosr_mpc.analysis.bench import BenchRun
    from twosr_mpc.config.suites import find_case

    task = find_case("paper-1", robot)
    ideal, camera = BenchRun(task, "mpc"), BenchRun(task, "mpc", sensors="paper")
    assert "sensors" not in ideal.key  # rows of earlier sweeps resume
    assert camera.key.replace("|sensors=paper", "") == ideal.key
