"""Tune a greedy baseline for its own best task time through the thermal plant.

A grid search over the options of one greedy planner (``--planner``):

* ``greedy`` (Algorithm 1, :class:`twosr_mpc.controllers.GreedyOptions`): ``gain_per_s`` and
  ``still_distance`` (the floating-point "still moves" threshold of line 12);
* ``greedy-weighted`` (:class:`twosr_mpc.controllers.WeightedGreedyOptions`): ``gain_per_s`` and
  ``min_progress_per_s``;

and optionally ``step_s`` for either. Every setting runs the paper's five tasks (and optionally a
seeded set of random tasks, drawn like the shipped suite "uniform":
:func:`twosr_mpc.config.random_tasks.random_tasks` with ``mix="uniform"``, start and target
anywhere in the paper's workspace) through the thermal plant with the exact model. The best
setting is the one with the smallest mean task time among those that reach every task (failing
that, the most successes). Runs are spread over a :class:`concurrent.futures.ProcessPoolExecutor`.
A run that has not finished within ``--max-time`` simulated seconds counts as a failure.

Each run takes ~5-20 s of wall time on a shared two-core machine (a run that fails at
``--max-time`` longer). Above ~16 1/s the step is scaled to the wheels' limit for most of a task
and the gain matters only near the target. This is a measurement script, never a timed test.

Printed: a Markdown table of the grid (successes, mean task time, mean stiffness switches, the
task times) under a row with each task's lower bound
(:func:`twosr_mpc.analysis.bounds.task_time_lower_bound`), the best setting and the default's
figures for comparison; ``--json FILE`` writes every run.

Usage::

    python benchmarks/tune_greedy.py [--planner greedy|greedy-weighted] [--gains 4,8,16,32]
        [--second 0.05,0.1] [--step-s 0.02] [--random N] [--seed S] [--max-time S]
        [--workers 2] [--json FILE]

``--second`` is the planner's second option (``still_distance`` or ``min_progress_per_s``).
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
from twosr_mpc.controllers import (
    GreedyOptions,
    GreedyPlanner,
    WeightedGreedyOptions,
    WeightedGreedyPlanner,
)
from twosr_mpc.fileio import write_json
from twosr_mpc.loop.simulator import run
from twosr_mpc.plants.thermal import ThermalPlant

DEFAULT_GAINS = (4.0, 8.0, 16.0, 32.0, 64.0)
DEFAULT_STEP_S = (CONTROL_PERIOD_S,)
MODEL = "exact"

#: Per planner: its class, its options' class, the name of its second option and that option's
#: default grid.
PLANNERS = {
    "greedy": (GreedyPlanner, GreedyOptions, "still_distance", (1e-12,)),
    "greedy-weighted": (WeightedGreedyPlanner, WeightedGreedyOptions, "min_progress_per_s",
                        (0.02, 0.05, 0.1)),
}

_ROBOT = None


def _robot():
    global _ROBOT
    if _ROBOT is None:
        _ROBOT = load_robot()
    return _ROBOT


def run_one(job: tuple) -> dict:
    """One greedy run through the thermal plant: (planner, gain, second, step, task, max_time)."""
    name, gain, second, step_s, task, max_time_s = job
    planner_cls, options_cls, second_name, _ = PLANNERS[name]
    robot = _robot()
    options = options_cls(gain_per_s=gain, step_s=step_s, **{second_name: second})
    plant = ThermalPlant(robot, MODEL)
    planner = planner_cls(robot, MODEL, options, dt_s=plant.dt_s)
    t0 = time.perf_counter()
    res = run(planner, task, plant, max_time_s)
    return {
        "planner": name,
        "gain_per_s": gain,
        "second": second,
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


def _setting(r: dict) -> tuple[float, float, float]:
    return r["gain_per_s"], r["second"], r["step_s"]


def summarise(runs: list[dict], task_names: list[str]) -> list[dict]:
    """One row per setting: successes, mean task time and switches, the task times."""
    rows = []
    for setting, group in itertools.groupby(sorted(runs, key=_setting), key=_setting):
        by_task = {r["task"]: r for r in group}
        ok = [by_task[n] for n in task_names if by_task[n]["success"]]
        times = [r["task_time_s"] for r in ok]
        rows.append({
            "gain_per_s": setting[0],
            "second": setting[1],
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


def table(rows: list[dict], task_names: list[str], best: dict,
          default: tuple[float, float, float], second_name: str,
          lower: dict[str, float]) -> str:
    head = ["gain (1/s)", second_name, "step (s)", "reached",
            "mean task time (s, reached)", "mean switches", *task_names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines.append("| lower bound | | | | " + f"{np.mean(list(lower.values())):.1f} | | "
                 + " | ".join(f"{lower[n]:.1f}" for n in task_names) + " |")
    for r in rows:
        mark = ""
        if r is best:
            mark = " **best**"
        elif _setting(r) == default:
            mark = " (default)"
        cells = [f"{r['gain_per_s']:g}{mark}", f"{r['second']:g}", f"{r['step_s']:g}",
                 f"{r['successes']}/{r['tasks']}", f"{r['mean_task_time_s']:.1f}",
                 f"{r['mean_switches']:.1f}"]
        for n in task_names:
            t = r["task_time_s"][n]
            cells.append(f"{t:.1f}" if t is not None else r["status"][n])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", choices=tuple(PLANNERS), default="greedy")
    ap.add_argument("--gains", type=_floats, default=DEFAULT_GAINS)
    ap.add_argument("--second", type=_floats, default=None,
                    help="grid of the planner's second option (still_distance or "
                         "min_progress_per_s)")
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
    _, options_cls, second_name, second_grid = PLANNERS[args.planner]
    seconds = args.second or second_grid

    robot = _robot()
    tasks = list(default_suites(robot)[0].tasks)
    if args.random:
        tasks += random_tasks(robot, args.random, args.seed, prefix="tune", mix="uniform")
    names = [t.name for t in tasks]
    settings = list(itertools.product(args.gains, seconds, args.step_s))
    jobs = [(args.planner, g, m, s, task, args.max_time) for (g, m, s) in settings
            for task in tasks]
    # the longest task first in each setting keeps both workers busy to the end
    jobs.sort(key=lambda j: j[4].name != "paper-3")
    print(f"{args.planner}: {len(settings)} settings x {len(tasks)} tasks = {len(jobs)} runs on "
          f"{args.workers} workers ...", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        runs = list(pool.map(run_one, jobs))
    wall = time.perf_counter() - t0

    rows = summarise(runs, names)
    best = best_row(rows)
    # the defaults, with the prediction step they resolve to (the plant's control period)
    defaults = dataclasses.replace(options_cls(), step_s=CONTROL_PERIOD_S)
    default = (defaults.gain_per_s, getattr(defaults, second_name), CONTROL_PERIOD_S)
    print()
    lower = {t.name: task_time_lower_bound(t, robot, MODEL).total_s for t in tasks}
    print(table(rows, names, best, default, second_name, lower))
    print()
    print(f"best: gain_per_s={best['gain_per_s']:g}, {second_name}={best['second']:g}, "
          f"step_s={best['step_s']:g}: reached {best['successes']}/{best['tasks']}, mean task "
          f"time {best['mean_task_time_s']:.1f} s, mean switches {best['mean_switches']:.1f}")
    base = [r for r in rows if _setting(r) == default]
    if base:
        b = base[0]
        print(f"default (gain {default[0]:g}, {second_name} {default[1]:g}, step "
              f"{default[2]:g}): reached {b['successes']}/{b['tasks']}, mean task time "
              f"{b['mean_task_time_s']:.1f} s")
    cpu = platform.processor() or platform.machine()
    print(f"wall time {wall:.0f} s for {len(jobs)} runs ({cpu}, {args.workers} workers)")
    if args.json:
        write_json(args.json, {
            "planner": args.planner, "second_option": second_name,
            "model": MODEL, "max_time_s": args.max_time, "seed": args.seed,
            "tasks": [{"name": t.name, "start": list(t.start), "target": list(t.target)}
                      for t in tasks],
            "rows": rows, "best": best, "runs": runs, "wall_s": wall, "lower_bound_s": lower,
        })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
