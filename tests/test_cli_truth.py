"""The command line's true robot, wheel rule and sensors: --true-robot, --variation, --wheels,
--sensors, and the bench's --variations / --oracle checks."""

from __future__ import annotations

import json

import pytest

#: A run this short only starts the task: enough to see what the JSON records of the plant.
SHORT_S = "0.5"


def test_variation_records_the_true_robot(cli, tmp_path):
    out = tmp_path / "r.json"
    code, stdout, _ = cli("solve", "--case", "paper-1", "--planner", "greedy", "--max-time",
                          SHORT_S, "--variation", "4", "--json", str(out))
    assert code == 1 and "paper-1" in stdout
    data = json.loads(out.read_text())
    truth = data["true_robot"]
    assert 15.0 <= truth["ambient_c"] <= 35.0 and truth["ambient_offset_c"] != 0.0
    assert 0.85 <= truth["coil_resistance_ratio"] <= 1.15
    assert len(data["heater_switches"]) == 2 and all(n >= 0 for n in data["heater_switches"])
    assert len(data["skid_m"]) == 4


def test_true_robot_file_and_the_default(cli, tmp_path):
    out = tmp_path / "r.json"
    code, _, _ = cli("solve", "--case", "paper-1", "--planner", "greedy", "--max-time", SHORT_S,
                     "--json", str(out))
    assert code == 1
    truth = json.loads(out.read_text())["true_robot"]
    assert truth["ambient_offset_c"] == 0.0 and truth["coil_resistance_ratio"] == 1.0


def test_the_camera_runs_from_the_command_line(cli, tmp_path):
    # the same short start under the camera and without: the camera's frames move the
    # estimate the planner acts on, so the commanded motion differs; the truth is recorded
    out = {}
    for sensors in ("ideal", "paper"):
        path = tmp_path / f"{sensors}.json"
        code, stdout, _ = cli("solve", "--case", "paper-1", "--planner", "greedy", "--max-time",
                              SHORT_S, "--sensors", sensors, "--json", str(path))
        assert code == 1 and "paper-1" in stdout
        out[sensors] = json.loads(path.read_text())
        assert out[sensors]["sensors"] == sensors
    ideal, paper = out["ideal"], out["paper"]
    assert ideal["trajectory"]["q"][0] == paper["trajectory"]["q"][0]  # the same true start
    assert ideal["trajectory"]["v"] != paper["trajectory"]["v"]
    # the exact configuration has no estimation error; the camera's estimate has some
    assert all(v == 0.0 for part in ideal["estimation"].values() for v in part.values())
    assert all(v > 0.0 for v in paper["estimation"]["rms"].values())
    assert paper["estimated_final_error"] != paper["final_error"]


#: Steps of a Case-1 bend of VSS1 (molten, VSS2 solid) in the skid test.
BEND_STEPS = 50
#: Skid distance (m) below which a wheel has not skidded (rounding of the rolling rows).
NO_SKID_M = 1e-9


@pytest.mark.parametrize("rule", ["rolling", "eq1"])
def test_eq1_wheels_skid_and_rolling_ones_do_not(robot, rule):
    """A Case-1 bend by LU1 with VSS1 molten: under eq. 1 wheel 2 is held and skids along its
    rolling direction; rolling with the geometry no wheel skids."""
    import numpy as np

    from twosr_mpc.loop.interfaces import Command
    from twosr_mpc.model.thermal import FibreThermal
    from twosr_mpc.plants import PlantOptions, ThermalPlant

    plant = ThermalPlant(robot, options=PlantOptions(wheel_rule=rule, segments="lumped"))
    plant.reset(np.array([0.25, 0.25, 0.0, 5.0, 0.0]))
    plant.thermal = FibreThermal(robot, initial_melt=[1.0, 0.0])
    for _ in range(BEND_STEPS):
        plant.make_step(Command((1, 0), np.array([0.01, 0.0, 0.0, 0.0, 0.0])))
    skid = plant.skid_m
    assert plant.q[3] > 5.0 + 0.5  # it bent
    if rule == "eq1":
        assert skid[1] > 1e-4 and skid[0] < NO_SKID_M  # wheel 2 skids (0.9 mm here), 1 rolls
    else:
        assert np.all(skid < NO_SKID_M)


@pytest.mark.parametrize(("args", "message"), [
    (["--variation", "-1"], "--variation must be an integer >= 0"),
    (["--variation", "1", "--true-robot", "x.toml"], "not allowed with argument"),
    (["--true-robot", "missing.toml"], "no such file"),
    (["--wheels", "skid"], "invalid choice"),
    (["--sensors", "lidar"], "invalid choice"),
    (["--sensors", "paper", "--plant", "ideal"], "--sensors paper needs the thermal plant"),
])
def test_bad_truth_options_exit_2(cli, tmp_path, args, message):
    code, _, err = cli("solve", "--case", "paper-1", "--max-time", SHORT_S,
                       *[a if not a.endswith(".toml") else str(tmp_path / a) for a in args])
    assert code == 2 and message in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("args", "message"), [
    (["--oracle"], "--oracle needs --variations N"),
    (["--variations", "-2"], "--variations must be >= 0"),
])
def test_bad_bench_truth_options_exit_2(cli, tmp_path, args, message):
    code, _, err = cli("bench", "--planners", "greedy", "--out", str(tmp_path / "b"), *args)
    assert code == 2 and message in err
