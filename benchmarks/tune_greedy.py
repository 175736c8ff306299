"""Tune the greedy baseline for its own best task time through the thermal plant.

A grid search over :class:`twosr_mpc.controllers.GreedyOptions` (``gain_per_s``,
``min_progress_per_s`` and optionally ``step_s``): every setting runs the paper's five tasks (and
optionally a seeded set of random tasks, drawn like the shipped suite "uniform":
:func:`twosr_mpc.config.tasks.random_tasks` with ``mix="uniform"``, start and target anywhere in the
paper's workspace) through the thermal plant with the exact model. The best
setting is the one with the smallest mean task time among those that reach every task (failing
that, the most successes). Runs are spread over a :class:`concurrent.futures.ProcessPoolExecutor`.
A run that has not finished within ``--max-time`` simulated seconds counts as a failure.

Each run takes ~1-8 s of wall time (a run that fails at ``--max-time`` ~20 s); the default grid (36
settings x 5 tasks) takes ~5 minutes on two free cores, ~9 minutes with ``--random 3``. The gains
reach 32 1/s because the best gain of 1-8 was at that grid's edge; above ~16 1/s the step is scaled
to the wheels' limit anyway and the gain hardly matters. This is a measurement script, never a
timed test.

Printed: a Markdown table of the grid (successes, mean task time, mean stiffness switches, the
task times) under a row with each task's lower bound
(:func:`twosr_mpc.analysis.bounds.task_time_lower_bound`), the best setting and the default's
figures for comparison; ``--json FILE`` writes every run.

Usage::

    python benchmarks/tune_greedy.py [--gains 1,2,4,8] [--min-progress 0.05,0.1,0.2,0.5,1,2]
        [--step-s 0.02] [--random N] [--seed S] [--max-time S] [--workers 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import platform
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.analysis.bounds import task_time_lower_bound
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.random_tasks import random_tasks
from twosr_mpc.config.suites import default_suites
from twosr_mpc.controllers import GreedyOptions, GreedyPlanner
from twosr_mpc.fileio import write_json
from twosr_mpc.loop.simulator import run
from twosr_mpc.plants.thermal import ThermalPlant

DEFAULT_GAINS = (1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
DEFAULT_MIN_PROGRESS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
DEFAULT_STEP_S = (CONTROL_PERIOD_S,)
MODEL = "exact"

_ROBOT = None


def _robot():
    global _ROBOT
    if _ROBOT is None:
        _ROBOT = load_robot()
    return _ROBOT


def run_one(job: tuple) -> dict:
    """One greedy run through the thermal plant: (gain, min_progress, step, task, max_time)."""
    gain, min_progress, step_s, task, max_time_s = job
    robot = _robot()
    options = GreedyOptions(gain_per_s=gain, step_s=step_s, min_progress_per_s=min_progress)
    plant = ThermalPlant(robot, MODEL)
    planner = GreedyPlanner(robot, MODEL, options, dt_s=plant.dt_s)
    t0 = time.perf_counter()
    res = run(planner, task, plant, max_time_s)
    return {
        "gain_per_s": gain,
        "min_progress_per_s": min_progress,
        "step_s": step_s,
        "task": task.name,
        "success": res.success,
        "status": res.status,
        "task_time_s": res.task_time_s if res.success else None,
        "stiffness_switches": res.stiffness_switches,
        "wall_s": time.perf_counter() - t0,
    }


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
    return values


def summarise(runs: list[dict], task_names: list[str]) -> list[dict]:
    """One row per setting: successes, mean task time and switches, the task times."""
    rows = []
    key = lambda r: (r["gain_per_s"], r["min_progress_per_s"], r["step_s"])  # noqa: E731
    for setting, group in itertools.groupby(sorted(runs, key=key), key=key):
        by_task = {r["task"]: r for r in group}
        ok = [by_task[n] for n in task_names if by_task[n]["success"]]
        times = [r["task_time_s"] for r in ok]
        rows.append({
            "gain_per_s": setting[0],
            "min_progress_per_s": setting[1],
            "step_s": setting[2],
            "successes": len(ok),
            "tasks": len(task_names),
            "mean_task_time_s": float(np.mean(times)) if times else math.nan,
            "mean_switches": float(np.mean([by_task[n]["stiffness_switches"]
                                            for n in task_names])),
            "task_time_s": {n: by_task[n]["task_time_s"] for n in task_names},
            "status": {n: by_task[n]["status"] for n in task_names},
        })
    return rows


def best_row(rows: list[dict]) -> dict:
    """Most successes first, then the smallest mean task time."""
    def key(r: dict) -> tuple[int, float]:
        mean = r["mean_task_time_s"]
        return -r["successes"], mean if math.isfinite(mean) else math.inf

    return min(rows, key=key)


def table(rows: list[dict], task_names: list[str], best: dict, default: GreedyOptions,
          lower: dict[str, float]) -> str:
    head = ["gain (1/s)", "min progress (1/s)", "step (s)", "reached",
            "mean task time (s, reached)", "mean switches", *task_names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines.append("| lower bound | | | | " + f"{np.mean(list(lower.values())):.1f} | | "
                 + " | ".join(f"{lower[n]:.1f}" for n in task_names) + " |")
    for r in rows:
        mark = ""
        if r is best:
            mark = " **best**"
        elif (r["gain_per_s"], r["min_progress_per_s"], r["step_s"]) == (
                default.gain_per_s, default.min_progress_per_s, default.step_s):
            mark = " (default)"
        cells = [f"{r['gain_per_s']:g}{mark}", f"{r['min_progress_per_s']:g}", f"{r['step_s']:g}",
                 f"{r['successes']}/{r['tasks']}", f"{r['mean_task_time_s']:.1f}",
                 f"{r['mean_switches']:.1f}"]
        for n in task_names:
            t = r["task_time_s"][n]
            cells.append(f"{t:.1f}" if t is not None else r["status"][n])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", type=_floats, default=DEFAULT_GAINS)
    ap.add_argument("--min-progress", type=_floats, default=DEFAULT_MIN_PROGRESS)
    ap.add_argument("--step-s", type=_floats, default=DEFAULT_STEP_S)
    ap.add_argument("--random", type=int, default=0, help="random tasks added to the paper's")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-time", type=float, default=1500.0,
                    help="simulated seconds after which a run counts as failed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    if args.random < 0 or args.workers < 1 or not args.max_time > 0:
        ap.error("--random must be >= 0, --workers >= 1 and --max-time > 0")

    robot = _robot()
    tasks = list(default_suites(robot)[0].tasks)
    if args.random:
        tasks += random_tasks(robot, args.random, args.seed, prefix="tune", mix="uniform")
    names = [t.name for t in tasks]
    settings = list(itertools.product(args.gains, args.min_progress, args.step_s))
    jobs = [(g, m, s, task, args.max_time) for (g, m, s) in settings for task in tasks]
    # the longest task first in each setting keeps both workers busy to the end
    jobs.sort(key=lambda j: j[3].name != "paper-3")
    print(f"{len(settings)} settings x {len(tasks)} tasks = {len(jobs)} runs on "
          f"{args.workers} workers ...", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(run_one, jobs))
    wall = time.perf_counter() - t0

    rows = summarise(runs, names)
    best = best_row(rows)
    # the defaults, with the prediction step they resolve to (the plant's control period)
    default = dataclasses.replace(GreedyOptions(), step_s=CONTROL_PERIOD_S)
    print()
    lower = {t.name: task_time_lower_bound(t, robot, MODEL).total_s for t in tasks}
    print(table(rows, names, best, default, lower))
    print()
    print(f"best: gain_per_s={best['gain_per_s']:g}, min_progress_per_s="
          f"{best['min_progress_per_s']:g}, step_s={best['step_s']:g}: reached "
          f"{best['successes']}/{best['tasks']}, mean task time {best['mean_task_time_s']:.1f} s, "
          f"mean switches {best['mean_switches']:.1f}")
    base = [r for r in rows if (r["gain_per_s"], r["min_progress_per_s"], r["step_s"]) == (
        default.gain_per_s, default.min_progress_per_s, default.step_s)]
    if base:
        b = base[0]
        print(f"default (gain {default.gain_per_s:g}, min progress "
              f"{default.min_progress_per_s:g}, step {default.step_s:g}): reached "
              f"{b['successes']}/"
              f"{b['tasks']}, mean task time {b['mean_task_time_s']:.1f} s")
    cpu = platform.processor() or platform.machine()
    print(f"wall time {wall:.0f} s for {len(jobs)} runs ({cpu}, {args.workers} workers)")
    if args.json:
        write_json(args.json, {
            "model": MODEL, "max_time_s": args.max_time, "seed": args.seed,
            "tasks": [{"name": t.name, "start": list(t.start), "target": list(t.target)}
                      for t in tasks],
            "rows": rows, "best": best, "runs": runs, "wall_s": wall, "lower_bound_s": lower,
        })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
