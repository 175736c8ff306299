"""Tests of twosr_mpc.viz.animation: frame counts and sizes of written GIFs, and bad input."""

from __future__ import annotations

import ast
import copy
import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.animation import PillowWriter, writers
from matplotlib.patches import Circle
from PIL import Image, ImageSequence

import twosr_mpc.loop.result as result_schema
from twosr_mpc import ConfigError, InputError
from twosr_mpc.config.suites import find_case
from twosr_mpc.config.tasks import Task, task_error
from twosr_mpc.fileio import jsonable
from twosr_mpc.loop.result import RunResult
from twosr_mpc.simulate import solve
from twosr_mpc.viz import animation
from twosr_mpc.viz.animation import AnimationInfo, animate, frame_times, load_result

SMALL = (320, 240)  # small frames keep the tests fast
DURATION_S = 100.0


def synthetic_result(n: int = 201, thermal: bool = True) -> dict:
    """A made-up solve result over 100 s: VSS2 heats, bends while soft, cools, then the rigid
    robot drives to the target."""
    t = np.linspace(0.0, DURATION_S, n)
    s = t / DURATION_S
    start = np.array([0.26, 0.23, -0.3, 28.0, -16.0])
    target = np.array([0.24, 0.21, 0.5, 28.0, 3.0])
    q = np.tile(start, (n, 1))
    bend = np.clip((s - 0.3) / 0.2, 0.0, 1.0)
    drive = np.clip((s - 0.8) / 0.2, 0.0, 1.0)
    q[:, 4] = start[4] + (target[4] - start[4]) * bend
    q[:, :3] = start[:3] + np.outer(drive, target[:3] - start[:3])
    vss2 = np.where(s < 0.25, "rigid", np.where(s < 0.3, "transitioning",
                                                np.where(s < 0.5, "soft", "transitioning")))
    vss2[s >= 0.75] = "rigid"
    stiffness = [("rigid", str(v)) for v in vss2]
    telemetry = {}
    if thermal:
        temp2 = 22.0 + 43.0 * np.clip(s / 0.3, 0, 1) - 40.0 * np.clip((s - 0.5) / 0.25, 0, 1)
        telemetry["temperature_c"] = np.column_stack([np.full(n, 22.0), temp2])
        telemetry["melt_fraction"] = np.column_stack(
            [np.zeros(n), (vss2 == "soft") + 0.5 * (vss2 == "transitioning")])
    res = RunResult(
        task=Task("synthetic", tuple(start), tuple(target)), planner="mpc", model="exact",
        plant="thermal" if thermal else "ideal", robot_name="prototype", status="reached",
        success=True, task_time_s=float(t[-1]), t=t, q=q, stiffness=stiffness,
        v=np.zeros((n, 5)), wheel_speed_rad_s=np.zeros((n, 4)), compute_s=np.full(n - 1, 1e-3),
        telemetry=telemetry, final_error=task_error(q[-1], target))
    return jsonable(res.to_dict())  # as read back from a solve --json file


def gif_frames(path) -> tuple[int, tuple[int, int]]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        count = sum(1 for _ in ImageSequence.Iterator(im))
        assert count == im.n_frames
        return count, im.size


def test_frame_times_uniform_with_both_ends():
    times, speed = frame_times(0.0, 100.0, fps=5.0, speed=25.0, max_frames=100)
    assert times.size == 21  # 100 s at 25x and 5 fps: 20 intervals
    assert times[0] == 0.0 and times[-1] == 100.0
    np.testing.assert_allclose(np.diff(times), 5.0)
    assert speed == pytest.approx(25.0)
    capped, speed = frame_times(0.0, 100.0, fps=5.0, speed=25.0, max_frames=11)
    assert capped.size == 11 and speed == pytest.approx(50.0)  # raised to fit the cap
    single, _ = frame_times(3.0, 3.0)
    assert single.tolist() == [3.0]
    uneven, speed = frame_times(0.0, 10.5, fps=1.0, speed=1.0, max_frames=100)
    assert uneven.size == 12 and speed == pytest.approx(10.5 / 11)


@pytest.mark.closed_loop
def test_gif_has_expected_frames_and_size(tmp_path, robot):
    out = tmp_path / "run.gif"
    info = animate(synthetic_result(), robot, out, fps=5.0, speed=25.0,
                   size_px=SMALL)
    assert isinstance(info, AnimationInfo)
    assert (info.frames, info.width_px, info.height_px) == (21, *SMALL)
    assert info.speed == pytest.approx(25.0) and info.duration_s == pytest.approx(DURATION_S)
    assert info.video_s == pytest.approx(21 / 5.0)
    assert gif_frames(out) == (21, SMALL)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]  # no temporary file left


@pytest.mark.closed_loop
def test_max_frames_caps_and_replaces_old_file(tmp_path, robot):
    out = tmp_path / "run.gif"
    out.write_bytes(b"old")
    result = synthetic_result(thermal=False)
    info = animate(result, robot, out, fps=10.0, speed=1.0, max_frames=7, size_px=SMALL)
    assert info.frames == 7 and info.speed == pytest.approx(DURATION_S * 10.0 / 6)
    assert gif_frames(out) == (7, SMALL)


def test_single_sample_makes_one_frame(tmp_path, robot):
    info = animate(synthetic_result(n=1), robot, tmp_path / "one.gif", size_px=SMALL)
    assert info.frames == 1 and info.duration_s == 0.0
    assert gif_frames(tmp_path / "one.gif") == (1, SMALL)


@pytest.mark.closed_loop
def test_run_result_of_a_short_task(tmp_path, robot):
    res = solve(find_case("paper-1", robot), robot, "greedy", plant="ideal")
    assert res.success
    out = tmp_path / "ideal.gif"
    info = animate(res, robot, out, fps=10.0, speed=0.5, max_frames=12, size_px=SMALL)
    assert gif_frames(out) == (info.frames, SMALL) and info.frames == 12
    info_json = animate(json.loads(json.dumps(res.to_dict())), robot, out, max_frames=3,
                        size_px=SMALL)
    assert info_json.frames == 3


@pytest.mark.closed_loop
def test_overlay_called_once_per_frame_and_its_artists_removed(tmp_path, robot):
    calls = []

    def overlay(ax, t_s, q):
        calls.append((t_s, q.shape, len(ax.patches)))
        return [ax.add_patch(Circle((q[0] * 1000.0, q[1] * 1000.0), 30.0, fill=False))]

    animate(synthetic_result(), robot, tmp_path / "o.gif", fps=5.0, speed=50.0,
            size_px=SMALL, overlay=overlay)
    assert len(calls) == 11
    assert [c[0] for c in calls] == sorted(c[0] for c in calls)
    assert all(shape == (5,) for _, shape, _ in calls)
    assert len({n for _, _, n in calls}) == 1  # the previous frame's circle was removed


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda r: r.pop("trajectory"), "result has no 'trajectory'"),
        (lambda r: r["task"].pop("target"), r"result\['task'\] has no 'target'"),
        (lambda r: r["trajectory"].pop("q"), "trajectory has no 'q'"),
        (lambda r: r["trajectory"].pop("t"), "trajectory has no 't'"),
        (lambda r: r["trajectory"].pop("stiffness"), "trajectory has no 'stiffness'"),
        (lambda r: [r["trajectory"].pop(k) for k in ("stiffness", "sigma")],
         "trajectory has no 'sigma', 'stiffness'"),
        (lambda r: r["trajectory"].update(q=r["trajectory"]["q"][:-1]), "trajectory q"),
        (lambda r: r["trajectory"]["stiffness"][5].__setitem__(1, "mushy"), "stiffness"),
        (lambda r: r["trajectory"]["temperature_c"][2].__setitem__(0, None),
         "temperature_c must be finite"),
        (lambda r: r["trajectory"].update(t=list(reversed(r["trajectory"]["t"]))),
         "non-decreasing"),
        (lambda r: r["trajectory"].update(t=[], q=[], stiffness=[]), "empty"),
    ],
    ids=["no-trajectory", "no-target", "no-q", "no-t", "no-stiffness", "no-stiffness-or-sigma",
         "short-q",
         "bad-state", "null-temperature", "t-backwards", "empty"],
)
def test_bad_result_names_the_problem_and_writes_nothing(tmp_path, mutate, match, robot):
    result = copy.deepcopy(synthetic_result(n=21))
    mutate(result)
    with pytest.raises(InputError, match=f"^cannot animate result: .*{match}") as err:
        animate(result, robot, tmp_path / "bad.gif", size_px=SMALL)
    assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []
    # the message is the schema's own, behind the animation's prefix
    with pytest.raises(InputError, match=match) as schema_err:
        result_schema.validate(result)
    assert str(err.value) == f"cannot animate result: {schema_err.value}"


@pytest.mark.closed_loop
def test_animate_reads_through_the_schema(tmp_path, robot, monkeypatch):
    """animate checks a dict with loop.result.validate (and a RunResult through its dict)."""
    calls = []
    real = result_schema.validate
    monkeypatch.setattr(result_schema, "validate", lambda data: calls.append(data) or real(data))
    data = synthetic_result(n=11)
    animate(data, robot, tmp_path / "a.gif", max_frames=2, size_px=SMALL)
    assert calls == [data]
    animate(RunResult.from_dict(data), robot, tmp_path / "b.gif", max_frames=2, size_px=SMALL)
    assert len(calls) == 3 and calls[2] == data  # from_dict, then the RunResult's own check


@pytest.mark.parametrize(
    ("name", "kwargs", "match"),
    [
        ("run.png", {}, r"must end in \.gif or \.mp4"),
        ("run", {}, r"must end in \.gif or \.mp4"),
        ("run.gif", {"fps": 0.0}, "fps"),
        ("run.gif", {"fps": 120.0}, "fps must be at most"),
        ("run.gif", {"speed": -1.0}, "speed"),
        ("run.gif", {"max_frames": 0}, "max_frames"),
        ("run.gif", {"max_frames": 2.5}, "max_frames"),
        ("run.gif", {"size_px": (10, 10)}, "size_px"),
    ],
)
def test_bad_options(tmp_path, name, kwargs, match, robot):
    with pytest.raises(InputError, match=match):
        animate(synthetic_result(n=11), robot, tmp_path / name, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_mp4_without_ffmpeg(tmp_path, monkeypatch, robot):
    monkeypatch.setattr(writers, "is_available", lambda name: False)
    with pytest.raises(InputError, match="^ffmpeg not found: write a .gif or install ffmpeg$"):
        animate(synthetic_result(n=11), robot, tmp_path / "run.mp4")
    monkeypatch.setattr(writers, "is_available", lambda name: True)
    with pytest.raises(InputError, match="even width and height"):
        animate(synthetic_result(n=11), robot, tmp_path / "run.mp4", size_px=(321, 240))
    assert list(tmp_path.iterdir()) == []


def test_failure_while_rendering_keeps_the_old_file(tmp_path, monkeypatch, robot):
    out = tmp_path / "run.gif"
    out.write_bytes(b"old")

    def boom(self, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(PillowWriter, "grab_frame", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        animate(synthetic_result(n=11), robot, out, size_px=SMALL)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
    assert out.read_bytes() == b"old"


def test_missing_directory_is_an_oserror(tmp_path, robot):
    with pytest.raises(OSError, match="nowhere"):
        animate(synthetic_result(n=11), robot, tmp_path / "nowhere" / "run.gif")
    assert list(tmp_path.iterdir()) == []


def test_load_result(tmp_path):
    good = tmp_path / "r.json"
    good.write_text(json.dumps(synthetic_result(n=5)), encoding="utf-8")
    assert load_result(good)["task"]["name"] == "synthetic"
    with pytest.raises(ConfigError, match="cannot read result file"):
        load_result(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_result(bad)
    bad.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(ConfigError, match="JSON object"):
        load_result(bad)


def test_module_never_imports_pyplot_nor_selects_a_backend():
    # Frames are drawn on a Figure with an Agg canvas, so no display and no backend are needed.
    tree = ast.parse(Path(animation.__file__).read_text(encoding="utf-8"))
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {f"{node.module}.{alias.name}" for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module for alias in node.names}
    assert not any("pyplot" in name for name in imported)
    calls = {node.func.attr for node in ast.walk(tree)
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)}
    assert "use" not in calls and "switch_backend" not in calls
