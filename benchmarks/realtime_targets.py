"""The cost of the compute budget: the MPC with compute charged in simulated time against free
compute, on the same machine in one run.

Usage::

    python benchmarks/realtime_targets.py -j 2 --out realtime

Every task of the shipped suites runs twice with the MPC, with free compute and with
``--realtime`` (each control step's compute charged in simulated time; the solves are jobs on the
loop's worker), on the ideal sensors, seed 0, no slip. At ``-j 2`` both cores are busy, as the
issue asks. The sweep is a ``twosr-mpc bench`` sweep (resumable: ``OUT/runs.jsonl``; the two
kinds of run have their own keys). It then reports per kind of task
(:mod:`twosr_mpc.analysis.realtime` computes them, and checks the targets):

* success of each, and the median task time with compute charged over free compute's;
* the deadline misses over all the control steps, and the longest run of them;
* the per-step compute's p99.9 and maximum (the worst run's);
* the age of the plans followed, and the longest latency of each worker lane's jobs.

``--planners mpc,greedy`` adds other planners (greedy runs its rule in the control step).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twosr_mpc.analysis.bench import RUNS_JSONL, BenchRun, read_rows, run_bench_jobs
from twosr_mpc.analysis.realtime import realtime_table
from twosr_mpc.config.params import load_robot
from twosr_mpc.config.suites import default_suites
from twosr_mpc.controllers import PLANNERS


def runs(planners: list[str], only: tuple[str, ...] = ()) -> list[BenchRun]:
    """The sweep's runs: each shipped task (those whose names start with one of ``only``, when
    given) with free compute and with compute charged."""
    robot = load_robot()
    tasks = [t for s in default_suites(robot) for t in s.tasks
             if not only or t.name.startswith(only)]
    return [BenchRun(task, p, realtime=rt) for task in tasks for p in planners
            for rt in (False, True)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planners", default="mpc", help="comma-separated (default mpc)")
    parser.add_argument("--only", metavar="P1,P2", default="",
                        help="only the tasks whose names start with one of these prefixes "
                             "(a pilot, e.g. paper-,cube-,cylinder-)")
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--out", default="realtime")
    args = parser.parse_args()
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown or not planners:
        parser.error(f"unknown planner(s) {', '.join(unknown) or '(none)'}; "
                     f"known: {', '.join(PLANNERS)}")  # one line, exit code 2
    out = Path(args.out)
    only = tuple(p.strip() for p in args.only.split(",") if p.strip())
    todo = runs(planners, only)
    if not todo:
        parser.error(f"no shipped task starts with {args.only!r}")
    run_bench_jobs(todo, args.jobs, out, None)
    rows = read_rows(out / RUNS_JSONL).values()
    text = "".join(f"## {p}\n\n" + realtime_table(rows, p) + "\n" for p in planners)
    (out / "realtime-targets.md").write_text(text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
