"""The MPC's targets, checked on the rows of a ``twosr-mpc bench`` sweep with both planners.

Usage: ``python benchmarks/targets.py bench-out/runs.jsonl``

Per group of tasks (the paper's, the two random suites, the scenarios): MPC never slower than
greedy (paired by task and seed), mean task-time saving, switches never more, success rate,
median ratio to the lower bound, worst compute p95 per step and worst wall time of a task. Compute
figures are only meaningful from a sweep run with ``-j 1`` (parallel runs share the cores).
"""

from __future__ import annotations

import argparse
import json
import statistics

from twosr_mpc.analysis.bench import SUITE_GROUPS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", help="runs.jsonl of a bench sweep")
    args = parser.parse_args()
    with open(args.runs, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    pairs: dict[tuple, dict] = {}
    for r in rows:
        pairs.setdefault((r["task"], r["seed"], r["model"], r["slip"]), {})[r["planner"]] = r
    print("| tasks | pairs | never slower | slower on | mean saving | switches never more | "
          "MPC success | median MPC / bound | worst p95 (ms) | worst wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, prefix in SUITE_GROUPS:
        group = [p for (task, *_), p in pairs.items() if task.startswith(prefix)
                 and "mpc" in p and "greedy" in p]
        if not group:
            continue
        both = [(p["mpc"], p["greedy"]) for p in group
                if p["mpc"]["success"] and p["greedy"]["success"]]
        slower = [m["task"] for m, g in both if m["task_time_s"] > g["task_time_s"] + 1e-6]
        saving = statistics.mean(1 - m["task_time_s"] / g["task_time_s"] for m, g in both)
        more = sum(m["switches"] > g["switches"] for m, g in both)
        success = sum(p["mpc"]["success"] for p in group) / len(group)
        ratios = [p["mpc"]["ratio_to_bound"] for p in group if p["mpc"]["ratio_to_bound"]]
        p95 = max(p["mpc"]["compute_p95_s"] for p in group) * 1e3
        wall = max(p["mpc"]["wall_s"] for p in group)
        print(f"| {name} | {len(group)} | {'yes' if not slower else 'no'} | "
              f"{', '.join(slower) or '-'} | {saving:.1%} | {'yes' if not more else 'no'} | "
              f"{success:.0%} | {statistics.median(ratios):.3f} | {p95:.1f} | {wall:.1f} |")


if __name__ == "__main__":
    main()
