"""The continuous-motion layer of the two-layer MPC: a multiple-shooting NLP within one mode.

The upper (mixed-integer) layer fixes the stiffness schedule; this layer decides the input ``v``
inside one stiffness mode ``sigma``, using only some columns of ``v`` (the rigid driving inputs
``(2, 3, 4)`` in mode ``(0, 0)``; both LU speeds ``(0, 1)`` or a single LU ``(0,)`` / ``(1,)`` in
a soft mode), to bring the configuration towards a goal.

The NLP of one ``(sigma, columns)`` pair, with N steps of length h (``MotionOptions``)::

    min   sum_{k=1..N} c(r(q_k, q_goal))  +  input_weight sum_{k=0..N-1} |V(q_k) v_k / w_max|^2
    s.t.  q_{k+1} = RK4(q_k, sigma, v_k, h)                        (symbolic J, k = 0..N-1)
          -margin w_max <= V(q_k, sigma) v_k <= margin w_max      (every wheel that v can drive)
          |kappa_j,k| <= curvature_limit(sigma)                   (k = 1..N)

with ``r = W (q - q_goal)``, W = diag(robot.weights) (one over the tolerances), its heading entry
replaced by the smooth wrap ``W_phi 2 sin((phi - phi_goal) / 2)``, and w_max the wheels' speed
limit. The stage cost c is ``|r|^2`` ("squared"), ``sqrt(|r|^2 + s^2)`` ("norm") or, with
``d = sqrt(|r|^2 + s^2)`` and the goal radius rho (a parameter of each solve), the smooth hinge
``(d - rho + sqrt((d - rho)^2 + s^2)) / 2`` ("reach": about ``max(0, d - rho)``). The input
term is in wheel speeds as fractions of the limit, so it is dimensionless whatever the column.
The columns not chosen are not decision variables: their entries of v are exactly 0. The NLP is
built once per planner and ``(sigma, columns)`` (CasADi SX, ipopt), with the start, the goal
and the goal radius as parameters; each solve is warm-started from the previous plan shifted by
``MotionOptions.shift_s`` (primal values, and the multipliers when the previous plan was solved).

The decision variables are scaled: ``u_k = v_k / v_scale`` (v_scale per column: the speed that
drives the fastest wheel at its limit at kappa = 0) and ``d_k = W (q_k - q_0)``, the states'
offsets from the start in tolerance units; the dynamics are imposed in those units too.

Every solve is checked (ipopt's return status, finiteness, the constraint violation recomputed
from the answer against :data:`FEASIBILITY_TOL`). A rejected or failed solve never raises: the
previous plan shifted by one step is used (``"shifted"``, while it lasts), otherwise a
weighted-pseudo-inverse proportional step scaled to the wheel limits (``"fallback"``, the greedy
planner's candidate restricted to the columns).

A start whose curvature already lies beyond the mode's limit (reached in another mode) is not made
infeasible: that curvature may stay where it is or move back towards the limit, never further out.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import error_vector
from twosr_mpc.controllers.mpc.nlp import (
    FEASIBILITY_TOL,
    SolverWrapper,
    call_solver,
    check_nlp_answer,
    ipopt_settings,
)
from twosr_mpc.errors import InputError, require_count, require_number
from twosr_mpc.model.kinematics import check_model, get_kinematics, jacobian_sym, rk4_step
from twosr_mpc.model.modes import RIGID, as_q, as_sigma, curvature_limit, input_columns
from twosr_mpc.model.wheels import configuration_matrix_sym, wheel_functions, wheel_limit_factor

__all__ = ["MotionOptions", "MotionPlan", "MotionPlanner", "STATUSES", "HESSIANS"]

#: ``MotionPlan.status`` values.
STATUSES = ("solved", "shifted", "fallback")

#: Hessian choices of :class:`MotionOptions`: ipopt's exact Lagrangian Hessian (CasADi AD),
#: ipopt's L-BFGS approximation, or the Gauss-Newton matrix 2 J_r^T J_r of the residuals
#: (constraint curvature dropped).
#: Stage costs of the NLP: the squared weighted error; the weighted error's norm (smoothed by
#: _NORM_SMOOTHING tolerance units), whose optimum is a straight approach at full speed; or
#: "reach", the (smoothly hinged) distance from the ball of radius ``goal_radius`` around the
#: goal, whose optimum enters that ball as early as the limits allow, without slowing down for
#: the goal itself.
STAGE_COSTS = ("squared", "norm", "reach")
_NORM_SMOOTHING = 0.05
HESSIANS = ("exact", "limited-memory", "gauss-newton")




@dataclass(frozen=True)
class MotionOptions:
    """Settings of :class:`MotionPlanner`.

    Attributes
    ----------
    horizon : int
        Number of NLP steps N.
    step_s : float or None
        Length of one NLP step (s): one RK4 step of the symbolic model. ``None``: the control
        period the planner receives (:class:`MotionPlanner`'s ``dt_s``).
    speed_margin : float
        The NLP keeps every wheel within ``speed_margin * max_wheel_speed_rad_s``.
    input_weight : float
        Weight of the input regularisation, ``sum |V v / max_wheel_speed|^2`` (dimensionless);
        the tracking term is in tolerance units squared, so 1e-3 is negligible against it down
        to a small fraction of a tolerance, and only makes the Hessian definite in v.
    max_iter : int
        ipopt iteration limit per solve.
    max_cpu_s : float
        ipopt CPU-time limit per solve (s); a solve that hits it is rejected. A guard against a
        solve that hangs, ten times the 50 ms budget of a control step, not a tuning knob: the
        iteration limit is what bounds a solve, and it does not depend on the machine's load,
        so results are reproducible (a tighter CPU limit makes them vary with the load).
    shift_s : float or None
        Time between successive :meth:`MotionPlanner.plan` calls (the control period), by which
        the previous plan is shifted for the warm start and for a ``"shifted"`` plan. ``None``
        means one NLP step (``step_s``), the usual receding-horizon shift; in a loop that
        re-plans faster than ``step_s`` set it to the loop's period.
    fallback_gain_per_s : float
        Gain lambda (1/s) of the proportional fall-back ``v = (W J)^+ W lambda e``.
    stage_cost : {"squared", "norm"}
        The tracking term per step: the squared weighted error (default), or its (smoothed)
        norm, which drives straight at the goal at full speed so that every coordinate enters
        its tolerance at about the same time, or ``"reach"``: the distance from a ball of
        radius ``goal_radius`` (given to :meth:`MotionPlanner.plan`) around the goal, which
        also enters the ball at full speed instead of braking for the goal (the MPC uses it:
        it minimises time, and the task ends on entering the tolerances).
    accel_limit : bool
        Also limit each wheel's speed change per step to ``max_wheel_accel_rad_s2 * step_s``
        (as the plant's allocation does), from ``omega_prev`` given to :meth:`MotionPlanner.plan`
        for the first step; a plan the motors can follow is not cut by the allocation.
    hessian : {"exact", "limited-memory", "gauss-newton"}
        Hessian used by ipopt (:data:`HESSIANS`).
    ipopt_options : dict or tuple of (name, value) pairs
        Further ipopt options (names without the ``ipopt.`` prefix), applied last; stored as a
        sorted tuple of pairs so that the options stay hashable.
    """

    horizon: int = 15
    step_s: float | None = 0.1
    speed_margin: float = 0.95
    input_weight: float = 1e-3
    max_iter: int = 50
    max_cpu_s: float = 0.5
    shift_s: float | None = None
    fallback_gain_per_s: float = 2.0
    hessian: str = "exact"
    stage_cost: str = "squared"
    accel_limit: bool = False
    ipopt_options: tuple[tuple[str, Any], ...] | dict[str, Any] = ()

    def __post_init__(self) -> None:
        require_count(self.horizon, "motion option horizon", minimum=1)
        require_count(self.max_iter, "motion option max_iter", minimum=1)
        for name in ("max_cpu_s", "fallback_gain_per_s"):
            _positive(name, getattr(self, name))
        if self.step_s is not None:
            _positive("step_s", self.step_s)
        if self.shift_s is not None:
            _positive("shift_s", self.shift_s)
        if not (_is_real(self.speed_margin) and 0.0 < self.speed_margin <= 1.0):
            raise InputError(f"motion option speed_margin must be in (0, 1], "
                             f"got {self.speed_margin!r}")
        if not (_is_real(self.input_weight) and self.input_weight >= 0.0):
            raise InputError(f"motion option input_weight must be a finite number >= 0, "
                             f"got {self.input_weight!r}")
        try:
            pairs = tuple(sorted(dict(self.ipopt_options).items()))
        except (TypeError, ValueError):
            raise InputError("motion option ipopt_options must be a dict or (name, value) "
                             "pairs") from None
        object.__setattr__(self, "ipopt_options", pairs)
        if self.stage_cost not in STAGE_COSTS:
            raise InputError(f"motion option stage_cost must be one of {', '.join(STAGE_COSTS)}, "
                             f"got {self.stage_cost!r}")
        if self.hessian not in HESSIANS:
            raise InputError(f"motion option hessian must be one of {', '.join(HESSIANS)}, "
                             f"got {self.hessian!r}")

    @property
    def step(self) -> float:
        """The NLP's step (s), once a planner has set ``step_s`` (``None`` is its period)."""
        if self.step_s is None:
            raise InputError("motion option step_s is None: the planner sets it to its period")
        return float(self.step_s)

    @property
    def shift(self) -> float:
        """The shift of the previous plan between two calls (s): ``shift_s`` or ``step_s``."""
        return self.step if self.shift_s is None else float(self.shift_s)


def _is_real(value: object) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _positive(name: str, value: object) -> None:
    if not (_is_real(value) and value > 0):  # type: ignore[operator]
        raise InputError(f"motion option {name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class MotionPlan:
    """One answer of :meth:`MotionPlanner.plan`. The arrays are read-only.

    Attributes
    ----------
    v : ndarray, shape (5,)
        The first input to apply, ``[v1, v2, u0, v0, r0]``; exactly 0 outside the columns.
    v_sequence : ndarray, shape (N, 5)
        The planned inputs, one per NLP step (``v_sequence[0]`` is ``v``).
    q_sequence : ndarray, shape (N + 1, 5)
        The predicted configurations, ``q_sequence[0]`` the start.
    status : str
        ``"solved"`` (the NLP's answer, checked), ``"shifted"`` (the solve failed or was
        rejected: the previous plan shifted by one step, re-predicted from the start and limited
        to the wheels and curvatures) or ``"fallback"`` (no usable previous plan: a rollout of
        the proportional step ``(W J)^+ W lambda e`` scaled to the wheel limits).
    solve_time_s : float
        Wall time of the solver call (s), failed or not.
    cost : float
        The NLP's objective at this plan.
    """

    v: np.ndarray
    v_sequence: np.ndarray
    q_sequence: np.ndarray
    status: str
    solve_time_s: float
    cost: float


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


Key = tuple[tuple[int, int], tuple[int, ...]]


class _Nlp:
    """The NLP of one (sigma, columns): solver, layout, bounds and helper Functions."""

    def __init__(self, robot: Robot, model: str, sigma: tuple[int, int],
                 columns: tuple[int, ...], opt: MotionOptions) -> None:
        n, nc, h = opt.horizon, len(columns), opt.step
        self.sigma, self.columns, self.horizon, self.nc = sigma, columns, n, nc
        w = np.asarray(robot.weights, dtype=float)
        self.w = w
        w_max = robot.motors.max_wheel_speed_rad_s
        sig = [float(sigma[0]), float(sigma[1])]

        q = ca.SX.sym("q", 5)
        v = ca.SX.sym("v", nc)
        jac = jacobian_sym(q, sig, robot, model)[:, list(columns)]
        qdot = ca.Function("qdot", [q, v], [ca.cse(ca.mtimes(jac, v))])
        rk4 = ca.Function("rk4", [q, v], [ca.cse(rk4_step(lambda x: qdot(x, v), q, h))])

        vmat = configuration_matrix_sym(q, sig, robot)[:, list(columns)]
        rows = [i for i in range(4) if not all(vmat[i, j].is_zero() for j in range(nc))]
        self.wheel_rows = tuple(rows)
        nw = len(rows)
        self.nw = nw
        wheels = ca.Function("wheels", [q], [vmat[rows, :]])
        # column scales: the speed of each column that drives the fastest wheel at its limit
        v_at_zero = np.asarray(wheel_functions(robot)(np.zeros(5), sigma))[:, list(columns)]
        self.v_scale = w_max / np.max(np.abs(v_at_zero), axis=0)

        self.accel = opt.accel_limit
        # q0, q_goal, goal radius (, omega_prev)
        p = ca.SX.sym("p", 11 + (nw if self.accel else 0))
        q0, qg, radius = p[:5], p[5:10], p[10]
        omega_before = p[11:]  # empty without the acceleration limit
        rate_bound = robot.motors.max_wheel_accel_rad_s2 * h
        xs, gs, res, norms = [], [], [], []
        qk = q0
        wheel_bound = opt.speed_margin * w_max
        root_w = math.sqrt(opt.input_weight)
        for k in range(n):
            uk = ca.SX.sym(f"u{k}", nc)
            dk = ca.SX.sym(f"d{k + 1}", 5)
            vk = uk * self.v_scale
            q_next = q0 + dk / w
            omega = ca.mtimes(wheels(qk), vk)
            gs += [omega / wheel_bound, dk - w * (rk4(qk, vk) - q0)]
            if self.accel:  # the motors' acceleration limit between consecutive steps
                gs.append((omega - omega_before) / rate_bound)
                omega_before = omega
            xs += [uk, dk]
            e = w * (q_next - qg)
            err = ca.vertcat(e[0], e[1], w[2] * 2.0 * ca.sin((q_next[2] - qg[2]) / 2.0), e[3],
                             e[4])
            if opt.stage_cost == "squared":
                res.append(err)
            else:  # the distance itself: straight, full-speed approach, all coordinates at once
                dist = ca.sqrt(ca.sumsqr(err) + _NORM_SMOOTHING**2)
                if opt.stage_cost == "reach":  # the distance from the ball around the goal
                    out = dist - radius
                    dist = 0.5 * (out + ca.sqrt(out**2 + _NORM_SMOOTHING**2))
                norms.append(dist)
            if root_w > 0.0:
                res.append(root_w * omega / w_max)
            qk = q_next
        x = ca.vertcat(*xs)
        g = ca.vertcat(*gs)
        r = ca.vertcat(*res)
        f = ca.sumsqr(r) + (ca.sum1(ca.vertcat(*norms)) if norms else 0.0)
        self.nx, self.ng = int(x.numel()), int(g.numel())
        self.f_fun = ca.Function("cost", [x, p], [f])
        self.g_fun = ca.Function("constraints", [x, p], [g])
        solver_opts = ipopt_settings(opt.max_iter, opt.max_cpu_s, FEASIBILITY_TOL)
        if opt.hessian == "limited-memory":
            solver_opts["ipopt.hessian_approximation"] = "limited-memory"
        elif opt.hessian == "gauss-newton":
            lam_f = ca.SX.sym("lam_f")
            lam_g = ca.SX.sym("lam_g", self.ng)
            jr = ca.jacobian(r, x)
            solver_opts["hess_lag"] = ca.Function(
                "gauss_newton", [x, p, lam_f, lam_g], [ca.triu(2.0 * lam_f * ca.mtimes(jr.T, jr))],
                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        for name, value in dict(opt.ipopt_options).items():
            solver_opts[f"ipopt.{name}"] = value
        self.solver = ca.nlpsol(f"motion_{model}_{sigma[0]}{sigma[1]}_"
                                + "".join(map(str, columns)), "ipopt",
                                {"x": x, "p": p, "f": f, "g": g}, solver_opts)
        block = np.r_[-np.ones(nw), np.zeros(5), -np.ones(nw if self.accel else 0)]
        self.lbg = np.tile(block, n)
        self.ubg = np.tile(np.abs(block), n)
        # without a previous wheel speed the first step's rate rows are free
        self.lbg_free, self.ubg_free = self.lbg.copy(), self.ubg.copy()
        if self.accel:
            self.lbg_free[nw + 5: 2 * nw + 5] = -np.inf
            self.ubg_free[nw + 5: 2 * nw + 5] = np.inf
        self.limit = curvature_limit(sigma, robot.geometry)

    def bounds(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx for a start q0: curvatures within the limit, or no further out than q0's."""
        lo = np.full((self.horizon, self.nc + 5), -np.inf)
        hi = np.full((self.horizon, self.nc + 5), np.inf)
        for j in (3, 4):
            k_lo = min(-self.limit, q0[j])
            k_hi = max(self.limit, q0[j])
            lo[:, self.nc + j] = self.w[j] * (k_lo - q0[j])
            hi[:, self.nc + j] = self.w[j] * (k_hi - q0[j])
        return lo.ravel(), hi.ravel()

    def to_x(self, v_seq: np.ndarray, q_seq: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """Decision vector of physical sequences (N, 5) and (N + 1, 5) for the start q0."""
        u = v_seq[:, list(self.columns)] / self.v_scale
        d = self.w * (q_seq[1:] - q0)
        return np.hstack([u, d]).ravel()

    def from_x(self, x: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical (v_seq (N, 5), q_seq (N + 1, 5)) of a decision vector."""
        blocks = np.asarray(x, dtype=float).reshape(self.horizon, self.nc + 5)
        v_seq = np.zeros((self.horizon, 5))
        v_seq[:, list(self.columns)] = blocks[:, :self.nc] * self.v_scale
        q_seq = np.vstack([q0, q0 + blocks[:, self.nc:] / self.w])
        return v_seq, q_seq


@dataclass
class _Memory:
    """What the planner keeps of its last answer for one (sigma, columns)."""

    key: Key
    plan: MotionPlan
    lam_x: np.ndarray | None  # multipliers of a solved plan
    lam_g: np.ndarray | None
    age_s: float  # time since the plan was last solved (0 for a solved plan)


def _shift_v(v_seq: np.ndarray, steps: float) -> np.ndarray:
    """Piecewise-constant inputs shifted by a (fractional) number of steps; the last is held."""
    n = v_seq.shape[0]
    idx = np.minimum(np.floor(np.arange(n) + steps + 1e-9).astype(int), n - 1)
    return v_seq[idx]


def _shift_q(q_seq: np.ndarray, steps: float) -> np.ndarray:
    """Predicted states shifted by a (fractional) number of steps, linearly interpolated."""
    grid = np.arange(q_seq.shape[0], dtype=float)
    at = np.minimum(grid + steps, grid[-1])
    return np.column_stack([np.interp(at, grid, q_seq[:, j]) for j in range(5)])


def _shift_blocks(a: np.ndarray, n: int, steps: int) -> np.ndarray:
    """A stacked per-step vector (n blocks) shifted by whole steps; the last block is held."""
    blocks = np.asarray(a, dtype=float).reshape(n, -1)
    idx = np.minimum(np.arange(n) + steps, n - 1)
    return blocks[idx].ravel()


@functools.lru_cache(maxsize=64)
def _shared_nlp(robot: Robot, model: str, sigma: tuple[int, int], columns: tuple[int, ...],
                options: MotionOptions) -> _Nlp:
    """The NLP of one (robot, model, sigma, columns, options), built once per process and
    shared by every planner (an NLP holds no state of a task: warm starts live in the planner)."""
    return _Nlp(robot, model, sigma, columns, options)


class MotionPlanner:
    """Continuous motion within one stiffness mode, by a warm-started multiple-shooting NLP.

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
        The kinematic model the NLP predicts with.
    options : MotionOptions, optional
    solver_wrapper : SolverWrapper, optional
        How a solve is run, ``solver_wrapper(solver, args) -> result`` (default
        :func:`call_solver`). Tests replace it (or the attribute of the same name) to make the
        solver raise or return garbage and exercise the fall-backs.
    dt_s : float, optional
        The control period (s), received from the plant: the NLP's step when
        ``options.step_s`` is ``None``.

    Attributes
    ----------
    build_count : int
        How many NLPs this planner has set up (each ``(sigma, columns)`` once; the NLPs
        themselves are built once per process and shared between planners).
    last_stats : dict
        Of the last :meth:`plan`: ipopt's statistics (``return_status``, ``iter_count``, ...)
        when the solver returned, plus ``"status"`` (the plan's), ``"rejected"`` (why a solve
        was not used, or ``None``), ``"warm"`` (whether it was warm-started) and
        ``"plan_time_s"`` (the whole call's wall time).

    Notes
    -----
    Inputs that are malformed (q or q_goal not 5 finite numbers, sigma not a mode, columns empty
    or not allowed in sigma: ``(2, 3, 4)`` or a subset in the rigid mode, ``(0, 1)`` or a subset
    in a soft one) raise :class:`~twosr_mpc.errors.InputError`; a failing solver never does.
    """

    def __init__(self, robot: Robot, model: str = "exact", options: MotionOptions | None = None,
                 solver_wrapper: SolverWrapper | None = None,
                 dt_s: float = CONTROL_PERIOD_S) -> None:
        check_model(model)
        self.robot = robot
        self.model = model
        options = options or MotionOptions()
        if options.step_s is None:  # one NLP step per control period
            options = dataclasses.replace(
                options, step_s=require_number(dt_s, "control period dt_s"))
        self.options = options
        self.solver_wrapper: SolverWrapper = solver_wrapper or call_solver
        self._kin = get_kinematics(robot, model)
        self._V = wheel_functions(robot)
        self._w = np.asarray(robot.weights, dtype=float)
        self._nlps: dict[Key, _Nlp] = {}
        self._memory: _Memory | None = None
        self.build_count = 0
        self.last_stats: dict[str, Any] = {}

    # -- public -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the warm starts and the previous plan (the built NLPs are kept)."""
        self._memory = None
        self.last_stats = {}

    @property
    def built(self) -> tuple[Key, ...]:
        """The ``(sigma, columns)`` pairs whose NLP has been built."""
        return tuple(self._nlps)

    def prepare(self, columns: Iterable[int], sigma: tuple[int, int]) -> None:
        """Build the NLP of ``(sigma, columns)`` now rather than at its first :meth:`plan`."""
        sig = as_sigma(sigma)
        self._nlp((sig, self._check_columns(columns, sig)))

    def plan(self, q: np.ndarray, q_goal: np.ndarray, columns: tuple[int, ...],
             sigma: tuple[int, int], omega_prev: np.ndarray | None = None,
             goal_radius: float = 0.0, shift_s: float | None = None) -> MotionPlan:
        """Plan the motion from q towards q_goal in mode sigma with the inputs ``columns``.

        Parameters
        ----------
        q : array_like, shape (5,)
            The current configuration (the NLP's fixed start).
        q_goal : array_like, shape (5,)
            The goal configuration (it may lie beyond the mode's curvature limit: the plan then
            stops on the limit).
        columns : tuple of int
            The entries of v that may be nonzero: ``(2, 3, 4)`` rigid driving in mode
            ``(0, 0)``; ``(0, 1)`` both LU speeds in a soft mode; ``(0,)`` or ``(1,)`` one LU.
        sigma : tuple of int
            The mode whose Jacobian moves the robot.
        omega_prev : array_like, shape (4,), optional
            The wheels' speeds now; with ``accel_limit`` the first step's change from them is
            limited too (without it, only the changes within the plan are).
        goal_radius : float, optional
            Radius rho of the ball around q_goal, in the weighted (tolerance) units of
            ``robot.weights``, that the ``"reach"`` stage cost aims into (ignored by the others).
        shift_s : float, optional
            The time since the previous plan (s), by which it is shifted for the warm start and
            for a ``"shifted"`` plan; by default ``options.shift`` (calls one shift apart).

        Returns
        -------
        MotionPlan
            Never raises on a solver failure and never contains NaN; see ``MotionPlan.status``.
        """
        t_call = time.perf_counter()
        q0 = as_q(q, what="q")
        goal = as_q(q_goal, what="q_goal")
        sig = as_sigma(sigma)
        key = (sig, self._check_columns(columns, sig))
        nlp = self._nlp(key)
        opt = self.options
        memory = self._memory if self._memory is not None and self._memory.key == key else None
        shift = opt.shift if shift_s is None else require_number(shift_s, "shift_s",
                                                                 strict=False)

        x0, lam_x0, lam_g0 = self._initial_guess(nlp, memory, q0, goal, shift)
        lbx, ubx = nlp.bounds(q0)
        lbg, ubg = nlp.lbg, nlp.ubg
        if not (_is_real(goal_radius) and goal_radius >= 0.0):
            raise InputError(f"goal_radius must be a finite number >= 0, got {goal_radius!r}")
        if nlp.accel:
            prev = np.zeros(4) if omega_prev is None else np.asarray(omega_prev, dtype=float)
            if prev.shape != (4,) or not np.all(np.isfinite(prev)):
                raise InputError("omega_prev must be 4 finite wheel speeds")
            if omega_prev is None:
                lbg, ubg = nlp.lbg_free, nlp.ubg_free
            p = np.r_[q0, goal, goal_radius, prev[list(nlp.wheel_rows)]]
        else:
            p = np.r_[q0, goal, goal_radius]
        args: dict[str, Any] = {"x0": np.clip(x0, lbx, ubx), "p": p, "lbx": lbx, "ubx": ubx,
                                "lbg": lbg, "ubg": ubg}
        if lam_x0 is not None and lam_g0 is not None:
            args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
        stats: dict[str, Any] = {}
        t0 = time.perf_counter()
        try:
            sol: dict[str, Any] | None = self.solver_wrapper(nlp.solver, args)
            stats = dict(nlp.solver.stats())
            rejected = check_nlp_answer(sol, stats, nlp.nx, nlp.g_fun, p, (lbx, ubx),
                                        (lbg, ubg), FEASIBILITY_TOL)
        except Exception as exc:  # any solver failure falls back, by design
            sol, rejected = None, f"solver raised {type(exc).__name__}: {exc}"
        solve_time = time.perf_counter() - t0

        if rejected is None:
            assert sol is not None
            v_seq, q_seq = nlp.from_x(np.asarray(sol["x"]).ravel(), q0)
            plan = MotionPlan(_frozen(v_seq[0]), _frozen(v_seq), _frozen(q_seq), "solved",
                              solve_time, float(sol["f"]))
            self._memory = _Memory(key, plan, np.asarray(sol["lam_x"]).ravel(),
                                   np.asarray(sol["lam_g"]).ravel(), 0.0)
        else:
            if memory is not None and memory.plan.status != "fallback" and (
                    memory.age_s + shift < opt.horizon * opt.step - 1e-9):
                v_seq = _shift_v(np.asarray(memory.plan.v_sequence), shift / opt.step)
                v_seq, q_seq = self._rollout(nlp, q0, v_seq=v_seq)
                status, age = "shifted", memory.age_s + shift
            else:
                v_seq, q_seq = self._rollout(nlp, q0, goal=goal)
                status, age = "fallback", 0.0
            cost = float(nlp.f_fun(nlp.to_x(v_seq, q_seq, q0), p))
            plan = MotionPlan(_frozen(v_seq[0]), _frozen(v_seq), _frozen(q_seq), status,
                              solve_time, cost if math.isfinite(cost) else float("inf"))
            self._memory = _Memory(key, plan, None, None, age)
        self.last_stats = {**stats, "status": plan.status, "rejected": rejected,
                           "warm": memory is not None,
                           "plan_time_s": time.perf_counter() - t_call}
        return plan

    def step_toward(self, q: np.ndarray, q_goal: np.ndarray, columns: tuple[int, ...],
                    sigma: tuple[int, int]) -> np.ndarray:
        """One proportional step from q towards q_goal with the inputs ``columns`` in mode
        sigma, within the wheel and curvature limits: the ``"fallback"`` plan's first input,
        without a solve (a bounded amount of work, for a control step that has no plan yet).

        Parameters
        ----------
        q, q_goal : array_like, shape (5,)
        columns : tuple of int
        sigma : tuple of int
            As in :meth:`plan`.

        Returns
        -------
        ndarray, shape (5,)
            Never non-finite; exactly 0 outside the columns.
        """
        q0 = as_q(q, what="q")
        goal = as_q(q_goal, what="q_goal")
        sig = as_sigma(sigma)
        nlp = self._nlp((sig, self._check_columns(columns, sig)))
        return self._limit(nlp, q0, self._proportional(nlp, q0, goal))

    # -- internals --------------------------------------------------------------------------

    def _check_columns(self, columns: Iterable[int], sigma: tuple[int, int]) -> tuple[int, ...]:
        try:
            cols = tuple(sorted({int(c) for c in columns}))
        except (TypeError, ValueError):
            raise InputError(f"columns must be integers, got {columns!r}") from None
        allowed = input_columns(sigma)
        if not cols or not set(cols) <= set(allowed):
            raise InputError(f"columns {cols} not allowed in mode {sigma}: choose a non-empty "
                             f"subset of {allowed}")
        return cols

    def _nlp(self, key: Key) -> _Nlp:
        nlp = self._nlps.get(key)
        if nlp is None:
            nlp = _shared_nlp(self.robot, self.model, key[0], key[1], self.options)
            self._nlps[key] = nlp
            self.build_count += 1
        return nlp

    def _initial_guess(self, nlp: _Nlp, memory: _Memory | None, q0: np.ndarray,
                       goal: np.ndarray, shift_s: float
                       ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """x0 (and multipliers) from the previous plan shifted by ``shift_s``, else the
        proportional rollout."""
        opt = self.options
        if memory is None:
            v_seq, q_seq = self._rollout(nlp, q0, goal=goal)
            return nlp.to_x(v_seq, q_seq, q0), None, None
        steps = shift_s / opt.step
        prev = memory.plan
        v_seq = _shift_v(np.asarray(prev.v_sequence), steps)
        q_seq = _shift_q(np.asarray(prev.q_sequence), steps)
        turns = round((q0[2] - q_seq[0, 2]) / (2.0 * math.pi))  # the start's heading branch
        q_seq[:, 2] += 2.0 * math.pi * turns
        x0 = nlp.to_x(v_seq, q_seq, q0)
        if memory.lam_x is None or memory.lam_g is None:
            return x0, None, None
        whole = int(round(steps))
        return (x0, _shift_blocks(memory.lam_x, nlp.horizon, whole),
                _shift_blocks(memory.lam_g, nlp.horizon, whole))

    def _limit(self, nlp: _Nlp, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v restricted to the columns, scaled to the wheel limits and to the curvature limit."""
        out = np.zeros(5)
        cols = list(nlp.columns)
        out[cols] = np.where(np.isfinite(v[cols]), v[cols], 0.0)
        omega = np.asarray(self._V(q, nlp.sigma)) @ out
        if not np.all(np.isfinite(omega)):
            return np.zeros(5)
        scale = wheel_limit_factor(
            omega, self.options.speed_margin * self.robot.motors.max_wheel_speed_rad_s)
        if scale < 1.0:
            out *= scale
        if nlp.sigma == RIGID or not np.any(out):
            return out
        h = self.options.step
        excess0 = float(np.max(np.abs(q[3:]))) - nlp.limit
        if excess0 <= 0.0:
            # q_dot = J(q) v is linear in v: scaling v by s covers the path of h s in time h
            _, h_used, hit = self._kin.step_to_limit(q, nlp.sigma, out, h, nlp.limit)
            if hit:
                out *= h_used / h
        else:  # beyond the limit already: move only if no curvature goes further out
            q_next = np.asarray(self._kin.step(q, nlp.sigma, out, h)).ravel()
            if np.any(np.abs(q_next[3:]) > np.maximum(np.abs(q[3:]), nlp.limit)):
                out[:] = 0.0
        return out

    def _proportional(self, nlp: _Nlp, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The greedy candidate restricted to the columns: ``(W J)^+ W lambda e``."""
        e = error_vector(q, goal)
        jac = np.asarray(self._kin.J(q, nlp.sigma))[:, list(nlp.columns)]
        v = np.zeros(5)
        if not np.all(np.isfinite(jac)):
            return v
        sol, *_ = np.linalg.lstsq(self._w[:, None] * jac,
                                  self._w * self.options.fallback_gain_per_s * e, rcond=None)
        v[list(nlp.columns)] = sol
        return v

    def _rollout(self, nlp: _Nlp, q0: np.ndarray, goal: np.ndarray | None = None,
                 v_seq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Predict N steps from q0 with given inputs, or with the proportional step (goal),
        every input limited (:meth:`_limit`); a non-finite prediction stops the motion."""
        n, h = self.options.horizon, self.options.step
        vs = np.zeros((n, 5))
        qs = np.tile(q0, (n + 1, 1))
        q = q0.copy()
        bound = np.maximum(nlp.limit, np.abs(q0[3:]))
        for k in range(n):
            if v_seq is not None:
                raw = v_seq[k]
            elif goal is not None:
                raw = self._proportional(nlp, q, goal)
            else:
                raise ValueError("_rollout needs a goal or an input sequence")
            v = self._limit(nlp, q, raw)
            q_next = np.asarray(self._kin.step(q, nlp.sigma, v, h)).ravel()
            if not np.all(np.isfinite(q_next)):
                qs[k + 1:] = q  # stop here: zero inputs, the state holds
                break
            if nlp.sigma != RIGID:
                q_next[3:] = np.clip(q_next[3:], -bound, bound)
            vs[k], qs[k + 1] = v, q_next
            q = q_next
        return vs, qs
