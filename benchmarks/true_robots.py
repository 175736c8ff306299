"""The MPC on true robots that are not its model: the targets of sampled robots.

Usage::

    python benchmarks/true_robots.py --robots 20 --uniform 10 -j 2 --out true-robots

Every task of the paper's five and the first ``--uniform`` tasks of the uniform suite runs on
``--robots`` true robots sampled from the robot file's ``[variation]`` table (seeds 0 … N − 1,
:func:`twosr_mpc.config.variation.sample_robot`), with the controller keeping the robot file:
the MPC, both greedy baselines, and the *oracle* (the MPC given the true robot as its model).
The sweep is a ``twosr-mpc bench`` sweep (resumable: ``OUT/runs.jsonl``). It then reports:

* the MPC's success rate and its runs that ended with ``max_time``;
* the MPC's heater switches against the stated bound (at most
  :data:`HEATER_SWITCHES_PER_SEGMENT` per segment: one heating cycle, the heater switching once
  per intended transition);
* the MPC's task time over the oracle's on the same robot and task: the median and the largest;
* the share of pairs on which the MPC was no slower than the faster greedy.
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from twosr_mpc.analysis.bench import BenchRun, run_bench, stderr_progress
from twosr_mpc.analysis.comparison import FASTER_GREEDY, baseline_row, pair_runs
from twosr_mpc.config.params import load_robot
from twosr_mpc.config.suites import default_suites
from twosr_mpc.config.variation import sample_robot, variation_values

#: The MPC's heater-switch bound per segment per task.
HEATER_SWITCHES_PER_SEGMENT = 2
#: The planners run on each true robot (and the oracle MPC besides).
PLANNERS = ("greedy", "greedy-weighted", "mpc")


def runs(n_robots: int, n_uniform: int) -> list[BenchRun]:
    """The sweep's runs."""
    robot = load_robot()
    suites = {s.name: s for s in default_suites(robot)}
    tasks = list(suites["paper"].tasks) + list(suites["uniform"].tasks)[:n_uniform]
    out = []
    for v in range(n_robots):
        for task in tasks:
            out += [BenchRun(task, p, variation=v) for p in PLANNERS]
            out.append(BenchRun(task, "mpc", variation=v, oracle=True))
    return out


def report(rows: list[dict]) -> str:
    """The targets' figures as Markdown."""
    mpc = [r for r in rows if r["planner"] == "mpc" and not r["oracle"]]
    oracle = {(r["task"], r["variation"]): r for r in rows
              if r["planner"] == "mpc" and r["oracle"]}
    reached = [r for r in mpc if r["success"]]
    max_time = [r for r in mpc if r["status"] == "max_time"]
    # per heater where the row has it (the sum of both, against twice the bound, in rows of
    # earlier sweeps)
    over = [r for r in mpc if (r["heater_switches_max"] > HEATER_SWITCHES_PER_SEGMENT
                               if r.get("heater_switches_max") is not None else
                               r.get("heater_switches") is not None
                               and r["heater_switches"] > 2 * HEATER_SWITCHES_PER_SEGMENT)]
    ratios = []
    for r in reached:
        o = oracle.get((r["task"], r["variation"]))
        if o is not None and o["success"]:
            ratios.append(r["task_time_s"] / o["task_time_s"])
    pairs = pair_runs(r for r in rows if not r["oracle"])
    no_slower, paired = 0, 0
    for by_planner in pairs.values():
        m, g = by_planner.get("mpc"), baseline_row(by_planner, FASTER_GREEDY)
        if m is None or g is None or not g["success"]:
            continue
        paired += 1
        no_slower += int(m["success"] and m["task_time_s"] <= g["task_time_s"] + 1e-6)
    moved = sum(int(r.get("part_molten_moves") or 0) for r in rows)
    lines = [
        "| figure | value |", "|---|---|",
        f"| MPC runs (true robots × tasks) | {len(mpc)} |",
        f"| MPC success | {len(reached)}/{len(mpc)} |",
        f"| MPC runs ending with max_time | {len(max_time)} |",
        f"| MPC runs over {HEATER_SWITCHES_PER_SEGMENT} switches of one heater | {len(over)} |",
        f"| MPC / oracle, median | {statistics.median(ratios):.3f} |" if ratios else
        "| MPC / oracle, median | — |",
        f"| MPC / oracle, largest | {max(ratios):.3f} |" if ratios else
        "| MPC / oracle, largest | — |",
        f"| MPC no slower than the faster greedy | {no_slower}/{paired} "
        f"({100.0 * no_slower / paired if paired else 0.0:.1f} %) |",
        f"| steps moved while a segment was part-molten (all runs) | {moved} |",
    ]
    lines += ["", per_robot(rows)]
    failed = [r for r in rows if not r["success"]]
    if failed:
        lines += ["", "Runs that did not reach: " + ", ".join(
            f"{r['task']} {r['planner']}{' oracle' if r['oracle'] else ''} robot "
            f"{r['variation']} ({r['status']})" for r in failed)]
    return "\n".join(lines) + "\n"


def per_robot(rows: list[dict]) -> str:
    """Per true robot: how it differs from the robot file, and the MPC against its oracle and
    against the faster greedy, as Markdown."""
    robot = load_robot()
    out = ["| robot | room (C) | coil R | latent heat | room loss | alloy mass | wheel radius "
           "| MPC / oracle, median (max) | MPC / faster greedy, median (max) | tasks |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for v in sorted({r["variation"] for r in rows if r["variation"] is not None}):
        mine = [r for r in rows if r["variation"] == v]
        oracle = {r["task"]: r for r in mine if r["planner"] == "mpc" and r["oracle"]}
        pairs = pair_runs(r for r in mine if not r["oracle"])
        vs_oracle, vs_greedy = [], []
        for by_planner in pairs.values():
            m, g = by_planner.get("mpc"), baseline_row(by_planner, FASTER_GREEDY)
            if m is None or not m["success"]:
                continue
            o = oracle.get(m["task"])
            if o is not None and o["success"]:
                vs_oracle.append(m["task_time_s"] / o["task_time_s"])
            if g is not None and g["success"]:
                vs_greedy.append(m["task_time_s"] / g["task_time_s"])
        if not vs_oracle:
            continue
        x = variation_values(sample_robot(robot, v), robot)
        out.append(
            f"| {v} | {x['ambient_c']:.1f} | {x['coil_resistance_ratio']:.3f} "
            f"| {x['latent_heat_ratio']:.3f} | {x['room_loss_ratio']:.3f} "
            f"| {x['alloy_mass_ratio']:.3f} | {x['wheel_radius_ratio']:.3f} "
            f"| {statistics.median(vs_oracle):.3f} ({max(vs_oracle):.3f}) "
            f"| {statistics.median(vs_greedy):.3f} ({max(vs_greedy):.3f}) | {len(vs_oracle)} |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=20, help="true robots (default 20)")
    parser.add_argument("--uniform", type=int, default=10,
                        help="uniform tasks besides the paper's five (default 10)")
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--out", default="true-robots")
    args = parser.parse_args()
    todo = runs(args.robots, args.uniform)
    out = Path(args.out)
    if args.jobs > 1:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            rows = run_bench(todo, pool, out, None, stderr_progress)
    else:
        rows = run_bench(todo, None, out, None, stderr_progress)
    text = report(rows)
    (out / "targets.md").write_text(text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
