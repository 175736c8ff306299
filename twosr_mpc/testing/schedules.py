"""Brute-force enumeration of heater schedules, the mode layer's oracle, and random schedule
problems to test it on."""

from __future__ import annotations

import itertools
import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from twosr_mpc.controllers.mpc.schedule import (
    Schedule,
    ScheduleProblem,
    _layout,
    _problem_data,
    _to_schedule,
    check_cycles,
)

__all__ = ["enumerate_modes", "mode_sequences", "random_problem"]


def mode_sequences(max_cycles: int = 1) -> list[dict[str, int]]:
    """Every assignment of the binaries that is a distinct mode sequence: how many cycles each
    segment runs (n0, n1), whether the two first cycles bend jointly (u) or after a single bend
    of one (h0, h1), the order of every other pair of cycles run and the side of every cycle run
    that the driving is on (the binaries of cycles not run, and the order of a joint pair, fixed
    at 0)."""
    k = check_cycles(max_cycles)
    out = []
    for n0, n1 in itertools.product(range(k + 1), repeat=2):
        for together in ("", "u", "h0", "h1") if n0 and n1 else ("",):
            pairs = [(a, b) for a in range(n0) for b in range(n1)
                     if not (together and a == b == 0)]
            runs = [(j, c) for j, n in ((0, n0), (1, n1)) for c in range(n)]
            for ys in itertools.product((0, 1), repeat=len(pairs)):
                for zs in itertools.product((0, 1), repeat=len(runs)):
                    fixed = {f"c{j}_{c}": int(c < (n0, n1)[j]) for j in (0, 1)
                             for c in range(k)}
                    fixed.update({f"y{a}_{b}": 0 for a in range(k) for b in range(k)})
                    fixed.update({f"z{j}_{c}": 0 for j in (0, 1) for c in range(k)})
                    fixed.update({f"y{a}_{b}": v for (a, b), v in zip(pairs, ys, strict=True)})
                    fixed.update({f"z{j}_{c}": v for (j, c), v in zip(runs, zs, strict=True)})
                    fixed.update({flag: int(flag == together) for flag in ("u", "h0", "h1")})
                    out.append(fixed)
    return out


def enumerate_modes(problem: ScheduleProblem, max_cycles: int = 1) -> Schedule | None:
    """Solve by enumerating every mode sequence (:func:`mode_sequences`), each an LP (scipy's
    HiGHS) with the binaries fixed.

    An independent reference for :class:`ScheduleSolver` (it shares only the row builder).
    """
    t0 = time.perf_counter()
    lay = _layout(max_cycles)
    d = _problem_data(problem, max_cycles)
    amat, lo, hi, lbx, ubx, cost, offset = d.amat, d.lo, d.hi, d.lbx, d.ubx, d.cost, d.offset
    a_ub = sp.vstack([amat, -amat]).tocsr()
    b_ub = np.concatenate([hi, -lo])
    finite = np.isfinite(b_ub)
    a_ub, b_ub = a_ub[finite], b_ub[finite]
    best: tuple[float, np.ndarray] | None = None
    for fixed in mode_sequences(max_cycles):
        lb, ub = lbx.copy(), ubx.copy()
        ok = True
        for name, v in fixed.items():
            i = lay.ix[name]
            if v < lb[i] - 1e-12 or v > ub[i] + 1e-12:
                ok = False
                break
            lb[i] = ub[i] = v
        if not ok:
            continue
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=list(zip(lb, ub, strict=True)),
                      method="highs")
        if res.status == 0:
            value = float(res.fun + offset)
            if best is None or value < best[0] - 1e-9:
                best = (value, res.x)
    if best is None:
        return None
    return _to_schedule(best[1], problem, max_cycles, best[0], "enumerated",
                        time.perf_counter() - t0)


def random_problem(rng: np.random.Generator) -> ScheduleProblem:
    """A random problem of every kind (delays, heaters on or off, work, weights), for tests and
    benchmarks of the mode layer."""
    pre, melt, solidify = (rng.uniform(lo, hi, 2) for lo, hi in ((0, 50), (50, 110), (60, 100)))
    rigid_in, heater = rng.choice([0.0, 30.0], 2), rng.integers(0, 2, 2)
    bend = rng.choice([0.0, 1.5, 3.0], 2)
    joint = float(rng.choice([1.0, 4.0])) if bend.all() and rng.random() < 0.5 else None
    hybrid = tuple((float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 3.0)))
                   if bend.all() and joint is None and rng.random() < 0.5 else None
                   for _ in (0, 1))

    def pair(a: np.ndarray) -> tuple[float, float]:
        return float(a[0]), float(a[1])

    latch = rng.random(2) < 0.3
    return ScheduleProblem(
        heat_latched=(bool(latch[0] and heater[0]), bool(latch[1] and heater[1])),
        cool_latched=(bool(latch[0] and not heater[0]), bool(latch[1] and not heater[1])),
        pre=pair(pre), melt=pair(melt), solidify=pair(solidify),
        rigid_in=pair(rigid_in), heater_now=(int(heater[0]), int(heater[1])), bend_s=pair(bend),
        drive_s=float(rng.choice([0.0, 2.0, 45.0])),
        energy_weight_s_per_j=float(rng.choice([0.0, 0.01, 0.1])),
        switch_cost_s=float(rng.choice([0.0, 2.0, 30.0])), joint_s=joint,
        hybrid=hybrid)  # type: ignore[arg-type]
