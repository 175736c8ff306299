"""Shared pieces of the MPC's NLPs: ipopt settings, the answer check, the solver call."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["SolverWrapper", "FEASIBILITY_TOL", "ACCEPTED_RETURN_STATUSES", "call_solver",
           "check_nlp_answer", "ipopt_settings"]


#: Largest constraint violation accepted in a solution, in the NLP's scaled units: tolerance
#: units for the dynamics and the curvature bounds (1e-6 of 2 mm is 2 nm), fractions of
#: ``margin * max_wheel_speed`` for the wheel speeds. Recomputed from the returned point, not
#: taken from the solver.
FEASIBILITY_TOL = 1e-6


#: ipopt return statuses whose answer may be used (after the checks).
ACCEPTED_RETURN_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})


#: ipopt's (scaled) convergence tolerance; the objective is in tolerance units squared, so this
#: is far below anything that moves the robot measurably. With ``mu_strategy adaptive`` it gave
#: the fewest iterations, cold and warm, of the settings tried (benchmarks/motion_nlp.py).
_IPOPT_TOL = 1e-6


#: ``solver_wrapper(solver, args) -> result``: how a solve is run. ``args`` are the keyword
#: arguments of the ``casadi.nlpsol`` Function (x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0), the
#: result its output dict (x, f, g, lam_x, lam_g, lam_p). Replace it to inject failures.
SolverWrapper = Callable[[ca.Function, dict[str, Any]], dict[str, Any]]


def ipopt_settings(max_iter: int, max_cpu_s: float, feasibility_tol: float) -> dict[str, Any]:
    """The ``casadi.nlpsol`` options of this package's ipopt NLPs: silent, warm-started from the
    given point, ``mu_strategy adaptive``, ``tol`` :data:`_IPOPT_TOL`, the constraint violation
    below a tenth of ``feasibility_tol`` (the answer checks accept up to it)."""
    return {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.warm_start_init_point": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.max_cpu_time": max_cpu_s,
        "ipopt.tol": _IPOPT_TOL,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.constr_viol_tol": 0.1 * feasibility_tol,
        "ipopt.acceptable_constr_viol_tol": feasibility_tol,
    }


def check_nlp_answer(sol: Any, stats: dict[str, Any], nx: int, g_fun: ca.Function,
                     p: np.ndarray, x_bounds: tuple[np.ndarray, np.ndarray],
                     g_bounds: tuple[np.ndarray, np.ndarray], tol: float) -> str | None:
    """Why an ipopt answer cannot be used, or ``None`` when it can: an accepted return status,
    a finite x of the right size, a finite objective and multipliers, and every bound and
    constraint within ``tol``, recomputed from x (``g_fun(x, p)``), not taken from the solver."""
    status = stats.get("return_status")
    if status not in ACCEPTED_RETURN_STATUSES:
        return f"ipopt status {status}"
    try:
        x = np.asarray(sol["x"], dtype=float).ravel()
        f = float(np.asarray(sol["f"], dtype=float).ravel()[0])
    except (KeyError, TypeError, ValueError, IndexError):
        return "malformed solver output"
    if x.shape != (nx,) or not (np.all(np.isfinite(x)) and math.isfinite(f)):
        return "non-finite or misshapen solution"
    for name in ("lam_x", "lam_g"):
        lam = np.asarray(sol.get(name, np.zeros(1)), dtype=float)
        if not np.all(np.isfinite(lam)):
            return f"non-finite {name}"
    g = np.asarray(g_fun(x, p), dtype=float).ravel()
    if not np.all(np.isfinite(g)):
        return "non-finite constraints"
    (lbx, ubx), (lbg, ubg) = x_bounds, g_bounds
    violation = max(float(np.max(np.maximum(lbx - x, x - ubx))),
                    float(np.max(np.maximum(lbg - g, g - ubg))))
    if violation > tol:
        return f"constraint violation {violation:.3g} > {tol:g}"
    return None


def call_solver(solver: ca.Function, args: dict[str, Any]) -> dict[str, Any]:
    """The default :data:`SolverWrapper`: ``solver(**args)``."""
    return solver(**args)
