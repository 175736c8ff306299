"""The MPC's targets, checked on the rows of a ``twosr-mpc bench`` sweep with the MPC and the
greedy baselines.

Usage: ``python benchmarks/targets.py bench-out/runs.jsonl``

First, per group of tasks (the paper's, the two random suites, the scenarios, all) and per
baseline (the per-task faster greedy, then Algorithm 1 and the weighted variant alone), paired by
task, seed, model and slip: the baseline's mean time, the MPC's mean saving, whether it was never
slower and never switched more, and both success rates
(:func:`twosr_mpc.analysis.comparison.comparison_table`). Then the MPC's own figures per group:
median ratio to the lower bound, worst compute p95 per step and worst wall time of a task.
Compute figures are only meaningful from a sweep run with ``-j 1`` (parallel runs share the
cores). ``--rebound`` judges each row against the present bound
(:func:`twosr_mpc.analysis.bench.rebound`), for rows measured before it was sharpened.
``--compute free|realtime`` keeps only the rows with free compute or with compute charged
(a file may hold both: ``benchmarks/realtime_targets.py`` writes both kinds of MPC run).
"""

from __future__ import annotations

import argparse
import statistics

from twosr_mpc.analysis.bench import read_rows, rebound
from twosr_mpc.analysis.comparison import comparison_table
from twosr_mpc.config.params import load_robot
from twosr_mpc.config.suites import SUITE_GROUPS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", help="runs.jsonl of a bench sweep")
    parser.add_argument("--rebound", action="store_true",
                        help="compute each row's bound again with the present code")
    parser.add_argument("--compute", choices=("free", "realtime"), default=None,
                        help="only the rows with free compute, or with compute charged")
    args = parser.parse_args()
    rows = list(read_rows(args.runs).values())
    if args.compute is not None:
        rows = [r for r in rows if bool(r.get("realtime")) == (args.compute == "realtime")]
    if args.rebound:
        robot = load_robot()
        rows = [rebound(r, robot) for r in rows]
    print(comparison_table(rows))
    print("| tasks | MPC runs | median MPC / bound | worst p95 (ms) | worst wall (s) |")
    print("|---|---|---|---|---|")
    for name, prefix in [*SUITE_GROUPS, ("all", "")]:
        mpc = [r for r in rows if r["planner"] == "mpc" and r["task"].startswith(prefix)]
        if not mpc:
            continue
        ratios = [r["ratio_to_bound"] for r in mpc if r.get("ratio_to_bound")]
        p95 = [r["compute_p95_s"] for r in mpc if r.get("compute_p95_s") is not None]
        wall = [r["wall_s"] for r in mpc if r.get("wall_s") is not None]
        median = f"{statistics.median(ratios):.3f}" if ratios else "—"
        print(f"| {name} | {len(mpc)} | {median} | {max(p95, default=0.0) * 1e3:.1f} | "
              f"{max(wall, default=0.0):.1f} |")


if __name__ == "__main__":
    main()
