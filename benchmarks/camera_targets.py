"""The planners under the camera: the targets of seeing the robot as the paper did.

Usage::

    python benchmarks/camera_targets.py --seeds 5 -j 2 --out camera
    python benchmarks/camera_targets.py --seeds 5 --slip 0.1 --planners mpc,greedy -j 2 --out camera

The paper's five tasks and the first ``--uniform`` tasks of the uniform suite (all 60 by
default) run with ``--sensors paper`` for seeds 0 … N − 1 (each seed its own camera noise,
dropped frames and thermistor noise): the MPC and both greedy baselines (``--planners`` names
fewer, e.g. ``mpc,greedy`` for the sweep with slip). The MPC also runs
with the ideal sensors on the same tasks, seeds and slip, for its time without the camera.
The sweep is a ``twosr-mpc bench`` sweep (resumable: ``OUT/runs.jsonl``; both slips may share
one directory). It then reports, per kind of task and per slip
(:mod:`twosr_mpc.analysis.sensing` computes them):

* each planner's success under the camera, judged on the truth;
* the MPC's median task time under the camera over its median with the ideal sensors, on the
  same runs (a run that did not reach counts as infinitely slow);
* the RMS over the MPC's camera runs of the estimate's error at the end of the task;
* the share of steps with the truth within 3 sigma of the estimate (worst coordinate): the
  MPC's median and least run, and each planner's share pooled over its runs by their length.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twosr_mpc.analysis.bench import RUNS_JSONL, BenchRun, read_rows, run_bench_jobs
from twosr_mpc.analysis.sensing import sensing_table
from twosr_mpc.config.params import load_robot
from twosr_mpc.config.suites import default_suites

#: The planners run under the camera (the MPC also with the ideal sensors).
PLANNERS = ("mpc", "greedy", "greedy-weighted")


def runs(n_seeds: int, n_uniform: int, slip: float,
         planners: tuple[str, ...] = PLANNERS) -> list[BenchRun]:
    """The sweep's runs: ``planners`` under the camera, and the MPC with the ideal sensors."""
    robot = load_robot()
    suites = {s.name: s for s in default_suites(robot)}
    tasks = list(suites["paper"].tasks) + list(suites["uniform"].tasks)[:n_uniform]
    out = []
    for seed in range(n_seeds):
        for task in tasks:
            out += [BenchRun(task, p, seed=seed, slip=slip, sensors="paper") for p in planners]
            out.append(BenchRun(task, "mpc", seed=seed, slip=slip))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per task (default 5)")
    parser.add_argument("--uniform", type=int, default=60,
                        help="uniform tasks besides the paper's five (default 60, all)")
    parser.add_argument("--slip", type=float, default=0.0,
                        help="relative wheel slip (standard deviation, default 0)")
    parser.add_argument("--planners", default=",".join(PLANNERS),
                        help=f"comma-separated planners run under the camera (default "
                             f"{','.join(PLANNERS)}; the MPC always runs with the ideal sensors "
                             f"too)")
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--out", default="camera")
    args = parser.parse_args()
    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown or not planners:
        parser.error(f"unknown planner(s) {', '.join(unknown) or '(none)'}; "
                     f"known: {', '.join(PLANNERS)}")  # one line, exit code 2
    todo = runs(args.seeds, args.uniform, args.slip, planners)
    out = Path(args.out)
    run_bench_jobs(todo, args.jobs, out, None)
    text = sensing_table(read_rows(out / RUNS_JSONL).values()) + "\n"
    (out / "camera-targets.md").write_text(text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
