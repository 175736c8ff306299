"""The motion layer's NLP (twosr_mpc.controllers.mpc.motion): solve time, warm against cold, per
mode.

For each model, each stiffness mode and each column set the upper layer can ask for, seeded random
episodes: a start (curvatures in +-KAPPA_START 1/m, heading in +-0.5 rad) and a goal offset from it
(position +-3 cm, heading +-0.3 rad, curvatures +-30 1/m; coordinates the mode cannot move just
stay in the cost). A closed loop of ``--steps`` control periods of ``--dt`` s drives the robot
with the *warm* planner (each solve warm-started from the previous plan shifted by the period);
at every one of those states a second planner, reset first, solves the same problem *cold* (its
initial guess is the proportional rollout). Times are ``MotionPlan.solve_time_s`` (wall time of
the ipopt call, ``time.perf_counter``), iterations ipopt's ``iter_count``; the default options
(ipopt CPU limit 0.05 s) are used, so "not solved" counts the solves that hit a limit or were
rejected. Build times (one NLP, ``MotionPlanner.prepare``) are listed apart.

Usage: ``python benchmarks/motion_nlp.py [--episodes E] [--steps S] [--dt DT] [--seed N]
[--models exact,paper] [--hessian exact|limited-memory|gauss-newton] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import casadi as ca
import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.controllers.mpc.motion import HESSIANS, MotionOptions, MotionPlanner
from twosr_mpc.model.kinematics import MODELS, get_kinematics
from twosr_mpc.model.modes import RIGID, mode_name

#: Every (mode, columns) the upper layer can use.
KEYS = (
    (RIGID, (2, 3, 4)),
    ((1, 0), (0,)), ((1, 0), (1,)), ((1, 0), (0, 1)),
    ((0, 1), (0,)), ((0, 1), (1,)), ((0, 1), (0, 1)),
    ((1, 1), (0,)), ((1, 1), (1,)), ((1, 1), (0, 1)),
)
KAPPA_START = 60.0
GOAL_DELTA = np.array([0.03, 0.03, 0.3, 30.0, 30.0])


def episode(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    start = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.5, 0.5),
                      *rng.uniform(-KAPPA_START, KAPPA_START, 2)])
    return start, start + rng.uniform(-1.0, 1.0, 5) * GOAL_DELTA


def run(models: list[str], episodes: int, steps: int, dt: float, seed: int,
        hessian: str = "exact") -> dict:
    robot = load_robot()
    opts = MotionOptions(shift_s=dt, hessian=hessian)
    out: dict = {"settings": {
        "episodes": episodes, "steps": steps, "dt_s": dt, "seed": seed,
        "horizon": opts.horizon, "step_s": opts.step_s, "max_cpu_s": opts.max_cpu_s,
        "max_iter": opts.max_iter, "hessian": opts.hessian, "casadi": ca.__version__,
        "python": platform.python_version(), "machine": platform.machine()},
        "rows": []}
    for model in models:
        kin = get_kinematics(robot, model)
        warm_pl = MotionPlanner(robot, model, opts)
        cold_pl = MotionPlanner(robot, model, opts)
        for sigma, cols in KEYS:
            t0 = time.perf_counter()
            warm_pl.prepare(cols, sigma)
            build_s = time.perf_counter() - t0
            cold_pl.prepare(cols, sigma)
            rng = np.random.default_rng([seed, KEYS.index((sigma, cols))])
            rec: dict[str, list] = {k: [] for k in ("t_warm", "t_cold", "it_warm", "it_cold",
                                                    "st_warm", "st_cold")}
            for _ in range(episodes):
                q, goal = episode(rng)
                warm_pl.reset()
                for i in range(steps):
                    plan = warm_pl.plan(q, goal, cols, sigma)
                    if i > 0:  # the first solve of an episode is cold: counted below only
                        rec["t_warm"].append(plan.solve_time_s)
                        rec["it_warm"].append(warm_pl.last_stats.get("iter_count", -1))
                        rec["st_warm"].append(plan.status)
                    cold_pl.reset()
                    cold = cold_pl.plan(q, goal, cols, sigma)
                    rec["t_cold"].append(cold.solve_time_s)
                    rec["it_cold"].append(cold_pl.last_stats.get("iter_count", -1))
                    rec["st_cold"].append(cold.status)
                    q = np.asarray(kin.step(q, sigma, plan.v, dt)).ravel()
            row = {"model": model, "mode": list(sigma), "columns": list(cols),
                   "build_s": build_s}
            for kind in ("warm", "cold"):
                t_ms = np.asarray(rec[f"t_{kind}"]) * 1e3
                its = np.asarray(rec[f"it_{kind}"])
                row[kind] = {"n": int(t_ms.size), "median_ms": float(np.median(t_ms)),
                             "p95_ms": float(np.percentile(t_ms, 95)),
                             "max_ms": float(np.max(t_ms)),
                             "median_iter": float(np.median(its)),
                             "p95_iter": float(np.percentile(its, 95)),
                             "not_solved": int(sum(s != "solved" for s in rec[f"st_{kind}"]))}
            out["rows"].append(row)
    return out


def markdown(r: dict) -> str:
    s = r["settings"]
    lines = [
        f"Motion NLP: N = {s['horizon']}, step {s['step_s']} s, {s['hessian']} Hessian, ipopt "
        f"CPU limit {s['max_cpu_s']} s; {s['episodes']} episodes x {s['steps']} steps of "
        f"{s['dt_s']} s per row, seed {s['seed']}; CasADi {s['casadi']}, Python {s['python']}, "
        f"{s['machine']}",
        "",
        "| model | mode | columns | build (s) | cold median / p95 (ms) | warm median / p95 (ms) "
        "| iterations cold / warm (median, p95) | not solved cold / warm |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in r["rows"]:
        c, w = row["cold"], row["warm"]
        lines.append(
            f"| {row['model']} | {mode_name(tuple(row['mode']))} | {tuple(row['columns'])} | "
            f"{row['build_s']:.2f} | {c['median_ms']:.1f} / {c['p95_ms']:.1f} | "
            f"{w['median_ms']:.1f} / {w['p95_ms']:.1f} | "
            f"{c['median_iter']:.0f}, {c['p95_iter']:.0f} / {w['median_iter']:.0f}, "
            f"{w['p95_iter']:.0f} | {c['not_solved']}/{c['n']} / {w['not_solved']}/{w['n']} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--dt", type=float, default=CONTROL_PERIOD_S)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--hessian", default="exact", choices=HESSIANS)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    models = [m for m in a.models.split(",") if m]
    result = run(models, a.episodes, a.steps, a.dt, a.seed, a.hessian)
    print(markdown(result))
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
