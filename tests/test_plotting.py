"""Tests of twosr_mpc.viz.plotting on synthetic results (no planner needed)."""

from __future__ import annotations

import copy
import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imread

import twosr_mpc.loop.result as result_schema
from twosr_mpc import InputError, load_robot
from twosr_mpc.config.tasks import Task, task_error
from twosr_mpc.fileio import jsonable
from twosr_mpc.loop.result import RunResult, validate
from twosr_mpc.model.geometry import wheel_positions
from twosr_mpc.viz.plotting import draw_robot, plot_result

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def synthetic_result(n: int = 300, temperatures: bool = False) -> dict:
    """A made-up solve result: rigid driving, then VSS2 soft while kappa2 changes, then both soft
    while kappa1 changes, then rigid again (cooling) with a final pose correction."""
    start = np.array([0.26, 0.23, -0.3, 28.0, -16.0])
    target = np.array([0.24, 0.21, 0.5, 20.0, 3.0])
    t = np.linspace(0.0, 300.0, n)
    s = t / 300.0
    q = np.empty((n, 5))
    ramp = lambda a, b: np.clip((s - a) / (b - a), 0.0, 1.0)  # noqa: E731
    for i in range(3):  # pose: most of it while rigid at the start, the rest at the end
        w = 0.7 * ramp(0.0, 0.3) + 0.3 * ramp(0.8, 1.0)
        q[:, i] = start[i] + (target[i] - start[i]) * w
    q[:, 4] = start[4] + (target[4] - start[4]) * ramp(0.35, 0.55)
    q[:, 3] = start[3] + (target[3] - start[3]) * ramp(0.55, 0.7)
    sigma = np.zeros((n, 2), dtype=int)
    sigma[(s >= 0.35) & (s < 0.55), 1] = 1
    sigma[(s >= 0.55) & (s < 0.7)] = 1
    telemetry = {}
    if temperatures:
        temp = 22.0 + 43.0 * np.clip(np.stack([(s - 0.25) / 0.3, (s - 0.05) / 0.3], 1), 0, 1)
        temp[s > 0.7] = 65.0 - 40.0 * np.clip((s[s > 0.7, None] - 0.7) / 0.1, 0, 1)
        telemetry["temperature_c"] = temp
    res = RunResult(
        task=Task("synthetic", tuple(start), tuple(target)), planner="greedy", model="exact",
        plant="thermal" if temperatures else "ideal", robot_name="prototype",
        status="converged", success=True, task_time_s=float(t[-1]), t=t, q=q,
        stiffness=[tuple("soft" if x else "rigid" for x in pair) for pair in sigma],
        v=np.zeros((n, 5)), wheel_speed_rad_s=np.zeros((n, 4)), compute_s=np.full(n - 1, 1e-3),
        telemetry=telemetry, final_error=task_error(q[-1], target))
    return jsonable(res.to_dict())  # as read back from a solve --json file


def _check_png(path) -> None:
    assert path.exists()
    assert path.read_bytes()[:8] == PNG_MAGIC
    img = imread(path)
    assert img.ndim == 3
    assert img.shape[0] > 200 and img.shape[1] > 200
    assert float(np.std(img[..., :3])) > 0.05  # not blank


@pytest.mark.parametrize("temperatures", [False, True], ids=["plain", "temperatures"])
@pytest.mark.closed_loop
def test_plot_result_writes_png(tmp_path, robot, temperatures):
    out = tmp_path / "result.png"
    plot_result(synthetic_result(temperatures=temperatures), robot, out, snapshots=5)
    _check_png(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.png"]  # no temp files left


@pytest.mark.closed_loop
def test_plot_result_replaces_existing_file(tmp_path, robot):
    out = tmp_path / "result.png"
    out.write_bytes(b"old")
    result = synthetic_result(n=40)
    result.update(success=False, status="max_time", task_time_s=None)
    plot_result(result, robot, out, snapshots=1)
    _check_png(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.png"]


@pytest.mark.closed_loop
def test_plot_result_single_sample(tmp_path, robot):
    out = tmp_path / "one.png"
    result = synthetic_result(n=1)
    plot_result(result, robot, out)
    _check_png(out)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda r: r.pop("trajectory"), "no 'trajectory'"),
        (lambda r: r.pop("task"), "no 'task'"),
        (lambda r: r["trajectory"].pop("q"), "no 'q'"),
        (lambda r: r["trajectory"].update(q=r["trajectory"]["q"][:-1]), "samples"),
        (lambda r: r["trajectory"]["sigma"][3].__setitem__(0, 2), "sigma"),
        (lambda r: r["task"].update(target=[0.0, 1.0]), "target"),
        (lambda r: r["trajectory"].update(temperature_c=[[20.0, 20.0]]), "temperature_c"),
        (lambda r: r.pop("compute"), "no 'compute'"),
    ],
    ids=["no-trajectory", "no-task", "no-q", "short-q", "bad-sigma", "bad-target", "bad-temps",
         "no-compute"],
)
def test_plot_result_bad_input_leaves_no_file(tmp_path, robot, mutate, match):
    result = copy.deepcopy(synthetic_result(n=20))
    mutate(result)
    out = tmp_path / "bad.png"
    with pytest.raises(InputError, match=f"^cannot plot result: .*{match}") as err:
        plot_result(result, robot, out)
    assert list(tmp_path.iterdir()) == []
    # the message is the schema's own, behind the plot's prefix
    with pytest.raises(InputError, match=match) as schema_err:
        validate(result)
    assert str(err.value) == f"cannot plot result: {schema_err.value}"


@pytest.mark.closed_loop
def test_plot_result_reads_through_the_schema(tmp_path, robot, monkeypatch):
    """plot_result checks a dict with loop.result.validate and takes a RunResult as it is."""
    calls = []
    real = result_schema.validate
    monkeypatch.setattr(result_schema, "validate", lambda data: calls.append(data) or real(data))
    data = synthetic_result(n=20, temperatures=True)
    plot_result(data, robot, tmp_path / "dict.png", snapshots=2)
    assert calls == [data]
    plot_result(RunResult.from_dict(data), robot, tmp_path / "result.png", snapshots=2)
    assert len(calls) == 3  # from_dict, then the RunResult's own check
    _check_png(tmp_path / "result.png")


def test_plot_result_bad_snapshots(tmp_path, robot):
    with pytest.raises(ValueError, match="snapshots"):
        plot_result(synthetic_result(n=20), robot, tmp_path / "x.png", snapshots=0)
    assert list(tmp_path.iterdir()) == []


def test_plot_result_failure_while_writing_leaves_nothing(tmp_path, robot, monkeypatch):
    out = tmp_path / "result.png"
    out.write_bytes(b"old")

    def boom(self, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        plot_result(synthetic_result(n=20), robot, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.png"]
    assert out.read_bytes() == b"old"


@pytest.mark.parametrize(
    "q",
    [[0.0, 0.0, 0.0, 0.0, 0.0], [0.26, 0.23, -0.3, 28.0, -16.0], [-0.1, 0.05, 2.5, -150.0, 150.0]],
)
def test_draw_robot_contains_wheels(robot, q):
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    artists = draw_robot(ax, q, (1, 0), robot, alpha=0.5, label="robot")
    assert len(artists) >= 13  # 2 arcs, 3 links, 2 blocks, 4 wheels, origin, heading
    assert all(a.axes is ax for a in artists)
    lim = ax.dataLim
    for wx, wy in wheel_positions(q, robot):
        assert lim.x0 - 1e-12 <= wx <= lim.x1 + 1e-12
        assert lim.y0 - 1e-12 <= wy <= lim.y1 + 1e-12
    labels = [a.get_label() for a in artists if not a.get_label().startswith("_")]
    assert labels == ["robot"]


def test_draw_robot_scale_and_colours(robot):
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    q = [0.1, 0.2, 0.3, 10.0, -10.0]
    draw_robot(ax, q, (0, 1), robot, scale=1000.0, colors={"soft": "cyan"})
    lim = ax.dataLim
    for wx, wy in wheel_positions(q, robot) * 1000.0:
        assert lim.x0 - 1e-9 <= wx <= lim.x1 + 1e-9 and lim.y0 - 1e-9 <= wy <= lim.y1 + 1e-9
    with pytest.raises(ValueError, match="colour key"):
        draw_robot(ax, q, (0, 1), robot, colors={"sofft": "cyan"})
    with pytest.raises(ValueError, match="sigma"):
        draw_robot(ax, q, (0, 2), robot)


@pytest.mark.closed_loop
def test_import_does_not_touch_pyplot():
    # Importing the module must neither pull in pyplot nor select a backend.
    code = (
        "import sys, matplotlib, twosr_mpc.viz.plotting; "
        "assert 'matplotlib.pyplot' not in sys.modules; "
        "print(matplotlib.rcParams._get_backend_or_none())"
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=60, check=True)
    assert out.stdout.strip() == "None"
