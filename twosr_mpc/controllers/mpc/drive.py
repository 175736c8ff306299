"""Minimum-time rigid driving: a free-end-time, shrinking-horizon NLP to the target pose.

With both segments solid the robot is an omnidirectional vehicle: ``v = [u0, v0, r0]`` (the
body's forward, lateral and angular speed) moves the pose ``p = (x, y, phi)`` by the rigid
columns of J, and the curvatures stay where they are. The task ends as soon as the pose is
within its tolerances, so the right drive is the fastest one into a ball around the target, not
a tracking law that brakes for the target itself. This NLP is that minimum-time problem over the
whole remaining drive (its horizon is the drive's end time T, a decision variable, and shrinks as
the drive proceeds)::

    min   T  +  input_weight sum_k h_k |V v_k / w_max|^2
    s.t.  p_{k+1} = RK4(p_k, v_k, h_k)                     (symbolic rigid J, k = 0..N-1)
          |V(kappa) v_k| <= margin w_max                 (every wheel)
          |V v_k - V v_{k-1}| <= a_max h_k               (v_{-1}: the wheels' speeds now)
          |r_xy(p_N)| <= rho,  |r_phi(p_N)| <= rho       (r = W (p_N - p_goal))
          T_min <= T <= T_max

with the first step as long as the control period, ``h_0 = hold`` (the input the robot will
actually hold until the next solve: a plan whose first step were shorter would brake later than
the robot can), the others ``h_k = (T - hold) / (N - 1)``, ``W = diag(robot.weights)`` (one over
the tolerances), the goal's heading taken on the start's branch (the robot turns the short way
round: left free, ipopt's first steps sometimes found the long way) and rho the goal radius in
those tolerance units: the end pose lies within rho of the tolerances in position and in
heading, the shape of the task's own success test. The curvatures enter V and J as parameters.
The NLP is built once per (robot, model, options) and process (CasADi SX, ipopt); each solve is
warm-started from the previous plan moved onto the new, shorter time grid.

On the plan's coarse steps the wheels may jump by ``a_max h_k``, so the planned end time is a
little optimistic (by at most a coarse step); each re-solve, on a grid that shrinks with T,
corrects it, and the plant's allocation enforces the real limit.

Every answer is checked (ipopt's status, finiteness, T within its bounds, the constraint
violation recomputed from the answer). A rejected solve returns ``None`` from
:meth:`MinTimeDrive.plan`: the caller falls back (the MPC to its tracking NLP).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.controllers.mpc.nlp import (
    SolverWrapper,
    call_solver,
    check_nlp_answer,
    ipopt_settings,
)
from twosr_mpc.errors import InputError, require_count, require_number
from twosr_mpc.model.kinematics import check_model, jacobian_sym, rk4_step
from twosr_mpc.model.modes import RIGID, RIGID_COLUMNS, as_q
from twosr_mpc.model.wheels import configuration_matrix_sym

__all__ = ["DriveOptions", "DrivePlan", "MinTimeDrive", "DRIVE_FEASIBILITY_TOL"]

#: Largest constraint violation accepted, in the NLP's scaled units (fractions of the wheel
#: limit, of a tolerance unit squared, of the acceleration budget of a reference step).
DRIVE_FEASIBILITY_TOL = 1e-6

_RIGID_COLUMNS = list(RIGID_COLUMNS)  # numpy indexes by a list, not a tuple


@dataclass(frozen=True)
class DriveOptions:
    """Settings of :class:`MinTimeDrive`.

    Attributes
    ----------
    horizon : int
        Number of steps N the drive's end time T is split into.
    speed_margin : float
        The plan keeps every wheel within ``speed_margin * max_wheel_speed_rad_s``.
    input_weight : float
        Weight (s) of the wheel-speed regularisation, which makes the minimum-time answer
        unique; small against the end time.
    min_time_s, max_time_s : float
        Bounds of T.
    max_iter : int
        ipopt iteration limit per solve.
    max_cpu_s : float
        ipopt CPU-time limit per solve (s); a solve that hits it is rejected. Only a guard
        against a hang, as ``MotionOptions.max_cpu_s`` (see there): the iteration limit bounds
        a solve.
    """

    horizon: int = 20
    speed_margin: float = 0.999
    input_weight: float = 1e-3
    min_time_s: float = 1e-3
    max_time_s: float = 60.0
    max_iter: int = 60
    max_cpu_s: float = 0.5

    def __post_init__(self) -> None:
        require_count(self.horizon, "drive option horizon", minimum=2)
        require_count(self.max_iter, "drive option max_iter", minimum=1)
        for name in ("min_time_s", "max_time_s", "max_cpu_s"):
            require_number(getattr(self, name), f"drive option {name}")
        require_number(self.input_weight, "drive option input_weight", strict=False)
        if not (math.isfinite(self.speed_margin) and 0.0 < self.speed_margin <= 1.0):
            raise InputError(f"drive option speed_margin must be in (0, 1], "
                             f"got {self.speed_margin!r}")
        if self.min_time_s >= self.max_time_s:
            raise InputError("drive option min_time_s must be below max_time_s")


@dataclass(frozen=True)
class DrivePlan:
    """One answer of :meth:`MinTimeDrive.plan`.

    Attributes
    ----------
    end_time_s : float
        The planned drive's duration T from now.
    hold_s : float
        The first step's length (the control period); the others are ``(T - hold_s) / (N - 1)``.
    v_sequence : ndarray, shape (N, 5)
        The inputs, one per step; only the rigid columns (2, 3, 4) are nonzero.
    q_sequence : ndarray, shape (N + 1, 5)
        The predicted configurations (``q_sequence[0]`` the start).
    solve_time_s : float
        Wall time of the solver call.
    """

    end_time_s: float
    hold_s: float
    v_sequence: np.ndarray
    q_sequence: np.ndarray
    solve_time_s: float

    @property
    def times_s(self) -> np.ndarray:
        """The N + 1 times of the plan's grid, from 0 to ``end_time_s``."""
        return step_times(self.end_time_s, self.hold_s, self.v_sequence.shape[0])

    def v_at(self, elapsed_s: float) -> np.ndarray:
        """The planned input ``elapsed_s`` after the plan's start (zero after its end)."""
        grid = self.times_s
        if not 0.0 <= elapsed_s < grid[-1]:
            return np.zeros(5)
        k = int(np.searchsorted(grid, elapsed_s + 1e-12, side="right")) - 1
        return self.v_sequence[min(k, len(grid) - 2)].copy()


def step_times(end_time_s: float, hold_s: float, n: int) -> np.ndarray:
    """The grid of a drive plan: 0, hold_s, then n - 1 equal steps to end_time_s."""
    return np.r_[0.0, hold_s + np.linspace(0.0, end_time_s - hold_s, n)]


def _pose_rate(pdot: ca.Function, kappa: Any, v: Any, pose: Any) -> Any:
    """The pose's rate with the curvatures and the input held (for :func:`rk4_step`)."""
    return pdot(pose, kappa, v)


class _DriveNlp:
    """The minimum-time NLP of one robot and model."""

    def __init__(self, robot: Robot, model: str, opt: DriveOptions, dt_s: float) -> None:
        n = opt.horizon
        self.n = n
        w = np.asarray(robot.weights, dtype=float)[:3]
        self.w = w
        w_max = robot.motors.max_wheel_speed_rad_s
        a_max = robot.motors.max_wheel_accel_rad_s2
        rigid = [float(RIGID[0]), float(RIGID[1])]

        q = ca.SX.sym("q", 5)
        v = ca.SX.sym("v", 3)
        jac = jacobian_sym(q, rigid, robot, model)[:3, _RIGID_COLUMNS]
        vmat = configuration_matrix_sym(q, rigid, robot.geometry)[:, _RIGID_COLUMNS]
        kappa = ca.SX.sym("kappa", 2)
        pose = ca.SX.sym("pose", 3)
        full = ca.vertcat(pose, kappa)
        pdot = ca.Function("pdot", [pose, kappa, v], [ca.cse(ca.substitute(
            ca.mtimes(jac, v), q, full))])
        wheels = ca.Function("wheels", [kappa], [ca.substitute(vmat, q, ca.vertcat(
            ca.SX.zeros(3), kappa))])
        # column scales: the speed of each column that drives the fastest wheel at its limit
        v_zero = np.abs(np.asarray(wheels(np.zeros(2)), dtype=float))
        self.v_scale = w_max / np.max(v_zero, axis=0)

        # p = q0 (5), goal pose (3), rho, omega_prev (4), hold (the first step's length)
        p = ca.SX.sym("p", 14)
        q0, goal, rho, omega_prev, hold = p[:5], p[5:8], p[8], p[9:13], p[13]
        p0, k0 = q0[:3], q0[3:]
        vm = wheels(k0)
        big_t = ca.SX.sym("T")
        self.h_ref = dt_s  # the scale of the rate rows: one control period
        xs, gs = [big_t], []
        pk, omega_before = p0, omega_prev
        reg = ca.SX(0.0)
        wheel_bound = opt.speed_margin * w_max
        for k in range(n):
            h = hold if k == 0 else (big_t - hold) / (n - 1)
            uk = ca.SX.sym(f"u{k}", 3)
            dk = ca.SX.sym(f"d{k + 1}", 3)
            vk = uk * self.v_scale
            p_rk4 = rk4_step(functools.partial(_pose_rate, pdot, k0, vk), pk, h)
            p_next = p0 + dk / w
            omega = ca.mtimes(vm, vk)
            step = omega - omega_before
            gs += [omega / wheel_bound,
                   dk - w * (p_rk4 - p0),
                   (step / a_max - h) / self.h_ref, (-step / a_max - h) / self.h_ref]
            reg += h * ca.sumsqr(omega / w_max)
            xs += [uk, dk]
            pk, omega_before = p_next, omega
        err = w * (pk - goal)  # goal[2] on the start's branch: the short way round
        gs += [ca.sumsqr(err[:2]) - rho**2, err[2]**2 - rho**2]
        x = ca.vertcat(*xs)
        g = ca.vertcat(*gs)
        f = big_t + opt.input_weight * reg
        self.nx, self.ng = int(x.numel()), int(g.numel())
        self.g_fun = ca.Function("drive_constraints", [x, p], [g])
        self.solver = ca.nlpsol(f"min_time_drive_{model}", "ipopt",
                                {"x": x, "p": p, "f": f, "g": g},
                                ipopt_settings(opt.max_iter, opt.max_cpu_s,
                                               DRIVE_FEASIBILITY_TOL))
        inf = np.inf
        block_lo = np.r_[-np.ones(4), np.zeros(3), -inf * np.ones(8)]
        block_hi = np.r_[np.ones(4), np.zeros(3), np.zeros(8)]
        self.lbg = np.r_[np.tile(block_lo, n), -inf, -inf]
        self.ubg = np.r_[np.tile(block_hi, n), 0.0, 0.0]
        # without the wheels' speeds now the first step's rate rows are free
        self.ubg_free = self.ubg.copy()
        self.ubg_free[7:15] = inf
        self.lbx = np.r_[opt.min_time_s, -inf * np.ones(6 * n)]
        self.ubx = np.r_[opt.max_time_s, inf * np.ones(6 * n)]

    def to_x(self, big_t: float, v_seq: np.ndarray, p_seq: np.ndarray,
             p0: np.ndarray) -> np.ndarray:
        u = v_seq[:, _RIGID_COLUMNS] / self.v_scale
        d = self.w * (p_seq[1:] - p0)
        return np.r_[big_t, np.hstack([u, d]).ravel()]

    def from_x(self, x: np.ndarray, q0: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float).ravel()
        blocks = x[1:].reshape(self.n, 6)
        v_seq = np.zeros((self.n, 5))
        v_seq[:, _RIGID_COLUMNS] = blocks[:, :3] * self.v_scale
        q_seq = np.tile(q0, (self.n + 1, 1))
        q_seq[1:, :3] = q0[:3] + blocks[:, 3:] / self.w
        return float(x[0]), v_seq, q_seq


@functools.lru_cache(maxsize=16)
def _shared_nlp(robot: Robot, model: str, options: DriveOptions, dt_s: float) -> _DriveNlp:
    """One NLP per (robot, model, options) and process; it holds no state of a task."""
    return _DriveNlp(robot, model, options, dt_s)


class MinTimeDrive:
    """Minimum-time rigid driving into a ball around a target pose (see the module docstring).

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
    options : DriveOptions, optional
    solver_wrapper : SolverWrapper, optional
        How a solve is run (tests replace it to inject failures).
    dt_s : float, optional
        The control period (s), received from the plant: the first step of every plan lasts
        this long.

    Attributes
    ----------
    last_stats : dict
        Of the last :meth:`plan`: ipopt's statistics, ``"rejected"`` (why the answer was not
        used, or ``None``) and ``"warm"``.
    """

    def __init__(self, robot: Robot, model: str = "exact", options: DriveOptions | None = None,
                 solver_wrapper: SolverWrapper | None = None,
                 dt_s: float = CONTROL_PERIOD_S) -> None:
        check_model(model)
        self.robot = robot
        self.model = model
        self.options = options or DriveOptions()
        self.dt_s = require_number(dt_s, "control period dt_s")
        self.solver_wrapper: SolverWrapper = solver_wrapper or call_solver
        self._nlp: _DriveNlp | None = None
        self._last: tuple[float, DrivePlan] | None = None
        self._lam: tuple[np.ndarray, np.ndarray] | None = None
        self.last_stats: dict[str, Any] = {}

    def reset(self) -> None:
        """Forget the previous plan (the built NLP is kept)."""
        self._last = None
        self._lam = None
        self.last_stats = {}

    def prepare(self) -> None:
        """Build the NLP now rather than at the first :meth:`plan`."""
        self._get_nlp()

    def _get_nlp(self) -> _DriveNlp:
        if self._nlp is None:
            self._nlp = _shared_nlp(self.robot, self.model, self.options, self.dt_s)
        return self._nlp

    def plan(self, t_s: float, q: np.ndarray, goal: np.ndarray, goal_radius: float,
             omega_prev: np.ndarray | None = None,
             hold_s: float | None = None) -> DrivePlan | None:
        """The fastest drive from q into the ball of ``goal_radius`` around goal's pose.

        Parameters
        ----------
        t_s : float
            The time now (s); the previous plan is moved on by the time since it was made.
        q : array_like, shape (5,)
            The configuration now (its curvatures are held).
        goal : array_like, shape (5,)
            The target; only its pose ``goal[:3]`` counts.
        goal_radius : float
            The ball's radius rho in the weighted (tolerance) units of ``robot.weights``; > 0.
        omega_prev : array_like, shape (4,), optional
            The wheels' speeds now (the first step's change from them is limited).
        hold_s : float, optional
            How long the first input will be held (s); by default the control period
            ``dt_s`` the drive was made with.

        Returns
        -------
        DrivePlan or None
            ``None`` when the solver failed or its answer did not check.
        """
        q0 = as_q(q, what="q")
        target = as_q(goal, what="goal")
        rho = require_number(goal_radius, "goal_radius")
        hold = require_number(self.dt_s if hold_s is None else hold_s, "hold_s")
        nlp = self._get_nlp()
        lbx = nlp.lbx.copy()
        lbx[0] = max(lbx[0], hold * (1.0 + 1e-6))
        if lbx[0] >= nlp.ubx[0]:
            raise InputError(f"hold_s {hold} leaves no time for the drive")
        ubg = nlp.ubg
        if omega_prev is None:
            prev, ubg = np.zeros(4), nlp.ubg_free
        else:
            prev = np.asarray(omega_prev, dtype=float)
            if prev.shape != (4,) or not np.all(np.isfinite(prev)):
                raise InputError("omega_prev must be 4 finite wheel speeds")
        goal_pose = target[:3].copy()
        goal_pose[2] = q0[2] + math.remainder(goal_pose[2] - q0[2], 2.0 * math.pi)
        p = np.r_[q0, goal_pose, rho, prev, hold]
        x0 = self._initial_guess(nlp, t_s, q0, target, hold)
        args = {"x0": np.clip(x0, lbx, nlp.ubx), "p": p, "lbx": lbx, "ubx": nlp.ubx,
                "lbg": nlp.lbg, "ubg": ubg}
        if self._last is not None and self._lam is not None:  # the grid moves with T: the
            args["lam_x0"], args["lam_g0"] = self._lam       # multipliers are kept per index
        stats: dict[str, Any] = {}
        t0 = time.perf_counter()
        try:
            sol = self.solver_wrapper(nlp.solver, args)
            stats = dict(nlp.solver.stats())
            rejected = check_nlp_answer(sol, stats, nlp.nx, nlp.g_fun, p, (lbx, nlp.ubx),
                                        (nlp.lbg, ubg), DRIVE_FEASIBILITY_TOL)
            end_s = float(np.asarray(sol["x"], dtype=float).ravel()[0]) if rejected is None else 0.0
            if rejected is None and not lbx[0] <= end_s:  # the grid needs T >= hold exactly
                rejected = f"end time {end_s!r} below the held first step"
        except Exception as exc:  # any solver failure is reported, by design
            sol, rejected = None, f"solver raised {type(exc).__name__}: {exc}"
        solve_time = time.perf_counter() - t0
        self.last_stats = {**stats, "rejected": rejected, "warm": self._last is not None}
        if rejected is not None or sol is None:
            self._last, self._lam = None, None
            return None
        self._lam = (np.asarray(sol["lam_x"], dtype=float).ravel(),
                     np.asarray(sol["lam_g"], dtype=float).ravel())
        big_t, v_seq, q_seq = nlp.from_x(np.asarray(sol["x"]), q0)
        plan = DrivePlan(big_t, hold, v_seq, q_seq, solve_time)
        self._last = (float(t_s), plan)
        return plan

    def _initial_guess(self, nlp: _DriveNlp, t_s: float, q0: np.ndarray,
                       target: np.ndarray, hold: float) -> np.ndarray:
        """The previous plan moved onto the new grid, else a straight constant-speed drive."""
        n = nlp.n
        if self._last is not None and t_s >= self._last[0]:
            t_prev, prev = self._last
            elapsed = t_s - t_prev
            big_t = max(prev.end_time_s - elapsed, hold * 1.01)
            grid = elapsed + step_times(big_t, hold, n)
            old = prev.times_s
            p_seq = np.column_stack([np.interp(grid, old, prev.q_sequence[:, j])
                                     for j in range(3)])
            p_seq += q0[:3] - p_seq[0]  # from where the robot is
            idx = np.clip(np.searchsorted(old, grid[:-1] + 1e-12, side="right") - 1, 0, n - 1)
            return nlp.to_x(big_t, prev.v_sequence[idx], p_seq, q0[:3])
        # cold: the straight line at the pace of the wheel limit (a feasible-ish guess)
        e = target[:3] - q0[:3]
        e[2] = math.remainder(e[2], 2.0 * math.pi)
        geo = self.robot.geometry
        speed = 0.7 * self.robot.motors.max_wheel_speed_rad_s * geo.wheel_radius_m
        reach = geo.middle_link_m / 2 + geo.segment_length_m + geo.h1_m
        big_t = max(math.hypot(e[0], e[1]) / speed, abs(e[2]) * reach / speed, 0.05)
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        p_seq = q0[:3] + s * e
        c, sn = math.cos(q0[2] + e[2] / 2), math.sin(q0[2] + e[2] / 2)
        world = e / big_t
        v_seq = np.zeros((n, 5))
        v_seq[:, 2] = c * world[0] + sn * world[1]
        v_seq[:, 3] = -sn * world[0] + c * world[1]
        v_seq[:, 4] = world[2]
        return nlp.to_x(big_t, v_seq, p_seq, q0[:3])
