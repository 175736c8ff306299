"""How the MPC's solve times grow with the problem: the mode layer against the number of
switches it may plan, the motion NLPs against their horizons.

* Mode layer: its size does not depend on the task's length (it is in continuous time), only
  on the number K of heating cycles allowed per segment (2 heater switches each): the MILP has
  8K + 2 continuous and K^2 + 4K binary variables. HiGHS solve times over the same random
  problems for K = 1 .. 4, against the enumeration of every mode sequence (one LP each: 13 for
  K = 1, 341 for K = 2; 2^(K^2 + 2K) growth makes K = 3 impractical).
* Motion layer: one warm-started ipopt solve of the rigid-driving and the Case-1 bending
  tracking NLP for horizons N = 10, 25, 50, 100 steps of 0.02 s, and of the minimum-time drive
  (whose horizon is the whole remaining drive) for N = 10, 20, 40, 80 steps.

Medians and p95 over repeats, printed as Markdown. Usage: ``python benchmarks/mpc_scaling.py``
"""

from __future__ import annotations

import time

import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.controllers.mpc.drive import DriveOptions, MinTimeDrive
from twosr_mpc.controllers.mpc.motion import MotionOptions, MotionPlanner
from twosr_mpc.controllers.mpc.schedule import ScheduleSolver
from twosr_mpc.model.modes import RIGID
from twosr_mpc.model.wheels import wheel_functions
from twosr_mpc.testing.schedules import enumerate_modes, mode_sequences, random_problem

#: Random mode-layer problems timed per K, and how many of them the enumeration also solves.
N_PROBLEMS = 60
N_ENUMERATED = {1: 60, 2: 10}


def _stats(ts: list[float]) -> str:
    a = np.asarray(ts) * 1e3
    return f"{np.median(a):.2f} | {np.percentile(a, 95):.2f}"


def main() -> None:
    rng = np.random.default_rng(0)
    problems = [random_problem(rng) for _ in range(N_PROBLEMS)]
    print(f"## Mode layer ({N_PROBLEMS} random problems)\n")
    print("| cycles per segment K | heater switches | variables (continuous + binary) | "
          "MILP median (ms) | p95 | mode sequences | enumeration median (ms) | p95 |")
    print("|---|---|---|---|---|---|---|---|")
    for k in (1, 2, 3, 4):
        solver = ScheduleSolver(max_cycles=k)
        milp = []
        for p in problems:
            t0 = time.perf_counter()
            solver.solve(p)
            milp.append(time.perf_counter() - t0)
        n_cont, n_bin = solver.n_variables
        enum_cols = "- | - | -"
        if k in N_ENUMERATED:
            enum = []
            for p in problems[:N_ENUMERATED[k]]:
                t0 = time.perf_counter()
                enumerate_modes(p, max_cycles=k)
                enum.append(time.perf_counter() - t0)
            enum_cols = f"{len(mode_sequences(k))} | {_stats(enum)}"
        print(f"| {k} | up to {4 * k} | {n_cont} + {n_bin} | {_stats(milp)} | {enum_cols} |")

    robot = load_robot()
    q = np.array([0.25, 0.25, 0.0, 10.0, -5.0])
    drive_goal = q + np.array([0.03, -0.02, 0.3, 0.0, 0.0])
    bend_goal = q + np.array([0.0, 0.0, 0.0, 20.0, 0.0])
    print("\n## Motion layer: one warm solve per step, 30 steps (0.02 s)\n")
    print("| horizon N | rigid drive median (ms) | p95 | Case-1 bend median (ms) | p95 |")
    print("|---|---|---|---|---|")
    for n in (10, 25, 50, 100):
        opts = MotionOptions(horizon=n, step_s=CONTROL_PERIOD_S, stage_cost="norm",
                             accel_limit=True, max_cpu_s=1.0)
        row = []
        for goal, cols, sigma in ((drive_goal, (2, 3, 4), RIGID), (bend_goal, (0,), (1, 0))):
            planner = MotionPlanner(robot, options=opts)
            planner.plan(q, goal, cols, sigma)  # builds and cold-solves once
            times = []
            for _ in range(30):
                t0 = time.perf_counter()
                planner.plan(q, goal, cols, sigma)
                times.append(time.perf_counter() - t0)
            row.append(_stats(times))
        print(f"| {n} | {row[0]} | {row[1]} |")

    print("\n## Minimum-time drive: one warm solve per control step along a drive\n")
    print("| steps N | median (ms) | p95 |")
    print("|---|---|---|")
    start = np.array([0.25, 0.25, -0.5, 10.0, -5.0])
    goal = np.array([0.28, 0.22, 0.6, 10.0, -5.0])
    for n in (10, 20, 40, 80):
        drive = MinTimeDrive(robot, options=DriveOptions(horizon=n, max_cpu_s=5.0))
        times, t_s, qk, omega = [], 0.0, start.copy(), np.zeros(4)
        plan = drive.plan(t_s, qk, goal, 0.4, omega)  # builds and cold-solves once
        vmat = np.asarray(wheel_functions(robot)(start, RIGID))
        while plan is not None and plan.end_time_s > 0.05 and len(times) < 40:
            qk, t_s = plan.q_sequence[1], t_s + plan.hold_s  # the robot follows the plan
            omega = vmat @ plan.v_sequence[0]
            t0 = time.perf_counter()
            plan = drive.plan(t_s, qk, goal, 0.4, omega)
            times.append(time.perf_counter() - t0)
        print(f"| {n} | {_stats(times)} |")


if __name__ == "__main__":
    main()
