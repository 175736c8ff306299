"""Wall time of the thermal model: 300 s of both segments at the control period.

Measured: :meth:`twosr_mpc.model.thermal.FibreThermal.step` called every 0.02 s (the closed
loop's control period) for ``--sim-s`` simulated seconds (300 by default), segment 1 heated to
the soft set-point and segment 2 held at the rigid one, from a fresh model at ambient
temperature; one untimed run first (imports, first-call costs), then ``--repeats`` timed runs
(``time.perf_counter`` around the loop). Printed: the median, the fastest and the slowest run,
the time per step, the real-time factor (simulated over wall time) and the ratio of the median
to the budget the test suite once asserted (0.5 s for 300 s; below 1 is within it).

Usage: ``python benchmarks/thermal_speed.py [--repeats 7] [--sim-s 300] [--json FILE]``
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from twosr_mpc import Robot, load_robot
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.fileio import publish
from twosr_mpc.model.thermal import FibreThermal

#: The former test's budget: wall time (s) for 300 s of both segments, scaled with --sim-s.
BUDGET_S_PER_300_S = 0.5
REFERENCE_SIM_S = 300.0


def run_once(robot: Robot, sim_s: float, dt_s: float) -> float:
    """Wall time (s) of one run of ``sim_s`` simulated seconds at steps of ``dt_s``."""
    sim = FibreThermal(robot)
    sp = np.array([robot.thermal.soft_setpoint_c, robot.thermal.rigid_setpoint_c])
    n = round(sim_s / dt_s)
    t0 = time.perf_counter()
    for _ in range(n):
        sim.step(sp, dt_s)
    elapsed = time.perf_counter() - t0
    if abs(sim.time_s - n * dt_s) > 1e-6:
        raise RuntimeError(f"simulated {sim.time_s} s, expected {n * dt_s} s")
    return elapsed


def measure(repeats: int, sim_s: float, dt_s: float = CONTROL_PERIOD_S) -> dict:
    robot = load_robot()
    run_once(robot, min(sim_s, 10.0), dt_s)  # warm-up
    walls = [run_once(robot, sim_s, dt_s) for _ in range(repeats)]
    median = statistics.median(walls)
    budget = BUDGET_S_PER_300_S * sim_s / REFERENCE_SIM_S
    steps = round(sim_s / dt_s)
    return {
        "benchmark": "thermal_speed",
        "sim_s": sim_s,
        "dt_s": dt_s,
        "steps": steps,
        "repeats": repeats,
        "wall_s": walls,
        "median_wall_s": median,
        "min_wall_s": min(walls),
        "max_wall_s": max(walls),
        "median_us_per_step": median / steps * 1e6,
        "real_time_factor": sim_s / median,
        "budget_s": budget,
        "median_over_budget": median / budget,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }


def markdown(r: dict) -> str:
    return "\n".join([
        f"FibreThermal.step, {r['sim_s']:g} s of both segments at {r['dt_s']:g} s steps "
        f"({r['steps']} steps), median of {r['repeats']} repeats (numpy {r['numpy']}, "
        f"Python {r['python']}, {r['machine']}).",
        "",
        "| median (s) | fastest (s) | slowest (s) | per step (us) | real-time factor "
        "| budget (s) | median / budget |",
        "|---|---|---|---|---|---|---|",
        f"| {r['median_wall_s']:.3f} | {r['min_wall_s']:.3f} | {r['max_wall_s']:.3f} "
        f"| {r['median_us_per_step']:.1f} | {r['real_time_factor']:.0f}x "
        f"| {r['budget_s']:.3f} | {r['median_over_budget']:.2f} |",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs (median reported)")
    parser.add_argument("--sim-s", type=float, default=REFERENCE_SIM_S,
                        help="simulated seconds per run")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    if args.repeats < 1 or not args.sim_s > 0:
        parser.error("--repeats must be >= 1 and --sim-s > 0")
    report = measure(args.repeats, args.sim_s)
    publish(markdown(report), report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
