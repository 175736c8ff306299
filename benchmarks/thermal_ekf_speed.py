"""Wall time of the thermal EKF: one update of both segments at the control period.

Measured: :meth:`twosr_mpc.estimators.thermal.ThermalEKF.update` called every 0.02 s (the closed
loop's control period) on a recorded heat-then-cool cycle of the prototype (FibreThermal with its
own PI: 150 s at the soft set-point, then the rigid one; the readings through the ADC with the
robot file's noise, seed 0), ``--steps`` updates a run (15 000 by default: 300 s, one closed-loop
run); the inputs are prepared first, so only the filter is timed. One untimed run first
(imports, the CasADi Functions' construction), then ``--repeats`` timed runs
(``time.perf_counter`` around the loop, a fresh filter each). Printed: the median, fastest and
slowest time per update, the ratio to the 100 us budget, and the same machine's time per
:meth:`~twosr_mpc.model.thermal.FibreThermal.step` (documented as ~7 us on an idle machine) as a
yardstick of how loaded the machine was.

Usage: ``python benchmarks/thermal_ekf_speed.py [--repeats 5] [--steps 15000] [--json FILE]``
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
from twosr_mpc.estimators.thermal import ThermalEKF
from twosr_mpc.fileio import publish
from twosr_mpc.model.sensors import adc_counts
from twosr_mpc.model.thermal import FibreThermal

#: The per-update budget (us): a run has ~15 000 updates and the bench hundreds of runs.
BUDGET_US = 100.0
HEAT_S = 150.0


def inputs(robot: Robot, steps: int, dt_s: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(currents, counts) of ``steps`` control periods, shapes (steps, 2) and (steps + 1, 2)
    (the first reading before any step), and the FibreThermal wall time per step (us)."""
    th = robot.thermal
    rng = np.random.default_rng(seed)
    sim = FibreThermal(robot)
    currents = np.zeros((steps, 2))
    measured = np.zeros((steps + 1, 2))
    measured[0] = sim.measured_c
    for k in range(steps):
        sp = th.soft_setpoint_c if k * dt_s < HEAT_S else th.rigid_setpoint_c
        sim.step(np.array([sp, sp]), dt_s)
        currents[k] = sim.heater_current_a
        measured[k + 1] = sim.measured_c
    counts = adc_counts(robot, measured, th.thermistor_noise_v * rng.standard_normal(
        measured.shape))
    return currents, counts


def step_time_us(robot: Robot, steps: int, dt_s: float) -> float:
    """Wall time per FibreThermal.step (us) on this machine, now."""
    sim = FibreThermal(robot)
    sp = np.array([robot.thermal.soft_setpoint_c, robot.thermal.rigid_setpoint_c])
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(sp, dt_s)
    return (time.perf_counter() - t0) / steps * 1e6


def run_once(robot: Robot, currents: np.ndarray, counts: np.ndarray, dt_s: float) -> float:
    """Wall time (s) of one filter run over the inputs."""
    ekf = ThermalEKF(robot)
    ekf.reset(counts[0])
    rows = list(zip(currents, counts[1:], strict=True))
    t0 = time.perf_counter()
    for cur, y in rows:
        ekf.update(dt_s, cur, y)
    return time.perf_counter() - t0


def measure(repeats: int, steps: int, dt_s: float = CONTROL_PERIOD_S) -> dict:
    robot = load_robot()
    currents, counts = inputs(robot, steps, dt_s)
    run_once(robot, currents[:500], counts[:501], dt_s)  # warm-up
    walls = [run_once(robot, currents, counts, dt_s) for _ in range(repeats)]
    per = [w / steps * 1e6 for w in walls]
    median = statistics.median(per)
    fibre = step_time_us(robot, min(steps, 5000), dt_s)
    return {
        "benchmark": "thermal_ekf_speed",
        "steps": steps,
        "dt_s": dt_s,
        "repeats": repeats,
        "us_per_update": per,
        "median_us_per_update": median,
        "min_us_per_update": min(per),
        "max_us_per_update": max(per),
        "budget_us": BUDGET_US,
        "median_over_budget": median / BUDGET_US,
        "fibre_thermal_us_per_step": fibre,
        "median_over_fibre_step": median / fibre,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }


def markdown(r: dict) -> str:
    return "\n".join([
        f"ThermalEKF.update (both segments), {r['steps']} updates at {r['dt_s']:g} s, median of "
        f"{r['repeats']} repeats (numpy {r['numpy']}, Python {r['python']}, {r['machine']}).",
        "",
        "| median (us) | fastest (us) | slowest (us) | median / budget "
        "| FibreThermal.step (us) | median / step |",
        "|---|---|---|---|---|---|",
        f"| {r['median_us_per_update']:.1f} | {r['min_us_per_update']:.1f} "
        f"| {r['max_us_per_update']:.1f} | {r['median_over_budget']:.2f} "
        f"| {r['fibre_thermal_us_per_step']:.1f} | {r['median_over_fibre_step']:.1f} |",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs (median reported)")
    parser.add_argument("--steps", type=int, default=15000, help="updates per run")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.steps < 1:
        parser.error("--repeats and --steps must be >= 1")
    report = measure(args.repeats, args.steps)
    publish(markdown(report), report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
