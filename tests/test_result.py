"""The result schema of twosr_mpc.loop.result: to_dict / from_dict round trips on real runs,
validate's one-line errors for each kind of bad input, and the readers that go through it."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.config.suites import find_case
from twosr_mpc.fileio import jsonable
from twosr_mpc.loop.result import SUMMARY_KEYS, ComputeStats, RunResult, as_result, validate
from twosr_mpc.simulate import solve


@pytest.fixture(scope="module")
def reached(robot) -> RunResult:
    """A short run that reaches its task (the ideal plant: no telemetry)."""
    res = solve(find_case("paper-1", robot), robot, "greedy", plant="ideal")
    assert res.success
    return res


@pytest.fixture(scope="module")
def not_reached(robot) -> RunResult:
    """A thermal run stopped after 3 s (null task time, the thermal telemetry)."""
    res = solve(find_case("paper-2", robot), robot, "greedy", max_time_s=3.0)
    assert res.status == "max_time" and res.telemetry
    return res


@pytest.fixture(scope="module")
def under_camera(robot) -> RunResult:
    """A thermal run under the camera stopped after 3 s (the estimate's covariance recorded)."""
    from twosr_mpc.plants.thermal import PlantOptions

    res = solve(find_case("paper-2", robot), robot, "greedy", max_time_s=3.0,
                plant_options=PlantOptions(sensors="paper", seed=0))
    assert res.status == "max_time" and res.sensors == "paper"
    return res


def as_json(res: RunResult) -> dict:
    """The dict a ``solve --json`` file reads back as."""
    return json.loads(json.dumps(jsonable(res.to_dict()), allow_nan=False))


# --------------------------------------------------------------------------------------------
# Round trips


@pytest.mark.closed_loop
def test_round_trip_of_a_real_run(reached):
    data = reached.to_dict()
    back = RunResult.from_dict(data)
    assert back.to_dict() == data
    assert back.summary() == reached.summary()
    np.testing.assert_array_equal(back.q, reached.q)
    np.testing.assert_array_equal(back.t, reached.t)
    assert back.stiffness == reached.stiffness and back.task == reached.task
    assert back.compute == ComputeStats.of(reached.compute_s)  # kept, though compute_s is not
    assert back.compute_s.size == 0


@pytest.mark.closed_loop
def test_round_trip_of_a_run_under_the_camera(under_camera, reached):
    data = as_json(under_camera)
    back = RunResult.from_dict(data)
    assert back.to_dict() == under_camera.to_dict()
    shares = back.estimate_within_3_sigma
    assert shares is not None and len(shares) == 5
    assert all(0.0 <= v <= 1.0 for v in shares)
    # the share is of steps: a multiple of one step over the run's steps
    steps = len(under_camera.t)
    assert all(abs(v * steps - round(v * steps)) < 1e-9 for v in shares)
    assert back.summary()["estimate_within_3_sigma_min"] == min(shares)
    assert reached.estimate_within_3_sigma is None  # the exact configuration: no covariance
    assert reached.summary()["estimate_within_3_sigma_min"] is None


@pytest.mark.closed_loop
def test_round_trip_through_json_of_a_failed_thermal_run(not_reached):
    data = as_json(not_reached)
    assert data["task_time_s"] is None  # NaN in the result, null in the file
    back = RunResult.from_dict(data)
    assert math.isnan(back.task_time_s) and not back.success
    assert as_json(back) == data
    assert set(back.telemetry) == {"temperature_c", "measured_c", "melt_fraction", "melt_min",
                                   "melt_max", "heater_current_a", "setpoint_c"}
    assert back.summary() == not_reached.summary()
    assert tuple(back.summary()) == SUMMARY_KEYS
    # the result's own dict (NaN task time) passes too
    validate(not_reached.to_dict())


@pytest.mark.closed_loop
def test_a_solve_json_file_reads_back_as_it_was_written(cli, tmp_path):
    path = tmp_path / "r.json"
    code, _, err = cli("solve", "--case", "paper-1", "--planner", "greedy", "--plant", "ideal",
                       "--json", str(path))
    assert code == 0, err
    data = json.loads(path.read_text())
    assert list(data["compute"]) == ["total_s", "steps", "per_step_p50_s", "per_step_p95_s",
                                     "max_s", "per_step_p999_s", "realtime", "deadline_misses",
                                     "deadline_miss_run_max", "plan_age_p50_s", "plan_age_p95_s",
                                     "plan_age_max_s", "lanes", "wall_s"]
    assert data["compute"]["realtime"] is False and data["compute"]["deadline_misses"] == 0
    back = RunResult.from_dict(data)
    assert back.wall_s == data["compute"]["wall_s"] > 0
    assert as_json(back) == data


@pytest.mark.closed_loop
def test_summary_is_the_bench_row_part_of_a_result(reached, not_reached):
    s = reached.summary()
    assert tuple(s) == SUMMARY_KEYS
    assert s["task_time_s"] == reached.task_time_s and s["switches"] == reached.stiffness_switches
    assert s["compute_p95_s"] == float(np.percentile(reached.compute_s, 95))
    assert s["wall_s"] is None  # not measured by solve
    assert not_reached.summary()["task_time_s"] is None


@pytest.mark.closed_loop
def test_unknown_keys_outside_the_trajectory_are_ignored(reached):
    data = as_json(reached)
    data["comment"] = "written by hand"
    data["compute"]["note"] = 1
    validate(data)
    assert "comment" not in RunResult.from_dict(data).to_dict()


# --------------------------------------------------------------------------------------------
# validate


def _traj(key, value):
    return lambda r: r["trajectory"].__setitem__(key, value(r) if callable(value) else value)


def _n(r) -> int:
    return len(r["trajectory"]["t"])


BAD = [
    ("no-compute", lambda r: r.pop("compute"), r"^result has no 'compute'$"),
    ("no-plant-robot", lambda r: [r.pop("plant"), r.pop("robot")],
     r"^result has no 'plant', 'robot'$"),
    ("success-str", lambda r: r.update(success="yes"), "success must be true or false"),
    ("status-int", lambda r: r.update(status=3), "result status must be a string, got 3"),
    ("task-list", lambda r: r.update(task=[1]), r"result\['task'\] must be an object, got list"),
    ("task-no-name", lambda r: r["task"].pop("name"), r"result\['task'\] has no 'name'"),
    ("task-name-int", lambda r: r["task"].update(name=7), "task name must be a string"),
    ("start-4", lambda r: r["task"].update(start=[0, 0, 0, 0]), "task start must be 5 numbers, "
                                                                "got 4"),
    ("target-str", lambda r: r["task"].update(target=[0, 0, 0, 0, "x"]),
     "task target must be a rectangular array of numbers"),
    ("traj-none", lambda r: r.update(trajectory=None), "trajectory must be an object"),
    ("no-t", lambda r: r["trajectory"].pop("t"), r"^trajectory has no 't'$"),
    ("t-2d", _traj("t", lambda r: [[x] for x in r["trajectory"]["t"]]),
     r"trajectory t must have shape \(n,\), got \(\d+, 1\)"),
    ("t-empty", _traj("t", []), "^the trajectory is empty$"),
    ("t-backwards", _traj("t", lambda r: r["trajectory"]["t"][::-1]), "non-decreasing"),
    ("t-null", _traj("t", lambda r: [None] + r["trajectory"]["t"][1:]),
     "trajectory t must be finite"),
    ("q-width", _traj("q", lambda r: [row[:4] for row in r["trajectory"]["q"]]),
     r"trajectory q must have shape \(n, 5\), got \(\d+, 4\)"),
    ("q-short", _traj("q", lambda r: r["trajectory"]["q"][:-1]),
     r"trajectory q has (\d+) samples, t has (?!\1)\d+"),
    ("q-inf", _traj("q", lambda r: [[math.inf] * 5] + r["trajectory"]["q"][1:]),
     "trajectory q must be finite"),
    ("q-ragged", _traj("q", lambda r: [[0.0]] + r["trajectory"]["q"][1:]),
     "trajectory q must be a rectangular array of numbers"),
    ("q-text", _traj("q", lambda r: [["0"] * 5] * _n(r)),
     "trajectory q must be a rectangular array of numbers"),
    ("q-bools", _traj("q", lambda r: [[True] * 5] * _n(r)),
     "trajectory q must be a rectangular array of numbers"),
    ("q-huge-int", _traj("q", lambda r: [[10**400] * 5] * _n(r)),
     "trajectory q must be a rectangular array of numbers"),
    ("sigma-2", _traj("sigma", lambda r: [[2, 0]] * _n(r)),
     r"trajectory sigma must hold only 0 \(rigid\) and 1 \(soft\)"),
    ("sigma-vs-stiffness", _traj("sigma", lambda r: [[1, 0]] * _n(r)),
     r"trajectory sigma \[1, 0\] at sample 0 does not match its stiffness \['rigid', 'rigid'\]"),
    ("stiffness-state", _traj("stiffness", lambda r: [["rigid", "mushy"]] * _n(r)),
     r"trajectory stiffness must be \d+ pairs of rigid, soft, transitioning"),
    ("stiffness-short", _traj("stiffness", lambda r: r["trajectory"]["stiffness"][1:]),
     r"trajectory stiffness must be \d+ pairs"),
    ("v-short", _traj("v", lambda r: r["trajectory"]["v"][1:]), r"trajectory v has \d+ samples"),
    ("wheels-3", _traj("wheel_speed_rad_s", lambda r: [[0.0] * 3] * _n(r)),
     r"trajectory wheel_speed_rad_s must have shape \(n, 4\)"),
    ("temperature-3", _traj("temperature_c", lambda r: [[20.0] * 3] * _n(r)),
     r"trajectory temperature_c must have shape \(n, 2\), got \(\d+, 3\)"),
    ("telemetry-scalar", _traj("extra_signal", 1.0),
     "trajectory extra_signal must be an array of one value per sample, got a scalar"),
    ("telemetry-short", _traj("extra_signal", [1.0]), r"trajectory extra_signal has 1 samples"),
    ("mode-sequence", lambda r: r.update(mode_sequence=[[1, 1]]),
     "mode_sequence does not match the trajectory's stiffness"),
    ("switches", lambda r: r.update(stiffness_switches=r["stiffness_switches"] + 1),
     "stiffness_switches does not match"),
    ("switches-bool", lambda r: r.update(stiffness_switches=False),
     "stiffness_switches must be an integer >= 0, got False"),
    ("time-null-reached", lambda r: r.update(task_time_s=None),
     r"task_time_s \(the task was reached\) must be a finite number >= 0, got None"),
    ("time-when-failed", lambda r: r.update(success=False),
     "task_time_s must be null when the task was not reached"),
    ("final-error-key", lambda r: r["final_error"].pop("curvature_per_m"),
     r"result\['final_error'\] has no 'curvature_per_m'"),
    ("final-error-str", lambda r: r["final_error"].update(position_m="0"),
     "final_error position_m must be a finite number >= 0 or null"),
    ("energy-negative", lambda r: r.update(heater_energy_j=-1.0),
     "heater_energy_j must be a finite number >= 0, got -1.0"),
    ("energy-huge", lambda r: r.update(heater_energy_j=10**400),
     "heater_energy_j must be a finite number >= 0, got an integer of 1329 bits"),
    ("saturated-float", lambda r: r.update(saturated_steps=1.5),
     "saturated_steps must be an integer >= 0"),
    ("planner-status", lambda r: r.update(planner_status={"ok": -1}),
     "planner_status must map names to integers >= 0"),
    ("compute-steps", lambda r: r["compute"].pop("steps"), r"result\['compute'\] has no 'steps'"),
    ("compute-steps-negative", lambda r: r["compute"].update(steps=-1),
     "compute steps must be an integer >= 0"),
    ("compute-p95-null", lambda r: r["compute"].update(per_step_p95_s=None),
     "compute per_step_p95_s must be a finite number >= 0"),
    ("wall-inf", lambda r: r["compute"].update(wall_s=math.inf), "compute wall_s must be"),
    ("within-3-sigma-key", lambda r: r.update(estimate_within_3_sigma={"x_m": 1.0}),
     r"result\['estimate_within_3_sigma'\] has no 'y_m'"),
    ("within-3-sigma-share", lambda r: r.update(estimate_within_3_sigma=dict.fromkeys(
        ("x_m", "y_m", "phi_rad", "kappa1_per_m", "kappa2_per_m"), 1.5)),
     r"estimate_within_3_sigma x_m must be a share in \[0, 1\], got 1.5"),
]


@pytest.mark.parametrize(("mutate", "match"), [(m, x) for _, m, x in BAD],
                         ids=[name for name, _, _ in BAD])
@pytest.mark.closed_loop
def test_validate_names_the_problem_in_one_line(not_reached, reached, mutate, match):
    # a successful run for the task-time checks, the thermal one (telemetry) for the others
    base = reached if "time" in match or "switches" in match else not_reached
    data = as_json(base)  # a fresh copy
    mutate(data)
    with pytest.raises(InputError, match=match) as err:
        validate(data)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match=match):  # from_dict refuses it the same way
        RunResult.from_dict(data)


@pytest.mark.parametrize("value", [None, [1, 2], "result", 3.0])
def test_validate_needs_a_mapping(value):
    with pytest.raises(InputError, match=r"^result must be a mapping, got \w+$"):
        validate(value)


@pytest.mark.closed_loop
def test_a_failed_run_may_have_a_nan_or_null_final_error(not_reached):
    data = as_json(not_reached)
    data["final_error"]["position_m"] = None
    back = RunResult.from_dict(data)
    assert math.isnan(back.final_error.position_m)
    assert back.summary()["final_position_m"] is None
    assert as_json(back) == data


@pytest.mark.closed_loop
def test_as_result(reached):
    assert as_result(reached) is reached
    assert as_result(reached.to_dict()).to_dict() == reached.to_dict()
    with pytest.raises(InputError, match="^result must be a mapping or a RunResult, got int$"):
        as_result(3)
    broken = copy.copy(reached)
    broken.q = reached.q[:, :4]
    with pytest.raises(InputError, match=r"trajectory q must have shape \(n, 5\)"):
        as_result(broken)


# --------------------------------------------------------------------------------------------
# The command line: a bad result file is exit code 2 and one line


@pytest.mark.closed_loop
def test_cli_animate_of_a_bad_result_exits_2_with_one_line(cli, tmp_path, reached):
    data = as_json(reached)
    del data["trajectory"]["q"]
    path = tmp_path / "r.json"
    path.write_text(json.dumps(data))
    code, out, err = cli("animate", str(path), "--out", str(tmp_path / "r.gif"))
    assert code == 2 and out == ""
    assert err == "twosr-mpc: error: cannot animate result: trajectory has no 'q'\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


@pytest.mark.closed_loop
def test_cli_animate_reads_a_file_of_another_run(cli, tmp_path, reached):
    path = tmp_path / "r.json"
    path.write_text(json.dumps(as_json(reached)))
    code, out, err = cli("animate", str(path), "--out", str(tmp_path / "r.gif"),
                         "--max-frames", "3", "--size", "320x240")
    assert code == 0, err
    assert "3 frames" in out and (tmp_path / "r.gif").is_file()
