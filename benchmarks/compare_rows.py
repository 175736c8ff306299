"""Compare the bench rows of this checkout with rows saved from another version, row by row.

Behaviour that must not change (a restructure, a clean-up) is shown by running the same sweep
before and after and comparing every row: the status, success, task time, stiffness switches and
heater energy must be identical (bit for bit: the code must compute the same numbers, not close
ones). The script takes the ``runs.jsonl`` of the earlier version's sweep, runs the same runs
(task, planner, seed, model, slip; the true robot, the oracle and the sensors where the row
has them) with this checkout and compares::

    # with the earlier version installed:
    twosr-mpc bench -j 2 --out before
    # with this checkout installed:
    python benchmarks/compare_rows.py before/runs.jsonl --out after -j 2

Runs are looked up by their key, which includes a digest of the task's definition: a task that
changed in its suite file is reported as missing, not compared. The runs go through
:func:`twosr_mpc.analysis.bench.run_bench` (resumable: a second call reuses ``--out``'s rows).
Exit status 0 when every row is identical, 1 when any differs or is missing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from twosr_mpc import load_robot
from twosr_mpc.analysis.bench import BenchRun, read_rows, run_bench_jobs
from twosr_mpc.config.suites import default_suites, load_suite

#: The columns that must be identical between the two versions.
COMPARED = ("status", "success", "task_time_s", "switches", "heater_energy_j")


def _tasks(suite_files: list[str], robot_path: str | None) -> dict:
    robot = load_robot(robot_path)
    suites = [load_suite(f, robot) for f in suite_files] if suite_files else default_suites(robot)
    return {task.name: task for suite in suites for task in suite.tasks}


def compare(before: list[dict], after: dict[str, dict]) -> tuple[dict[str, list[str]], list[str]]:
    """(differences by key: one entry per differing column, keys of the rows not run)."""
    diffs: dict[str, list[str]] = {}
    missing = []
    for row in before:
        new = after.get(row["key"])
        if new is None:
            missing.append(row["key"])
            continue
        for col in COMPARED:
            if row.get(col) != new.get(col):
                diffs.setdefault(row["key"], []).append(
                    f"{col} {row.get(col)!r} -> {new.get(col)!r}")
    return diffs, missing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("baseline", help="runs.jsonl of the earlier version's sweep")
    parser.add_argument("--out", default="compare-out", help="output directory of this sweep")
    parser.add_argument("-j", "--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--suite", action="append", default=[],
                        help="suite files that define the baseline's tasks (default: shipped)")
    parser.add_argument("--robot", help="robot TOML file (default: the prototype)")
    args = parser.parse_args(argv)

    before = [json.loads(line) for line in Path(args.baseline).read_text().splitlines()
              if line.strip()]
    tasks = _tasks(args.suite, args.robot)
    runs, unknown = [], []
    for row in before:
        task = tasks.get(row["task"])
        if task is None:
            unknown.append(row["key"])
            continue
        variation = row.get("variation")
        runs.append(BenchRun(task, row["planner"], int(row["seed"]), row["model"],
                             float(row["slip"]), None if variation is None else int(variation),
                             bool(row.get("oracle")), row.get("sensors") or "ideal"))
    run_bench_jobs(runs, args.jobs, args.out, args.robot)
    after = read_rows(Path(args.out) / "runs.jsonl")
    diffs, missing = compare(before, after)
    missing += unknown
    same = len(before) - len(diffs) - len(missing)
    print(f"{len(before)} rows compared on {', '.join(COMPARED)}: {same} identical, "
          f"{len(diffs)} differ, {len(missing)} missing")
    for key, cols in diffs.items():
        print(f"  {key}: {'; '.join(cols)}")
    for key in missing:
        print(f"  {key}: missing")
    return 0 if not diffs and not missing else 1


if __name__ == "__main__":
    sys.exit(main())
