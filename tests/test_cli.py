"""The command line: summaries, JSON output, exit codes and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

REQUIRED_KEYS = {"success", "task_time_s", "stiffness_switches", "mode_sequence", "final_error",
                 "compute", "trajectory"}


@pytest.mark.closed_loop
def test_solve_case_writes_json_and_plot(cli, tmp_path):
    """One run of a paper task through the thermal plant: its JSON (with the thermal fields)
    and its plot, and nothing else, in the directory."""
    path, png = tmp_path / "r.json", tmp_path / "p.png"
    code, out, err = cli("solve", "--case", "paper-1", "--json", str(path), "--plot", str(png))
    assert code == 0, err
    assert "paper-1: reached in" in out and "heater energy" in out
    data = json.loads(path.read_text())
    assert REQUIRED_KEYS <= set(data)
    assert data["success"] is True
    assert set(data["final_error"]) == {"position_m", "orientation_rad", "curvature_per_m"}
    assert data["final_error"]["position_m"] <= 0.002
    assert "total_s" in data["compute"]
    traj = data["trajectory"]
    n = len(traj["t"])
    assert n > 10
    assert len(traj["q"]) == n and len(traj["q"][0]) == 5
    assert len(traj["sigma"]) == n and len(traj["wheel_speed_rad_s"][0]) == 4
    assert data["mode_sequence"][0] == [0, 0] and data["mode_sequence"][-1] == [0, 0]
    assert data["task_time_s"] == pytest.approx(traj["t"][-1])
    assert data["plant"] == "thermal"
    assert data["heater_energy_j"] > 0 and data["saturated_steps"] >= 0
    for key in ("temperature_c", "melt_fraction", "heater_current_a"):
        assert len(traj[key]) == n and len(traj[key][0]) == 2
    assert max(f for pair in traj["melt_fraction"] for f in pair) == pytest.approx(1.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png", "r.json"]


@pytest.mark.closed_loop
def test_solve_start_target_with_negative_numbers(cli):
    code, out, _ = cli("solve", "--start", "-0.1,0.1,0,-10,5",
                           "--target", "-0.12,0.1,0.2,-10,5", "--model", "paper")
    assert code == 0
    assert "custom: reached" in out and "paper model" in out


@pytest.mark.closed_loop
def test_solve_not_reached_exits_1(cli, tmp_path):
    path = tmp_path / "r.json"
    code, out, _ = cli("solve", "--start", "0,0,0,0,0", "--target", "0.5,0,0,30,30",
                           "--max-time", "0.2", "--json", str(path))
    assert code == 1
    assert "NOT reached (max_time)" in out
    data = json.loads(path.read_text())
    assert data["success"] is False and data["task_time_s"] is None


def test_simulate(cli, tmp_path):
    path = tmp_path / "s.json"
    code, out, _ = cli("simulate", "--start", "0,0,0,0,0", "--sigma", "1,0",
                           "--velocity", "0.02,0,0,0,0", "--duration", "1", "--json", str(path))
    assert code == 0 and "completed" in out
    data = json.loads(path.read_text())
    assert len(data["t"]) == 101 and data["q"][-1][3] > 1.0


def test_simulate_stops_at_curvature_limit_exits_1(cli):
    code, out, _ = cli("simulate", "--start", "0,0,0,150,0", "--sigma", "1,0",
                           "--velocity", "0.05,0,0,0,0", "--duration", "5")
    assert code == 1 and "curvature_limit" in out


BAD = [
    (["solve", "--case", "nope"], "unknown case 'nope'"),
    (["solve", "--start", "1,2,3", "--target", "0,0,0,0,0"], "--start needs 5 comma-separated"),
    (["solve", "--start", "0,0,0,0,0", "--target", "0,0,x,0,0"],
     "--target: item 3 is not a number"),
    (["solve", "--start", "0,0,nan,0,0", "--target", "0,0,0,0,0"], "item 3 must be finite"),
    (["solve", "--start", "0,0,inf,0,0", "--target", "0,0,0,0,0"], "item 3 must be finite"),
    (["solve", "--start", "0,0,0,200,0", "--target", "0,0,0,0,0"], "kappa1 = 200 1/m is beyond"),
    (["solve", "--start", "0,0,0,0,0"], "--start needs --target"),
    (["solve", "--case", "paper-1", "--target", "0,0,0,0,0"], "--target goes with --start"),
    (["solve", "--case", "paper-1", "--model", "spline"], "invalid choice: 'spline'"),
    (["solve", "--case", "paper-1", "--planner", "astar"], "invalid choice: 'astar'"),
    (["solve", "--case", "paper-1", "--robot", "/no/such/robot.toml"], "no such file"),
    (["solve", "--case", "paper-1", "--json", "/no/such/dir/r.json"], "does not exist"),
    (["solve", "--case", "paper-1", "--plot", "out.jpg"], "must end in .png"),
    (["solve", "--case", "paper-1", "--max-time", "-1"], "--max-time must be"),
    (["solve"], "one of the arguments --start --case is required"),
    (["simulate", "--start", "0,0,0,0,0", "--sigma", "0.5,0", "--velocity", "0,0,0,0,0",
      "--duration", "1"], "--sigma must be two values of 0"),
    (["simulate", "--start", "0,0,0,0,0", "--sigma", "0,0", "--velocity", "0,0,0,0",
      "--duration", "1"], "--velocity needs 5"),
    (["simulate", "--start", "0,0,0,0,0", "--sigma", "0,0", "--velocity", "0,0,0,0,0",
      "--duration", "nan"], "--duration must be a finite number"),
    (["simulate", "--start", "0,0,0,0,0", "--sigma", "0,0", "--velocity", "0,0,0,0,0",
      "--duration", "1", "--dt", "0"], "--dt must be a finite number > 0"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[" ".join(a)[:40] for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(cli, tmp_path, args, message):
    code, out, err = cli(*args)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_invalid_robot_file(cli, tmp_path):
    robot = tmp_path / "r.toml"
    robot.write_text('name = "x"\n[geometry]\nsegment_length_m = -1\n')
    code, _, err = cli("solve", "--case", "paper-1", "--robot", str(robot))
    assert code == 2 and "r.toml" in err and "segment_length_m must be > 0" in err


def test_bad_input_writes_no_output(cli, tmp_path):
    path = tmp_path / "r.json"
    code, _, _ = cli("solve", "--case", "nope", "--json", str(path))
    assert code == 2 and not path.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.closed_loop
def test_console_script_runs_without_traceback(tmp_path):
    """The installed entry point, in a subprocess, as a user runs it."""
    proc = subprocess.run([sys.executable, "-m", "twosr_mpc.cli", "solve", "--case", "paper-77"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert err.startswith("twosr-mpc: error: unknown case 'paper-77': known cases are "
                          "paper-1, paper-2, paper-3, paper-4, paper-5, ")
    assert len(err.splitlines()) == 1 and "more (see paper_tasks.toml" in err


@pytest.mark.closed_loop
def test_solve_with_injected_fault_exits_1(cli, tmp_path):
    path = tmp_path / "r.json"
    code, out, _ = cli("solve", "--case", "paper-1", "--fault", "heater_open:1",
                           "--json", str(path))
    assert code == 1 and "NOT reached (heater_fault)" in out
    data = json.loads(path.read_text())
    assert data["status"] == "heater_fault" and len(data["trajectory"]["t"]) > 1


@pytest.mark.closed_loop
def test_thermal_command(cli, tmp_path):
    path = tmp_path / "th.json"
    code, out, _ = cli("thermal", "--json", str(path))
    assert code == 0
    assert "fully molten after" in out and "inner loop: gain margin" in out
    data = json.loads(path.read_text())
    assert 90.0 <= data["melt_s"] <= 110.0 and 81.0 <= data["solidify_s"] <= 99.0
    assert data["margins"]["outer"]["phase_margin_deg"] >= 45.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["solve", "--case", "paper-1", "--fault", "heater_open"], "--fault must look like"),
        (["solve", "--case", "paper-1", "--fault", "fire:0"], "unknown fault 'fire'"),
        (["solve", "--case", "paper-1", "--fault", "heater_open:5"], "index from 0 to 1"),
        (["solve", "--case", "paper-1", "--fault", "heater_open:0@x"], "time is not a number"),
        (["solve", "--case", "paper-1", "--slip", "-0.1"], "--slip must be"),
        (["solve", "--case", "paper-1", "--plant", "magic"], "invalid choice: 'magic'"),
        (["thermal", "--start-c", "70"], "--start-c must be above 0 C"),
        (["thermal", "--start-c", "0"], "--start-c must be above 0 C"),
        (["thermal", "--start-c", "nan"], "--start-c must be finite"),
    ],
)
def test_bad_plant_options_exit_2(cli, args, message):
    code, _, err = cli(*args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.closed_loop
def test_solve_animate_and_animate_command_write_gifs(cli, tmp_path):
    from PIL import Image

    result, gif = tmp_path / "r.json", tmp_path / "r.gif"
    code, out, _ = cli("solve", "--case", "paper-1", "--plant", "ideal", "--json", str(result),
                       "--animate", str(gif))
    assert code == 0 and "animation:" in out
    with Image.open(gif) as im:
        assert im.n_frames > 1 and im.size == (560, 420)
    again = tmp_path / "again.gif"
    code, out, _ = cli("animate", str(result), "--out", str(again), "--max-frames", "12",
                       "--size", "320x240")
    assert code == 0 and "12 frames" in out
    with Image.open(again) as im:
        assert im.n_frames == 12 and im.size == (320, 240)


@pytest.mark.parametrize(("args", "message"), [
    (("--out", "x.png"), "must end in .gif or .mp4"),
    (("--out", "x.gif", "--size", "big"), "--size must be WIDTHxHEIGHT"),
    (("--out", "x.gif", "--fps", "0"), "fps must be a finite number > 0"),
    (("--out", "x.gif", "--max-frames", "0"), "max_frames"),
])
def test_animate_bad_input_exits_2_and_writes_nothing(cli, tmp_path, monkeypatch, args,
                                                       message):
    monkeypatch.chdir(tmp_path)
    result = tmp_path / "r.json"
    result.write_text('{"task": {}}')
    code, _, err = cli("animate", str(result), *args)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_solve_animate_mp4_without_ffmpeg_fails_before_solving(cli, tmp_path, monkeypatch):
    from matplotlib.animation import writers

    monkeypatch.setattr(writers, "is_available", lambda name: False)
    code, out, err = cli("solve", "--case", "paper-1", "--animate", str(tmp_path / "a.mp4"))
    assert code == 2 and "ffmpeg not found" in err and out == ""
