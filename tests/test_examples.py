"""The example scripts in examples/: each one's main() writes its pictures and its runs succeed.

The examples are loaded from their files (they are scripts, not a package) and run with
reduced settings where that keeps their point: fewer animation frames, two slip seeds, a
shorter task.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path
from types import ModuleType

import pytest
from PIL import Image

EXAMPLES_DIR = Path(__file__).resolve().parent.parent / "examples"
EXAMPLES = ("pose_shape_formation", "conform_cylinder", "grasp_and_carry_cube",
            "mpc_under_slip")
TEST_FRAMES = 12  # animation frames in these tests: enough to check the GIF, quick to draw
MIN_SIDE_PX = 200
#: A segment within the task's tolerances of its target lies on the cylinder to within the
#: position tolerance (2 mm) plus the offset of a 40 mm arc with a 1 1/m curvature error
#: (0.8 mm).
CYLINDER_GAP_LIMIT_M = 3e-3
#: The LUs' grip gap changes by about 4 mm per 1/m of curvature near the grasp (see
#: models/scenarios.toml) and the curvature tolerance is 1 1/m.
CUBE_GAP_TOLERANCE_M = 5e-3


@pytest.fixture(autouse=True)
def _agg(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def check_image(path: Path, *, animated: bool) -> None:
    assert path.is_file() and path.stat().st_size > 0, path
    with Image.open(path) as im:
        assert im.format == ("GIF" if animated else "PNG")
        assert min(im.size) >= MIN_SIDE_PX
        if animated:
            assert im.n_frames > 1
        im.verify()


def check_written(paths: list[Path], out_dir: Path) -> None:
    assert paths, "an example must return what it wrote"
    for path in paths:
        assert path.parent == out_dir
        check_image(path, animated=path.suffix == ".gif")
    assert sorted(p.name for p in out_dir.iterdir()) == sorted(p.name for p in paths)


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_uses_the_public_api_and_does_nothing_on_import(name, tmp_path, monkeypatch):
    source = (EXAMPLES_DIR / f"{name}.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    assert ast.get_docstring(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("twosr_mpc"):
            assert not any(part.startswith("_") for part in node.module.split(".")), node.module
            assert not any(a.name.startswith("_") for a in node.names), node.module
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            assert not (node.value.id == "sys" and node.attr == "path")
            assert not (node.value.id == "twosr_mpc" and node.attr.startswith("_"))
    monkeypatch.chdir(tmp_path)
    module = load(name)
    assert callable(module.main)
    assert list(tmp_path.iterdir()) == []  # main() runs only as a script


@pytest.mark.closed_loop
def test_pose_shape_formation(tmp_path):
    # the paper's task 1 rather than the example's default task 3: the same pictures and
    # comparison, from a run a quarter as long
    paths, runs = load("pose_shape_formation").main(out_dir=tmp_path, case="paper-1",
                                                    max_frames=TEST_FRAMES)
    check_written(paths, tmp_path)
    assert set(runs) == {"mpc", "greedy"}
    assert all(run.success for run in runs.values())
    assert runs["mpc"].task_time_s <= runs["greedy"].task_time_s
    with Image.open(paths[-1]) as gif:
        assert gif.n_frames == TEST_FRAMES


@pytest.mark.closed_loop
def test_conform_cylinder(tmp_path):
    paths, run, gap_m = load("conform_cylinder").main(out_dir=tmp_path, max_frames=TEST_FRAMES)
    check_written(paths, tmp_path)
    assert run.success
    assert 0.0 <= gap_m < CYLINDER_GAP_LIMIT_M


@pytest.mark.closed_loop
def test_grasp_and_carry_cube(tmp_path):
    module = load("grasp_and_carry_cube")
    paths, runs, gap_m = module.main(out_dir=tmp_path, max_frames=TEST_FRAMES)
    check_written(paths, tmp_path)
    assert runs["grasp"].success and runs["carry"].success
    assert runs["carry"].q[0].tolist() == runs["grasp"].q[-1].tolist()  # carried as grasped
    assert abs(gap_m - module.CUBE_SIDE_M) < CUBE_GAP_TOLERANCE_M


@pytest.mark.closed_loop
def test_mpc_under_slip(tmp_path):
    seeds = (1, 2)
    paths, runs = load("mpc_under_slip").main(out_dir=tmp_path, seeds=seeds)
    check_written(paths, tmp_path)
    assert list(runs) == list(seeds)
    assert all(run.success for run in runs.values())
    # the seeds drew different slip, so the runs differ
    assert runs[1].q.shape != runs[2].q.shape or (runs[1].q != runs[2].q).any()
