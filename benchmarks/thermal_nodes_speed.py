"""Wall time of the nodal thermal plant against the lumped model, per step.

Measured: :meth:`twosr_mpc.model.thermal_nodes.NodalFibreThermal.step` and
:meth:`twosr_mpc.model.thermal.FibreThermal.step`, each called every 0.02 s (the control period)
for ``--sim-s`` simulated seconds (60 by default), segment 1 heated to the soft set-point and
segment 2 held at the rigid one, from a fresh model at ambient temperature. The two models run
alternately, ``--repeats`` times each (one untimed run of each first), so that a busy machine
slows both alike; ``time.perf_counter`` around the stepping loop. Printed: per model the fastest
and the median time per step, and the ratio nodal / lumped of each (the fastest runs are the
least disturbed, the ratio of the fastest the figure to quote).

Usage: ``python benchmarks/thermal_nodes_speed.py [--repeats 15] [--sim-s 60] [--sections N]
[--json FILE]``
"""

from __future__ import annotations

import argparse
import dataclasses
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
from twosr_mpc.model.thermal_nodes import NodalFibreThermal

MODELS = {"lumped": FibreThermal, "nodal": NodalFibreThermal}


def run_once(model: type, robot: Robot, sim_s: float, dt_s: float) -> float:
    """Wall time (s) of one run of ``sim_s`` simulated seconds at steps of ``dt_s``."""
    sim = model(robot)
    sp = np.array([robot.thermal.soft_setpoint_c, robot.thermal.rigid_setpoint_c])
    n = round(sim_s / dt_s)
    t0 = time.perf_counter()
    for _ in range(n):
        sim.step(sp, dt_s)
    return time.perf_counter() - t0


def measure(repeats: int, sim_s: float, sections: int | None = None,
            dt_s: float = CONTROL_PERIOD_S) -> dict:
    robot = load_robot()
    if sections is not None:
        nodes = robot.segment_nodes
        robot = dataclasses.replace(robot, segment_nodes=dataclasses.replace(
            nodes, sections=sections, thermistor_section=(sections + 1) // 2))
    steps = round(sim_s / dt_s)
    walls: dict[str, list[float]] = {name: [] for name in MODELS}
    for model in MODELS.values():
        run_once(model, robot, min(sim_s, 5.0), dt_s)  # warm-up
    for _ in range(repeats):
        for name, model in MODELS.items():
            walls[name].append(run_once(model, robot, sim_s, dt_s))
    us = {name: {"min_us_per_step": min(w) / steps * 1e6,
                 "median_us_per_step": statistics.median(w) / steps * 1e6}
          for name, w in walls.items()}
    return {
        "benchmark": "thermal_nodes_speed",
        "sections": robot.segment_nodes.sections,
        "sim_s": sim_s,
        "dt_s": dt_s,
        "steps": steps,
        "repeats": repeats,
        "wall_s": walls,
        "per_step": us,
        "ratio_min": us["nodal"]["min_us_per_step"] / us["lumped"]["min_us_per_step"],
        "ratio_median": us["nodal"]["median_us_per_step"] / us["lumped"]["median_us_per_step"],
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }


def markdown(r: dict) -> str:
    lines = [
        f"NodalFibreThermal ({r['sections']} sections) against FibreThermal, {r['sim_s']:g} s of "
        f"both segments at {r['dt_s']:g} s steps ({r['steps']} steps), {r['repeats']} "
        f"alternating runs each (numpy {r['numpy']}, Python {r['python']}, {r['machine']}).",
        "",
        "| model | fastest (us/step) | median (us/step) |",
        "|---|---|---|",
    ]
    for name, s in r["per_step"].items():
        lines.append(f"| {name} | {s['min_us_per_step']:.1f} | {s['median_us_per_step']:.1f} |")
    lines.append(f"| nodal / lumped | {r['ratio_min']:.2f} | {r['ratio_median']:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed runs of each model")
    parser.add_argument("--sim-s", type=float, default=60.0, help="simulated seconds per run")
    parser.add_argument("--sections", type=int, default=None,
                        help="sections per segment (default: the robot file's)")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    if args.repeats < 1 or not args.sim_s > 0 or (args.sections is not None
                                                  and args.sections < 1):
        parser.error("--repeats and --sections must be >= 1 and --sim-s > 0")
    report = measure(args.repeats, args.sim_s, args.sections)
    publish(markdown(report), report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
