"""Wheel-drive allocation: the wheel speeds that best follow a commanded input within the motors'
limits, as a small QP solved by OSQP.

The wheels turn at ``omega = V(q, sigma) @ v`` (:mod:`twosr_mpc.model.wheels`), ``v = [v1, v2, u0,
v0,
r0]``. Each motor has a speed limit ``|omega_i| <= omega_max`` and an acceleration limit, which over
one control period ``dt`` becomes the rate limit ``|omega_i - omega_prev_i| <= alpha_max dt``. When
a commanded ``v_cmd`` breaks a limit, :class:`WheelAllocator` picks the achievable input closest to
it::

    minimise    || W (v_a - v_cmd) ||^2  (+ a tiny ridge, see REGULARISATION)
    subject to  l <= V v_a <= u                 4 wheel rows
                v_a[j] = 0  for every input j that the mode cannot use

with ``l = max(-omega_max, omega_prev - alpha_max dt)`` and ``u = min(omega_max, omega_prev +
alpha_max dt)``. The wheel speeds returned are ``omega = V @ v_a``: the robot moves by the achieved
``v_a``, so the wheels stay consistent with the kinematics (no per-wheel clipping).

Conventions
-----------
* **Usable inputs.** An input whose column of ``V`` is zero drives no wheel and, by the kinematic
  model, moves nothing: the soft inputs ``v1, v2`` in the rigid mode, the rigid inputs ``u0, v0,
  r0`` in a soft mode. It is fixed to 0 (the plant ignores it as well) and dropping it does not
  count as cutting the command.
* **Undriven wheels.** A wheel whose row of ``V`` is zero (wheels 2 and 4 in a soft mode) is
  commanded 0 whatever ``v`` is. Its rate limit cannot be influenced by the allocation, so only its
  speed limit is kept (otherwise every rigid -> soft switch at speed would be infeasible).
* **Weights.** ``W = diag(w)``, by default ``w = (1, 1, 1, 1, L) / rho_w`` with ``rho_w`` the wheel
  radius and ``L = l0/2 + l + l1 + a/2`` (about 0.11 m) the distance from the body frame to an
  LU's centre with the fibre straight. Then ``w_j |v_j|`` is roughly the wheel speed in rad/s that
  input ``j`` alone asks for: metres per second and radians per second (the yaw rate ``r0`` moves
  a wheel at about ``L r0``) count alike, and the weighted error is in rad/s of wheel speed.
* **Scaled QP.** OSQP works in ``z = S v_a`` with ``S`` the default weights (whatever ``W`` is):
  the constraint matrix ``V S^-1`` has entries of order one and OSQP's absolute tolerances are in
  rad/s of wheel speed. The cost becomes ``sum_j p_j (z_j - z_cmd_j)^2`` with ``p = (w / s)^2``
  normalised to a largest entry of 1 (``p = 1`` with the default weights).
* **Saturation.** The command counts as cut when ``max_j s_j |v_j - v_cmd_j|`` (rad/s) exceeds
  :data:`SATURATION_ATOL` + :data:`SATURATION_RTOL` ``max_j s_j |v_cmd_j|``.

Implementation
--------------
One OSQP workspace is set up in :class:`WheelAllocator`'s constructor with a fixed sparsity
pattern: all 20 entries of ``V`` are stored as explicit (possibly zero) structural nonzeros of
``A = [V S^-1; I]`` (25 nonzeros), so the same workspace serves every mode through
``update(q=..., l=..., u=..., Ax=...)``. ``P`` is constant. Each step is warm-started from the
previous answer. A command already within the limits is returned as it is without calling OSQP
(it is the QP's optimum); every OSQP answer is checked (status ``solved``, finite, bounds within
:data:`CONSTRAINT_TOL_RAD_S`, ``omega`` recomputed as ``V @ v``), and when the check fails a
uniform scaling (:func:`uniform_scaling`'s rule) computed without OSQP is returned with status
``"fallback"``. Every answer keeps ``|omega_i| <= omega_max`` exactly.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import osqp
import scipy.sparse as sp

from twosr_mpc.config.params import Geometry, Robot
from twosr_mpc.errors import InputError
from twosr_mpc.model.wheels import wheel_limit_factor

__all__ = [
    "Allocation",
    "WheelAllocator",
    "uniform_scaling",
    "default_weights",
    "body_length_scale_m",
    "STATUSES",
    "CONSTRAINT_TOL_RAD_S",
    "SATURATION_ATOL",
    "SATURATION_RTOL",
    "ZERO_ENTRY_ATOL",
    "REGULARISATION",
]

N_WHEELS = 4
N_INPUTS = 5

#: Statuses an :class:`Allocation` can carry. ``"solved"``: the QP optimum (from OSQP, or the
#: command itself when it was within the limits); ``"fallback"``: OSQP's answer was refused and a
#: uniform scaling was returned; ``"scaled"`` / ``"rate_violated"``: :func:`uniform_scaling`'s
#: answer meets both limits / meets the speed limit only (no single factor meets the rate limit).
STATUSES = ("solved", "fallback", "scaled", "rate_violated")

#: How far (rad/s) OSQP's wheel speeds may break a bound and still be accepted. An accepted
#: answer that exceeds the speed limit by less than this is scaled back onto it.
CONSTRAINT_TOL_RAD_S = 1e-4

#: The command counts as cut (``saturated``) when ``max_j s_j |v_j - v_cmd_j|`` (rad/s of wheel
#: speed, ``s`` = :func:`default_weights`) exceeds
#: ``SATURATION_ATOL + SATURATION_RTOL max_j s_j |v_cmd_j|``.
SATURATION_ATOL = 1e-6
SATURATION_RTOL = 1e-6

#: An entry of V (rad/s per unit of input; about 1 / rho_w = 100 for the prototype) counts as
#: zero, making its column unusable and its row undriven, below this magnitude. The model's
#: zeros are exact.
ZERO_ENTRY_ATOL = 1e-9

#: Ridge on the scaled cost, ``sum_j p_j (z_j - z_cmd_j)^2 + REGULARISATION ||z||^2``. The cost
#: is strictly convex already (W > 0); the ridge only keeps P safely positive definite (also for
#: extreme user weights) and shifts the optimum by a relative 1e-9 or less.
REGULARISATION = 1e-9

_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class _OsqpInfo(Protocol):
    status_val: int


class _OsqpResult(Protocol):
    """What :meth:`WheelAllocator._accept` reads of OSQP's (untyped) result."""

    info: _OsqpInfo
    x: Any
    y: Any
_INF = math.inf


@dataclass(frozen=True)
class Allocation:
    """One step's wheel speeds and the input they realise.

    Attributes
    ----------
    omega : ndarray, shape (4,)
        Wheel speeds (rad/s), ``V @ v``; always ``|omega_i| <= omega_max``. Read-only.
    v : ndarray, shape (5,)
        The achieved input ``[v1, v2, u0, v0, r0]``; the inputs the mode cannot use are 0.
        Read-only.
    saturated : bool
        The command was cut: ``v`` differs from the command (its usable inputs) beyond
        :data:`SATURATION_ATOL` / :data:`SATURATION_RTOL`.
    status : str
        One of :data:`STATUSES`.
    solve_time_s : float
        Wall time of OSQP's update, warm start and solve (0.0 when OSQP was not called).
    """

    omega: np.ndarray
    v: np.ndarray
    saturated: bool
    status: str
    solve_time_s: float

    def __post_init__(self) -> None:
        for name in ("omega", "v"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def body_length_scale_m(geometry: Geometry) -> float:
    """Distance from the body frame to an LU's centre with the fibre straight (m).

    ``L = l0/2 + l + l1 + a/2``; it converts the yaw rate ``r0`` into a speed in the default
    allocation weights (a wheel at distance ``L`` moves at ``L r0``).
    """
    g = geometry
    return g.middle_link_m / 2.0 + g.segment_length_m + g.end_link_m + g.block_side_m / 2.0


def default_weights(robot: Robot) -> np.ndarray:
    """The default diagonal of the weight ``W``: ``(1, 1, 1, 1, L) / rho_w``.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    ndarray, shape (5,)
        Weights of ``[v1, v2, u0, v0, r0]`` in (rad/s) per (m/s), and (rad/s) per (rad/s) for
        ``r0``: ``w_j |v_j|`` is roughly the wheel speed that input ``j`` asks for.
    """
    g = robot.geometry
    w = np.ones(N_INPUTS)
    w[4] = body_length_scale_m(g)
    return w / g.wheel_radius_m


def _array(value: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = _shaped(value, shape, what)
    if not np.isfinite(arr).all():
        raise InputError(f"allocation: {what} must be finite")
    return arr


def _shaped(value: object, shape: tuple[int, ...], what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"allocation: {what} must be an array of numbers") from None
    if arr.shape != shape:
        raise InputError(f"allocation: {what} must have shape {shape}, got {arr.shape}")
    return arr


def _check_step(
    V: object, v_cmd: object, omega_prev: object, dt_s: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    Va = _shaped(V, (N_WHEELS, N_INPUTS), "V")
    va = _shaped(v_cmd, (N_INPUTS,), "v_cmd")
    wa = _shaped(omega_prev, (N_WHEELS,), "omega_prev")
    # One cheap test for the usual case (a sum of finite numbers is finite unless it overflows);
    # the per-array test below names the culprit.
    if not math.isfinite(sum(Va.ravel().tolist()) + sum(va.tolist()) + sum(wa.tolist())):
        for arr, what in ((Va, "V"), (va, "v_cmd"), (wa, "omega_prev")):
            _array(arr, arr.shape, what)
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float, np.floating, np.integer)):
        raise InputError(f"allocation: dt_s must be a number, got {type(dt_s).__name__}")
    dt = float(dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"allocation: dt_s must be a finite number > 0, got {dt}")
    return Va, va, wa, dt


def _structure(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(usable columns, driven rows) of V, as boolean arrays."""
    nonzero = np.abs(V) > ZERO_ENTRY_ATOL
    return nonzero.any(axis=0), nonzero.any(axis=1)


def _wheel_bounds(
    omega_prev: np.ndarray, driven: list[bool], omega_max: float, step: float
) -> tuple[list[float], list[float]]:
    """Per-wheel bounds: speed limit intersected with the rate limit (driven wheels only).

    Plain lists: for four numbers Python is several times faster than numpy calls.
    """
    lo, hi = [], []
    for x, d in zip(omega_prev.tolist(), driven, strict=True):
        if d:
            p = min(max(x, -omega_max), omega_max)
            lo.append(max(p - step, -omega_max))
            hi.append(min(p + step, omega_max))
        else:
            lo.append(-omega_max)
            hi.append(omega_max)
    return lo, hi


def _within(omega: np.ndarray, lo: list[float], hi: list[float], tol: float = 0.0) -> bool:
    return all(a - tol <= o <= b + tol for o, a, b in zip(omega.tolist(), lo, hi, strict=True))


def _uniform_factor(
    omega_cmd: np.ndarray,
    omega_prev: np.ndarray,
    driven: np.ndarray,
    omega_max: float,
    step: float,
) -> tuple[float, bool]:
    """The factor s in [0, 1] of uniform scaling and whether it meets the rate limit.

    ``s`` is the largest factor with ``|s omega_cmd| <= omega_max`` and ``|s omega_cmd_i -
    omega_prev_i| <= step`` on every driven wheel. When no factor meets the rate limit, ``s``
    minimises the worst rate-limit excess over ``[0, s_speed]`` (ties: the largest), so the speed
    limit always holds.
    """
    s_speed = wheel_limit_factor(omega_cmd, omega_max)
    c = omega_cmd[driven]
    p = np.clip(omega_prev, -omega_max, omega_max)[driven]
    lo, hi = p - step, p + step
    a, b = 0.0, s_speed
    feasible = True
    for ci, li, hi_i in zip(c, lo, hi, strict=True):
        if ci > 0.0:
            a, b = max(a, li / ci), min(b, hi_i / ci)
        elif ci < 0.0:
            a, b = max(a, hi_i / ci), min(b, li / ci)
        elif not li <= 0.0 <= hi_i:
            feasible = False
    if feasible and a <= b:
        return b, True
    # g(s) = max_i |s c_i - p_i| is convex and piecewise linear: its minimum over [0, s_speed] is
    # at an end or where two of its lines cross (or one crosses zero).
    cand = [0.0, s_speed]
    n = c.size
    for i in range(n):
        if c[i] != 0.0:
            cand.append(p[i] / c[i])
        for j in range(i + 1, n):
            for sign in (1.0, -1.0):
                den = c[i] - sign * c[j]
                if den != 0.0:
                    cand.append((p[i] - sign * p[j]) / den)
    s_all = np.clip(np.asarray(cand), 0.0, s_speed)
    g = np.max(np.abs(s_all[:, None] * c[None, :] - p[None, :]), axis=1)
    best = float(g.min())
    s = float(np.max(s_all[g <= best + 1e-12 * max(1.0, best)]))
    return s, False


def _is_cut(v: np.ndarray, v_ref: np.ndarray, w: np.ndarray) -> bool:
    # small vectors: Python's max over a list is far cheaper than numpy reductions
    err = max(map(abs, (w * (v - v_ref)).tolist()))
    ref = max(map(abs, (w * v_ref).tolist()))
    return err > SATURATION_ATOL + SATURATION_RTOL * ref


def _speed_safe(
    V: np.ndarray, v: np.ndarray, omega_max: float, omega: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``omega = V v``, with ``v`` scaled back if rounding put a wheel past the speed limit."""
    if omega is None:
        omega = V @ v
    scale = wheel_limit_factor(omega, omega_max)
    if scale < 1.0:
        v = v * scale
        omega = np.minimum(np.maximum(V @ v, -omega_max), omega_max)
    return v, omega


def uniform_scaling(
    V: np.ndarray,
    v_cmd: np.ndarray,
    omega_prev: np.ndarray,
    dt_s: float,
    robot: Robot,
) -> Allocation:
    """The naive alternative: scale the command by one factor ``s`` in [0, 1].

    The inputs the mode cannot use are dropped (as in :class:`WheelAllocator`), ``omega_prev`` is
    clipped into the speed limit, and ``v = s v_cmd`` with ``s`` the largest factor such that
    ``|omega_i| <= omega_max`` on every wheel and ``|omega_i - omega_prev_i| <= alpha_max dt`` on
    every driven wheel. A factor meeting the rate limit may not exist (the command points away
    from ``omega_prev``, or ``omega_prev`` is not reachable in this mode): then ``s`` minimises the
    worst rate-limit excess ``max_i |s omega_cmd_i - omega_prev_i|`` over the factors that meet the
    speed limit (the largest such ``s`` on ties), and the status is ``"rate_violated"``.

    Parameters
    ----------
    V : ndarray, shape (4, 5)
        Configuration matrix ``V(q, sigma)``.
    v_cmd : ndarray, shape (5,)
        Commanded input.
    omega_prev : ndarray, shape (4,)
        Wheel speeds of the previous step (rad/s).
    dt_s : float
        Control period (s), > 0.
    robot : Robot
        Supplies ``motors.max_wheel_speed_rad_s`` and ``motors.max_wheel_accel_rad_s2``.

    Returns
    -------
    Allocation
        Status ``"scaled"`` (both limits met) or ``"rate_violated"`` (the speed limit met);
        ``saturated`` is ``s < 1`` (beyond the saturation tolerance); ``solve_time_s`` is the
        wall time of the computation.

    Raises
    ------
    InputError
        Wrong shapes, non-finite values or ``dt_s <= 0``.
    """
    Va, va, wa, dt = _check_step(V, v_cmd, omega_prev, dt_s)
    t0 = time.perf_counter()
    omega_max = robot.motors.max_wheel_speed_rad_s
    usable, driven = _structure(Va)
    v_eff = np.where(usable, va, 0.0)
    s, rate_ok = _uniform_factor(
        Va @ v_eff, wa, driven, omega_max, robot.motors.max_wheel_accel_rad_s2 * dt
    )
    v, omega = _speed_safe(Va, s * v_eff, omega_max)
    return Allocation(
        omega=omega,
        v=v,
        saturated=_is_cut(v, v_eff, default_weights(robot)),
        status="scaled" if rate_ok else "rate_violated",
        solve_time_s=time.perf_counter() - t0,
    )


class WheelAllocator:
    """Wheel-speed allocation by a QP, one OSQP workspace per allocator.

    Parameters
    ----------
    robot : Robot
        Supplies the wheel limits, the wheel radius and the body length of the default weights.
    weights : array_like, shape (5,), optional
        Diagonal of ``W`` (all > 0) for ``[v1, v2, u0, v0, r0]``; only their ratios matter.
        Default :func:`default_weights`.
    eps_abs, eps_rel : float
        OSQP's absolute (rad/s, thanks to the scaling) and relative tolerances, > 0.
    max_iter : int
        OSQP's iteration cap, > 0. Reaching it sends the step to the fallback.

    Attributes
    ----------
    counts : dict of str to int
        How many steps were ``"passthrough"`` (command within limits, no OSQP call), ``"osqp"``
        (OSQP called) and ``"fallback"`` (OSQP's answer refused).
    last_osqp_status : str or None
        OSQP's status string of the latest call (e.g. ``"solved"``, ``"primal infeasible"``), for
        diagnostics; None before the first call or when the call raised.

    Notes
    -----
    The OSQP workspace is set up once, here; :meth:`allocate` only updates ``q``, ``l``, ``u``
    and (when ``V`` changed) ``Ax``, then warm-starts and solves. An allocator keeps the previous
    solution for the warm start, so use one allocator per robot being simulated.
    """

    def __init__(
        self,
        robot: Robot,
        weights: object = None,
        *,
        eps_abs: float = 1e-5,
        eps_rel: float = 1e-5,
        max_iter: int = 500,
    ) -> None:
        self.robot = robot
        self.omega_max = float(robot.motors.max_wheel_speed_rad_s)
        self.alpha_max = float(robot.motors.max_wheel_accel_rad_s2)
        if weights is None:
            w = default_weights(robot)
        else:
            try:
                w = np.asarray(weights, dtype=float)
            except (TypeError, ValueError):
                raise InputError("allocation: weights must be 5 positive numbers") from None
            if w.shape != (N_INPUTS,) or not np.all(np.isfinite(w)) or not np.all(w > 0.0):
                raise InputError("allocation: weights must be 5 finite numbers > 0")
        for name, val in (("eps_abs", eps_abs), ("eps_rel", eps_rel)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0.0):
                raise InputError(f"allocation: {name} must be a finite number > 0, got {val!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter <= 0:
            raise InputError(f"allocation: max_iter must be an integer > 0, got {max_iter!r}")
        self.weights = w.copy()
        self.weights.setflags(write=False)
        self._scale = default_weights(robot)  # z = scale * v: wheel rad/s units
        self._inv_s = 1.0 / self._scale
        p = (w * self._inv_s) ** 2
        self._p = p / p.max()
        self._neg_pw = -self._p * self._scale  # q = -p * z_cmd = v_cmd * (-p s)
        n, m = N_INPUTS, N_WHEELS + N_INPUTS
        # A = [V S^-1; I] in CSC, column j holding rows 0-3 (V[:, j] / s_j) and row 4 + j (1).
        # Every entry of V is a structural nonzero, zero or not: the pattern is fixed for all modes.
        self._A_indices = np.concatenate(
            [np.r_[np.arange(N_WHEELS), N_WHEELS + j] for j in range(n)]
        ).astype(np.int64)
        self._A_indptr = np.arange(0, n * (N_WHEELS + 1) + 1, N_WHEELS + 1, dtype=np.int64)
        template = np.ones((N_WHEELS, N_INPUTS)) / robot.geometry.wheel_radius_m
        self._V_last = b""  # bytes of the V in the workspace; b"" forces the first Ax update
        self._struct_for = b""  # bytes of the V whose structure is in self._struct
        self._struct: tuple = ()
        A = sp.csc_matrix(
            (self._Ax(template), self._A_indices, self._A_indptr), shape=(m, n)
        )
        P = sp.csc_matrix(sp.diags(self._p + REGULARISATION, format="csc"))
        self._solver = osqp.OSQP()
        self._solver.setup(
            P,
            np.zeros(n),
            A,
            -np.ones(m),
            np.ones(m),
            eps_abs=float(eps_abs),
            eps_rel=float(eps_rel),
            max_iter=int(max_iter),
            polishing=True,
            warm_starting=True,
            verbose=False,
        )
        self._x = np.zeros(n)  # warm start, in the scaled variable z = S v
        self._y_zero = np.zeros(m)
        self._y_zero.setflags(write=False)
        self._y = self._y_zero
        self._usable_last = b""  # bytes of the usable-input mask of the last OSQP call
        self._fixed: dict[bytes, tuple[list, list]] = {}  # identity rows' bounds, per mask
        self.counts = {"passthrough": 0, "osqp": 0, "fallback": 0}
        self.last_osqp_status: str | None = None

    def rest(self) -> None:
        """Account for a period in which the wheels are at rest and asked to stay so: what
        :meth:`allocate` does then (the zero command passes through), without building V."""
        self.counts["passthrough"] += 1
        self._x = np.zeros_like(self._x)
        self._y = self._y_zero

    @property
    def nnz_A(self) -> int:
        """Structural nonzeros of the constraint matrix (25, whatever the mode)."""
        return int(self._A_indices.size)

    def _Ax(self, V: np.ndarray) -> np.ndarray:
        data = np.empty((N_INPUTS, N_WHEELS + 1))
        data[:, :N_WHEELS] = (V * self._inv_s).T
        data[:, N_WHEELS] = 1.0
        return data.ravel()

    def allocate(
        self,
        V: np.ndarray,
        v_cmd: np.ndarray,
        omega_prev: np.ndarray,
        dt_s: float,
    ) -> Allocation:
        """Wheel speeds for one control period.

        Parameters
        ----------
        V : ndarray, shape (4, 5)
            Configuration matrix ``V(q, sigma)``
            (:func:`twosr_mpc.model.wheels.configuration_matrix`).
        v_cmd : ndarray, shape (5,)
            Commanded input ``[v1, v2, u0, v0, r0]``; inputs the mode cannot use are dropped.
        omega_prev : ndarray, shape (4,)
            Wheel speeds of the previous step (rad/s); clipped into the speed limit first.
        dt_s : float
            Control period (s), > 0; the rate limit is ``alpha_max dt_s``.

        Returns
        -------
        Allocation
            ``status`` ``"solved"`` or ``"fallback"``; ``omega`` always within the speed limit,
            and within the rate limit on every driven wheel unless the status is ``"fallback"``
            and no uniform scaling could meet it.

        Raises
        ------
        InputError
            Wrong shapes, non-finite values or ``dt_s <= 0``.
        """
        Va, va, wa, dt = _check_step(V, v_cmd, omega_prev, dt_s)
        w = self._scale
        wmax = self.omega_max
        step = self.alpha_max * dt
        v_bytes = Va.tobytes()
        if v_bytes != self._struct_for:  # V's structure, cached: V is often the same as before
            usable, driven = _structure(Va)
            self._struct = (usable, driven, driven.tolist(), usable.tobytes())
            self._struct_for = v_bytes
        usable, driven, driven_list, key = self._struct
        v_eff = va * usable  # the inputs the mode cannot use are 0
        lo, hi = _wheel_bounds(wa, driven_list, wmax, step)
        omega_eff = Va @ v_eff
        if _within(omega_eff, lo, hi):
            # The command itself is feasible, hence the QP's optimum: pass it through untouched.
            self.counts["passthrough"] += 1
            self._x = w * v_eff
            self._y = self._y_zero
            return Allocation(omega_eff, v_eff, False, "solved", 0.0)

        self.counts["osqp"] += 1
        fixed = self._fixed.get(key)
        if fixed is None:
            f = np.where(usable, _INF, 0.0).tolist()
            fixed = self._fixed[key] = ([-x for x in f], f)
        if key != self._usable_last:
            self._y = self._y_zero  # old multipliers belong to another mode
            self._usable_last = key
        update = {
            "q": v_eff * self._neg_pw,
            "l": np.array(lo + fixed[0]),
            "u": np.array(hi + fixed[1]),
        }
        if v_bytes != self._V_last:
            update["Ax"] = self._Ax(Va)
        t0 = time.perf_counter()
        try:
            self._solver.update(**update)
            self._solver.warm_start(x=self._x, y=self._y)
            res = self._solver.solve(raise_error=False)
        except (osqp.OSQPException, ValueError, RuntimeError):
            res = None
        t_solve = time.perf_counter() - t0
        self._V_last = v_bytes
        self.last_osqp_status = getattr(getattr(res, "info", None), "status", None)

        accepted = self._accept(res, Va, usable, lo, hi)
        if accepted is None:
            self.counts["fallback"] += 1
            s, _ = _uniform_factor(omega_eff, wa, driven, wmax, step)
            v, omega = _speed_safe(Va, s * v_eff, wmax)
            self._x = w * v
            self._y = self._y_zero
            return Allocation(omega, v, _is_cut(v, v_eff, w), "fallback", t_solve)
        v, omega = _speed_safe(Va, accepted[0], wmax, accepted[1])
        self._x = w * v
        return Allocation(omega, v, _is_cut(v, v_eff, w), "solved", t_solve)

    def _accept(
        self,
        res: _OsqpResult,
        V: np.ndarray,
        usable: np.ndarray,
        lo: list[float],
        hi: list[float],
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """``(v, V @ v)`` from OSQP's result, or None if the result cannot be trusted.

        Trusted means: status solved, ``x`` finite and of the right size, the unusable inputs 0
        and the wheel bounds met, both within :data:`CONSTRAINT_TOL_RAD_S`.
        """
        try:
            status = int(res.info.status_val)
            z = np.array(res.x, dtype=np.float64)
            y = np.array(res.y, dtype=np.float64)
        except (AttributeError, TypeError, ValueError):
            return None
        if status != _SOLVED or z.shape != (N_INPUTS,):
            return None
        tol = CONSTRAINT_TOL_RAD_S
        for zj, use in zip(z.tolist(), usable.tolist(), strict=True):
            if not math.isfinite(zj) or (not use and abs(zj) > tol):
                return None
        v = z * self._inv_s * usable
        omega = V @ v
        if not _within(omega, lo, hi, tol):
            return None
        ok_y = y.shape == self._y_zero.shape and math.isfinite(sum(y.tolist()))
        self._y = y if ok_y else self._y_zero
        return v, omega
