"""The hybrid plan's measured ceiling on tasks whose curvatures change differently.

Usage: ``python benchmarks/hybrid_ceiling.py [TASK ...] [--runs bench-out/runs.jsonl]``

For each task (by default the paper's two with a differential part, paper-4 and paper-5):
the proven lower bound, the least time of a hybrid plan that keeps the heater switch bound and
the robot file's set-points (:func:`twosr_mpc.analysis.hybrid_ceiling.hybrid_schedule_ceiling`,
no margin anywhere), their ratio and the schedule's times. With ``--runs`` (the rows of a
``twosr-mpc bench`` sweep) the MPC's time on the nominal robot is shown beside it. A task with
no hybrid plan (no differential part, or a single bend that would end in self-collision both
ways) gets a row that says why; an unknown task name is a one-line error (exit code 2).
"""

from __future__ import annotations

import argparse
import sys

from twosr_mpc import load_robot
from twosr_mpc.analysis.bench import read_rows
from twosr_mpc.analysis.bounds import task_time_lower_bound
from twosr_mpc.analysis.hybrid_ceiling import hybrid_schedule_ceiling
from twosr_mpc.config.suites import find_case
from twosr_mpc.errors import InputError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", default=["paper-4", "paper-5"])
    parser.add_argument("--runs", help="runs.jsonl of a bench sweep with the MPC")
    args = parser.parse_args()
    robot = load_robot()
    mpc: dict[str, float] = {}
    if args.runs:
        for r in read_rows(args.runs).values():
            if (r["planner"] == "mpc" and r["success"] and not r.get("slip")
                    and r.get("model") == "exact" and r.get("variation") is None):
                mpc[r["task"]] = float(r["task_time_s"])
    try:
        tasks = [find_case(name, robot) for name in args.tasks]
    except InputError as exc:
        print(f"hybrid_ceiling: {exc}", file=sys.stderr)
        sys.exit(2)
    print("| task | bound (s) | hybrid ceiling (s) | ceiling / bound | MPC (s) | MPC / ceiling | "
          "first | b heated (s) | joint bend (s) | a cut (s) | b cut (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, task in zip(args.tasks, tasks, strict=True):
        bound = task_time_lower_bound(task, robot).total_s
        try:
            c = hybrid_schedule_ceiling(task, robot)
        except InputError as exc:
            print(f"| {name} | {bound:.1f} | {exc} |", flush=True)
            continue
        t = mpc.get(name)
        shown = ("| | |" if t is None else f"| {t:.1f} | {t / c.done_s:.3f} |")
        print(f"| {name} | {bound:.1f} | {c.done_s:.1f} | {c.done_s / bound:.3f} {shown} "
              f"VSS{c.first + 1} | {c.b_soft_s:.2f} | {c.joint_s:.2f} | {c.cut_a_s:.2f} | "
              f"{c.cut_b_s:.2f} |", flush=True)


if __name__ == "__main__":
    main()
