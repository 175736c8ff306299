"""How much shorter than the greedy baseline's any planner could make the tasks of a bench sweep.

Usage: ``python benchmarks/saving_ceiling.py bench-out/runs.jsonl [--baseline NAME]``

The baseline is by default the per-task faster of the two greedy planners
(:data:`twosr_mpc.analysis.comparison.FASTER_GREEDY`); ``--baseline greedy`` or
``greedy-weighted`` takes one alone. Per kind of task (how many segments are to be reshaped: 0, 1
or 2) and group (the paper's, the random suites, the scenarios): the baseline's mean task time,
the MPC's mean saving against it, and the *ceiling*, the mean saving of a planner that took the
least possible time on every task:

* a task that reshapes a segment: the proven lower bound of :mod:`twosr_mpc.analysis.bounds` (no
  planner through the thermal plant can beat it, so this ceiling is itself an upper bound);
* a rigid-only drive, whose proven bound (wheel-speed limits alone) is loose: the optimum of the
  minimum-time drive NLP on a fine grid (:class:`~twosr_mpc.controllers.mpc.drive.MinTimeDrive` with
  200 steps, the whole tolerance as the goal ball, from rest, a first step of 1 ms): a numerical
  optimum of the plant's own limits, not a proof, so this part of the ceiling is an estimate.

A second column, the *set-point ceiling*, puts every task that reshapes a segment at the least
time of a plan that keeps the heater switch bound and the robot file's set-points
(:func:`twosr_mpc.analysis.hybrid_ceiling.setpoint_ceiling_s`: the hybrid plan's ceiling where
the curvature changes are more than twice the tolerance apart, else the one-cycle plan's), with
no margin anywhere: measured with the plant's own segment model, not proven for every
controller. ``--no-setpoints`` leaves it out (it simulates the segment model for every task).
``--rebound`` takes each task's bound from the present code instead of its row
(:func:`twosr_mpc.analysis.bench.rebound`), for rows measured before the bound was sharpened.
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.analysis.bench import rebound
from twosr_mpc.analysis.comparison import BASELINES, FASTER_GREEDY, baseline_row
from twosr_mpc.analysis.hybrid_ceiling import setpoint_ceiling_s
from twosr_mpc.config.suites import SUITE_GROUPS, find_case
from twosr_mpc.controllers.mpc.drive import DriveOptions, MinTimeDrive

#: Steps of the fine minimum-time drive, and the length of its first step (s).
FINE_STEPS = 200
FIRST_STEP_S = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", help="runs.jsonl of a bench sweep with the mpc and greedy planners")
    parser.add_argument("--baseline", choices=BASELINES, default=FASTER_GREEDY)
    parser.add_argument("--no-setpoints", action="store_true",
                        help="leave out the set-point ceiling")
    parser.add_argument("--rebound", action="store_true",
                        help="compute each task's bound again with the present code")
    args = parser.parse_args()
    setpoints = not args.no_setpoints
    robot = load_robot()
    drive = MinTimeDrive(robot, options=DriveOptions(horizon=FINE_STEPS, max_cpu_s=60.0,
                                                     max_iter=1000))
    with open(args.runs, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    if args.rebound:
        rows = [rebound(r, robot) for r in rows]
    by: dict[str, dict[str, dict]] = {}
    for r in rows:
        if r["success"]:
            by.setdefault(r["task"], {})[r["planner"]] = r
    print(f"baseline: {args.baseline}")
    print("| tasks | segments reshaped | n | baseline mean (s) | MPC saving | ceiling |"
          + (" set-point ceiling |" if setpoints else ""))
    print("|---|---|---|---|---|---|" + ("---|" if setpoints else ""))
    for name, prefix in SUITE_GROUPS:
        kinds: dict[int, list[tuple[float, float, float, float]]] = {}
        for task_name, pair in sorted(by.items()):
            base = baseline_row(pair, args.baseline)
            if not task_name.startswith(prefix) or "mpc" not in pair or base is None:
                continue
            task = find_case(task_name, robot)
            tol = task.tol(robot)
            kind = int(np.sum(np.abs(task.target_q[3:] - task.start_q[3:])
                              > tol.curvature_per_m))
            greedy = base["task_time_s"]
            best = pair["mpc"]["lower_bound_s"]
            if kind == 0:
                drive.reset()
                plan = drive.plan(0.0, task.start_q, task.target_q, 1.0, np.zeros(4),
                                  FIRST_STEP_S)
                if plan is not None:
                    best = max(best, plan.end_time_s)
            held = setpoint_ceiling_s(task, robot) if setpoints and kind else None
            kinds.setdefault(kind, []).append(
                (greedy, 1 - pair["mpc"]["task_time_s"] / greedy, 1 - best / greedy,
                 1 - (best if held is None else held) / greedy))
        every = [v for vals in kinds.values() for v in vals]
        for kind in sorted(kinds) + ["all"]:
            vals = every if kind == "all" else kinds[kind]
            if not vals or (kind == "all" and len(kinds) < 2):
                continue
            g, m, c, h = (statistics.mean(v[i] for v in vals) for i in range(4))
            print(f"| {name} | {kind} | {len(vals)} | {g:.1f} | {m:.1%} | {c:.1%} |"
                  + (f" {h:.1%} |" if setpoints else ""), flush=True)


if __name__ == "__main__":
    main()
