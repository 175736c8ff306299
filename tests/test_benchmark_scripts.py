"""The benchmark scripts' own options, run as a user runs them (a subprocess from the project's
root) on rows recorded in ``benchmarks/records``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REALTIME_ROWS = ROOT / "benchmarks" / "records" / "realtime-ce003e8.jsonl"


def _targets(rows_path: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "benchmarks" / "targets.py"),
                           str(rows_path), *args], capture_output=True, text=True, cwd=ROOT,
                          check=False)


def _mpc_runs(stdout: str, group: str) -> int:
    """The 'MPC runs' column of the MPC's own table for a group of tasks."""
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 5 and cells[0] == group and cells[1].isdigit():
            return int(cells[1])
    raise AssertionError(f"no MPC row for {group!r} in:\n{stdout}")


@pytest.fixture(scope="module")
def paper1_rows(tmp_path_factory) -> Path:
    """paper-1's rows of the real-time sweep: the MPC free and realtime, both greedy realtime."""
    rows = [row for row in map(json.loads, REALTIME_ROWS.read_text(encoding="utf-8").splitlines())
            if row["task"] == "paper-1"]
    kinds = sorted((r["planner"], bool(r.get("realtime"))) for r in rows)
    assert kinds == [("greedy", True), ("greedy-weighted", True), ("mpc", False), ("mpc", True)]
    path = tmp_path_factory.mktemp("rows") / "runs.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    return path


def test_targets_keeps_only_the_rows_of_the_compute_asked_for(paper1_rows):
    both, free, charged = (_targets(paper1_rows, *a) for a in
                           ((), ("--compute", "free"), ("--compute", "realtime")))
    assert all(p.returncode == 0 for p in (both, free, charged)), both.stderr + free.stderr
    assert _mpc_runs(both.stdout, "paper") == 2
    assert _mpc_runs(free.stdout, "paper") == 1
    assert _mpc_runs(charged.stdout, "paper") == 1
    # the greedy rows are realtime: paired with the MPC only when compute is charged
    assert "| paper | greedy | 1 |" in charged.stdout
    assert "| paper | greedy |" not in free.stdout


def test_targets_refuses_an_unknown_compute_in_one_line(paper1_rows):
    bad = _targets(paper1_rows, "--compute", "sometimes")
    assert bad.returncode == 2
    assert "invalid choice: 'sometimes'" in bad.stderr
    assert "Traceback" not in bad.stderr


def _true_robots_module():
    import importlib.util
    spec = importlib.util.spec_from_file_location("true_robots",
                                                  ROOT / "benchmarks" / "true_robots.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_true_robots_under_the_camera_gives_each_robot_its_own_noise():
    module = _true_robots_module()
    ideal = module.runs(2, 1)
    camera = module.runs(2, 1, "paper")
    assert len(ideal) == len(camera) == 2 * 6 * 4  # robots x (5 paper + 1 uniform) x 4 runs
    # the ideal sweep keeps the recorded sweeps' keys: seed 0, no sensors in the key
    assert {r.seed for r in ideal} == {0} and all("sensors" not in r.key for r in ideal)
    assert all(r.sensors == "paper" and r.seed == r.variation for r in camera)
    assert len({r.key for r in camera}) == len(camera)


def test_true_robots_refuses_unknown_sensors_in_one_line():
    bad = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "true_robots.py"),
                          "--sensors", "lidar"], capture_output=True, text=True, cwd=ROOT,
                         check=False)
    assert bad.returncode == 2
    assert "invalid choice: 'lidar'" in bad.stderr and "Traceback" not in bad.stderr
