"""Wheel-drive allocation: the QP's time per step, and how well it tracks the command compared
with uniform scaling of v (the naive alternative).

A seeded random scenario of control steps (``dt`` = 0.02 s by default) in phases of 10-60 steps:
each phase has a stiffness mode (kept or redrawn at random), a configuration with curvatures in
+-100 1/m that drifts a little every step (so ``V`` changes and OSQP gets a new ``Ax`` every step,
the worst case), and a command: half the phases within the wheel limits, half 2-5 times beyond
them, with 5 % per-step jitter. ``omega_prev`` is each method's own previous output.

Measured:

* time of ``WheelAllocator.allocate`` (``time.perf_counter`` around the call) over all steps and
  over the steps that called OSQP, and of OSQP's update + warm start + solve alone
  (``Allocation.solve_time_s``);
* the weighted tracking error ``||W (v - v_cmd)||`` (rad/s of wheel speed, default weights) of the
  QP and of uniform scaling, (a) paired: uniform scaling from the QP's own ``omega_prev`` at every
  step, (b) closed loop: each method from its own previous wheel speeds; plus, for reference, the
  current plant's speed-only scaling, which ignores the acceleration limit.

Usage: ``python benchmarks/allocation_qp.py [--steps N] [--seed S] [--dt DT] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import osqp

from twosr_mpc import load_robot
from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.model.modes import MODES, RIGID
from twosr_mpc.model.wheels import configuration_matrix
from twosr_mpc.plants.allocation import WheelAllocator, default_weights, uniform_scaling

#: Two errors closer than this (rad/s) count as equal.
TIE_TOL = 1e-6
KAPPA_MAX = 100.0
WARMUP_STEPS = 200


def scenario(rng: np.random.Generator, n: int, robot) -> list[tuple]:
    """Steps (V, sigma, v_cmd, beyond) of the random scenario."""
    steps: list[tuple] = []
    sigma = RIGID
    while len(steps) < n:
        if steps and rng.random() < 0.5:
            sigma = MODES[rng.integers(4)]
        kappa = rng.uniform(-KAPPA_MAX, KAPPA_MAX, 2)
        V = configuration_matrix([0, 0, 0, *kappa], sigma, robot)
        usable = np.abs(V).max(axis=0) > 0
        base = np.where(usable, rng.normal(size=5), 0.0)
        beyond = bool(rng.random() < 0.5)
        factor = rng.uniform(2.0, 5.0) if beyond else rng.uniform(0.2, 1.0)
        base *= factor * robot.motors.max_wheel_speed_rad_s / np.max(np.abs(V @ base))
        for _ in range(int(rng.integers(10, 61))):
            kappa = np.clip(kappa + rng.normal(scale=0.5, size=2), -KAPPA_MAX, KAPPA_MAX)
            V = configuration_matrix([0, 0, 0, *kappa], sigma, robot)
            v_cmd = base * (1.0 + 0.05 * rng.normal(size=5))
            steps.append((V, sigma, v_cmd, beyond))
    return steps[:n]


def speed_only(V: np.ndarray, v_cmd: np.ndarray, omega_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The current plant's rule: scale v so that the fastest wheel is at most omega_max."""
    omega = V @ v_cmd
    peak = float(np.max(np.abs(omega)))
    s = 1.0 if peak <= omega_max else omega_max / peak
    return s * v_cmd, s * omega


def rate_excess(omega: np.ndarray, omega_prev: np.ndarray, V: np.ndarray, step: float) -> float:
    """Largest rate-limit excess (rad/s) over the driven wheels."""
    driven = np.abs(V).max(axis=1) > 0
    return float(max(0.0, np.max((np.abs(omega - omega_prev) - step)[driven], initial=0.0)))


def run(n_steps: int, seed: int, dt: float) -> dict:
    robot = load_robot()
    w = default_weights(robot)
    wmax = robot.motors.max_wheel_speed_rad_s
    step = robot.motors.max_wheel_accel_rad_s2 * dt

    alloc = WheelAllocator(robot)
    om = np.zeros(4)  # warm-up with another seed: first-call costs out of the statistics
    for V, _, v_cmd, _ in scenario(np.random.default_rng(seed + 1), WARMUP_STEPS, robot):
        om = alloc.allocate(V, v_cmd, om, dt).omega
    alloc.counts = dict.fromkeys(alloc.counts, 0)

    steps = scenario(np.random.default_rng(seed), n_steps, robot)
    t_alloc, t_osqp, used_osqp, saturated, beyond_flags = [], [], [], [], []
    e_qp, e_pair, pair_feasible, qp_excess = [], [], [], []
    fallback_reasons: dict[str, int] = {}
    e_naive, e_speed, naive_excess, speed_excess = [], [], [], []
    statuses: dict[str, int] = {}
    om_qp = om_naive = om_speed = np.zeros(4)
    for V, _sigma, v_cmd, beyond in steps:
        osqp_before = alloc.counts["osqp"]
        t0 = time.perf_counter()
        a = alloc.allocate(V, v_cmd, om_qp, dt)
        t_alloc.append(time.perf_counter() - t0)
        used_osqp.append(alloc.counts["osqp"] > osqp_before)
        t_osqp.append(a.solve_time_s)
        statuses[a.status] = statuses.get(a.status, 0) + 1
        saturated.append(a.saturated)
        beyond_flags.append(beyond)
        e_qp.append(float(np.linalg.norm(w * (a.v - v_cmd))))
        qp_excess.append(rate_excess(a.omega, om_qp, V, step))
        if a.status == "fallback":
            why = str(alloc.last_osqp_status)
            fallback_reasons[why] = fallback_reasons.get(why, 0) + 1

        b = uniform_scaling(V, v_cmd, om_qp, dt, robot)  # paired: same omega_prev as the QP
        e_pair.append(float(np.linalg.norm(w * (b.v - v_cmd))))
        pair_feasible.append(b.status == "scaled")
        om_qp = a.omega

        c = uniform_scaling(V, v_cmd, om_naive, dt, robot)  # closed loop on its own
        e_naive.append(float(np.linalg.norm(w * (c.v - v_cmd))))
        naive_excess.append(rate_excess(c.omega, om_naive, V, step))
        om_naive = c.omega

        v_s, om_s = speed_only(V, v_cmd, wmax)
        e_speed.append(float(np.linalg.norm(w * (v_s - v_cmd))))
        speed_excess.append(rate_excess(om_s, om_speed, V, step))
        om_speed = om_s

    us = 1e6
    t_alloc_a, t_osqp_a = np.asarray(t_alloc) * us, np.asarray(t_osqp) * us
    used = np.asarray(used_osqp)
    e_qp_a, e_pair_a, feas = np.asarray(e_qp), np.asarray(e_pair), np.asarray(pair_feasible)
    diff = e_qp_a - e_pair_a

    cut = np.asarray(saturated)

    def stats(x: np.ndarray, with_cut: bool = False) -> dict:
        if x.size == 0:
            return {"n": 0}
        out = {"n": int(x.size), "median": float(np.median(x)),
               "p95": float(np.percentile(x, 95)), "mean": float(np.mean(x)),
               "max": float(np.max(x))}
        if with_cut:  # over the steps where the QP cut the command
            out["mean_cut_steps"] = float(np.mean(x[cut])) if cut.any() else 0.0
        return out

    return {
        "settings": {"steps": n_steps, "seed": seed, "dt_s": dt, "warmup_steps": WARMUP_STEPS,
                     "omega_max_rad_s": wmax, "rate_step_rad_s": step,
                     "osqp": osqp.__version__, "python": platform.python_version(),
                     "machine": platform.machine(), "tie_tol": TIE_TOL},
        "timing_us": {
            "allocate_all_steps": stats(t_alloc_a),
            "allocate_osqp_steps": stats(t_alloc_a[used]),
            "osqp_update_solve": stats(t_osqp_a[used]),
        },
        "counts": {**alloc.counts, "statuses": statuses, "fallback_osqp_status": fallback_reasons,
                   "saturated": int(np.sum(saturated)),
                   "beyond_limit_commands": int(np.sum(beyond_flags))},
        "paired": {
            "qp": stats(e_qp_a, True),
            "uniform": stats(e_pair_a, True),
            "qp_better_or_equal": float(np.mean(diff <= TIE_TOL)),
            "qp_strictly_better": float(np.mean(diff < -TIE_TOL)),
            "uniform_feasible_steps": int(np.sum(feas)),
            "qp_better_or_equal_when_uniform_feasible": float(np.mean(diff[feas] <= TIE_TOL)),
            "qp_worst_excess_when_uniform_feasible": float(np.max(diff[feas], initial=0.0)),
        },
        "closed_loop": {
            "qp": stats(e_qp_a, True),
            "qp_rate_violations": int(np.sum(np.asarray(qp_excess) > 1e-9)),
            "qp_max_rate_excess_rad_s": float(np.max(qp_excess)),
            "uniform": stats(np.asarray(e_naive), True),
            "uniform_rate_violations": int(np.sum(np.asarray(naive_excess) > 1e-9)),
            "uniform_max_rate_excess_rad_s": float(np.max(naive_excess)),
            "speed_only": stats(np.asarray(e_speed), True),
            "speed_only_rate_violations": int(np.sum(np.asarray(speed_excess) > 1e-9)),
            "speed_only_max_rate_excess_rad_s": float(np.max(speed_excess)),
        },
    }


def row(name: str, x: dict, violations: str) -> str:
    return (f"| {name} | {x['mean']:.3f} | {x['mean_cut_steps']:.3f} | {x['median']:.3f} | "
            f"{x['p95']:.3f} | {violations} |")


def markdown(r: dict) -> str:
    s, t, c, p, cl = r["settings"], r["timing_us"], r["counts"], r["paired"], r["closed_loop"]
    n = s["steps"]
    lines = [
        f"Allocation QP: {n} steps, seed {s['seed']}, dt {s['dt_s']} s, rate limit "
        f"{s['rate_step_rad_s']:g} rad/s per step, osqp {s['osqp']}, Python {s['python']}",
        "",
        "| time (µs) | steps | median | p95 | max |",
        "|---|---:|---:|---:|---:|",
    ]
    for key, name in (("allocate_all_steps", "allocate(), all steps"),
                      ("allocate_osqp_steps", "allocate(), steps that called OSQP"),
                      ("osqp_update_solve", "OSQP update + warm start + solve")):
        x = t[key]
        if x["n"]:
            lines.append(f"| {name} | {x['n']} | {x['median']:.1f} | {x['p95']:.1f} | "
                         f"{x['max']:.1f} |")
    lines += [
        "",
        f"Steps: {c['passthrough']} passed through (within limits, no OSQP), {c['osqp']} solved "
        f"by OSQP, {c['fallback']} fallbacks (OSQP said: "
        + ", ".join(f"{k} {v}" for k, v in c["fallback_osqp_status"].items())
        + f"); {c['saturated']} saturated; "
        f"{c['beyond_limit_commands']} from over-limit phases.",
        "",
        f"| tracking error ‖W(v − v_cmd)‖ (rad/s) | mean | mean, the {c['saturated']} cut steps "
        "| median | p95 | rate-limit violations |",
        "|---|---:|---:|---:|---:|---:|",
        row("QP", p["qp"],
            f"{cl['qp_rate_violations']} (max {cl['qp_max_rate_excess_rad_s']:.2f})"),
        row("uniform scaling, paired (QP's ω_prev)", p["uniform"],
            str(n - p["uniform_feasible_steps"])),
        row("uniform scaling, closed loop", cl["uniform"],
            f"{cl['uniform_rate_violations']} (max {cl['uniform_max_rate_excess_rad_s']:.2f})"),
        row("speed-only scaling (current plant), closed loop", cl["speed_only"],
            f"{cl['speed_only_rate_violations']} "
            f"(max {cl['speed_only_max_rate_excess_rad_s']:.2f})"),
        "",
        f"Paired: QP better or equal on {100 * p['qp_better_or_equal']:.1f} % of steps, strictly "
        f"better on {100 * p['qp_strictly_better']:.1f} %; on the "
        f"{p['uniform_feasible_steps']} steps where uniform scaling meets both limits, better or "
        f"equal on {100 * p['qp_better_or_equal_when_uniform_feasible']:.1f} % (worst excess "
        f"{p['qp_worst_excess_when_uniform_feasible']:.2e} rad/s).",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dt", type=float, default=CONTROL_PERIOD_S, help="control period (s)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)
    result = run(args.steps, args.seed, args.dt)
    print(markdown(result))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
