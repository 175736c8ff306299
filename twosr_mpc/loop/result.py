"""The result of one closed-loop task, and its JSON schema.

A :class:`RunResult` is what :func:`twosr_mpc.loop.simulator.run` returns; :meth:`RunResult.to_dict`
is the JSON that ``twosr-mpc solve --json`` writes, :func:`validate` checks such a dict (read
back from a file, say) and :meth:`RunResult.from_dict` rebuilds the result from it::

    data = json.loads(Path("out.json").read_text())
    validate(data)                       # an InputError naming the first problem, if any
    res = RunResult.from_dict(data)      # validates too
    assert RunResult.from_dict(res.to_dict()).to_dict() == res.to_dict()

The JSON holds the compute summary of the run but not the per-step compute times, so a rebuilt
result keeps the summary (:attr:`RunResult.compute`) and has an empty ``compute_s``.
:meth:`RunResult.summary` gives the figures of a run as one flat row (the benchmark's columns).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twosr_mpc.config.tasks import Task, TaskError
from twosr_mpc.errors import InputError, short_repr
from twosr_mpc.model.thermal import MELT_EPS

__all__ = ["ComputeStats", "RunResult", "SEGMENT_STATES", "SUMMARY_KEYS", "as_result",
           "validate"]

#: The states a segment can be in (``RunResult.stiffness``).
SEGMENT_STATES = ("rigid", "soft", "transitioning")

#: The keys of :meth:`RunResult.summary`, in order.
SUMMARY_KEYS = (
    "task", "planner", "model", "plant", "success", "status", "task_time_s", "switches",
    "heater_energy_j", "heater_switches", "heater_switches_max", "part_molten_moves",
    "final_position_m", "final_orientation_rad", "final_curvature_per_m",
    "estimate_final_position_m", "estimate_final_orientation_rad",
    "estimate_final_curvature_per_m", "estimate_within_3_sigma_min", "compute_p50_s",
    "compute_p95_s", "compute_max_s", "wall_s", "planner_status", "compute_p999_s",
    "realtime", "deadline_misses", "deadline_miss_run_max", "plan_age_p50_s", "plan_age_max_s",
    "modes_latency_max_s", "motion_latency_max_s", "compute_steps",
)

#: Top-level keys of the JSON, in the order :meth:`RunResult.to_dict` writes them.
_TOP_KEYS = ("success", "status", "planner", "model", "plant", "robot", "task", "task_time_s",
             "stiffness_switches", "mode_sequence", "final_error", "heater_energy_j",
             "heater_switches", "skid_m", "true_robot", "saturated_steps", "planner_status",
             "compute", "trajectory")
_STRING_KEYS = ("status", "planner", "model", "plant", "robot")
_TASK_KEYS = ("name", "start", "target")
_FINAL_ERROR_KEYS = ("position_m", "orientation_rad", "curvature_per_m")
_COMPUTE_KEYS = ("total_s", "steps", "per_step_p50_s", "per_step_p95_s", "max_s")
#: The coordinates of ``estimate_within_3_sigma``.
_Q_KEYS = ("x_m", "y_m", "phi_rad", "kappa1_per_m", "kappa2_per_m")
#: The parts of ``estimation`` (each a dict of :data:`_FINAL_ERROR_KEYS`).
_ESTIMATION_PARTS = ("rms", "final")
#: The trajectory's keys other than the plant's telemetry.
_TRAJECTORY_KEYS = ("t", "q", "sigma", "stiffness", "v", "wheel_speed_rad_s")
#: Widths of the telemetry the thermal plant records (any other telemetry: any width).
_TELEMETRY_WIDTHS = {"temperature_c": 2, "measured_c": 2, "melt_fraction": 2,
                     "melt_min": 2, "melt_max": 2, "heater_current_a": 2,
                     "setpoint_c": 2}


@dataclass(frozen=True)
class ComputeStats:
    """The compute time of a run's control steps (the estimator's update and the controller's
    step; a controller's jobs on a :mod:`worker <twosr_mpc.loop.worker>` are not in them): total,
    count, per-step p50, p95, p99.9 and max (s; 0 when there was no step), and, for a run whose
    compute was charged in simulated time (:func:`~twosr_mpc.loop.simulator.run` with
    ``realtime``), the control ticks on which no fresh command was ready and the longest run of
    them in a row (0 otherwise).

    ``plan_age_*`` summarise the age of the plan each command was sampled from (from the
    estimate the plan was computed from to when the command acts, s), over the steps whose
    controller reported one (0 when none did); ``lanes`` the jobs of each worker lane
    (:func:`~twosr_mpc.loop.worker.lane_summary`; empty when the controller ran none).
    """

    total_s: float
    steps: int
    per_step_p50_s: float
    per_step_p95_s: float
    max_s: float
    per_step_p999_s: float = 0.0
    realtime: bool = False
    deadline_misses: int = 0
    deadline_miss_run_max: int = 0
    plan_age_p50_s: float = 0.0
    plan_age_p95_s: float = 0.0
    plan_age_max_s: float = 0.0
    lanes: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    @classmethod
    def of(cls, compute_s: np.ndarray, realtime: bool = False, deadline_misses: int = 0,
           deadline_miss_run_max: int = 0, plan_age_s: np.ndarray | None = None,
           lanes: Mapping[str, Mapping[str, Any]] | None = None) -> ComputeStats:
        """The summary of per-step compute times (and of the deadline misses counted, the plan
        ages and the worker's lanes)."""
        c = np.asarray(compute_s, dtype=float)
        a = np.zeros(0) if plan_age_s is None else np.asarray(plan_age_s, dtype=float)

        def pct(x: np.ndarray, p: float) -> float:
            return float(np.percentile(x, p)) if x.size else 0.0

        return cls(total_s=float(np.sum(c)) if c.size else 0.0, steps=int(c.size),
                   per_step_p50_s=pct(c, 50), per_step_p95_s=pct(c, 95),
                   max_s=float(np.max(c)) if c.size else 0.0, per_step_p999_s=pct(c, 99.9),
                   realtime=bool(realtime), deadline_misses=int(deadline_misses),
                   deadline_miss_run_max=int(deadline_miss_run_max),
                   plan_age_p50_s=pct(a, 50), plan_age_p95_s=pct(a, 95),
                   plan_age_max_s=float(np.max(a)) if a.size else 0.0,
                   lanes={k: dict(v) for k, v in (lanes or {}).items()})

    def as_dict(self) -> dict[str, Any]:
        """The ``compute`` object of the JSON (without ``wall_s``, which the result adds)."""
        return {"total_s": self.total_s, "steps": self.steps,
                "per_step_p50_s": self.per_step_p50_s, "per_step_p95_s": self.per_step_p95_s,
                "max_s": self.max_s, "per_step_p999_s": self.per_step_p999_s,
                "realtime": self.realtime, "deadline_misses": self.deadline_misses,
                "deadline_miss_run_max": self.deadline_miss_run_max,
                "plan_age_p50_s": self.plan_age_p50_s, "plan_age_p95_s": self.plan_age_p95_s,
                "plan_age_max_s": self.plan_age_max_s,
                "lanes": {k: dict(v) for k, v in self.lanes.items()}}

    def lane_latency_max_s(self, lane: str) -> float | None:
        """The longest latency of a job of ``lane`` (s), None when the lane ran none."""
        entry = self.lanes.get(lane)
        return None if entry is None else float(entry["latency_max_s"])


def _shares_from(d: Mapping[str, Any] | None) -> tuple[float, float, float, float, float] | None:
    if d is None:
        return None
    x, y, phi, k1, k2 = (float(d[k]) for k in _Q_KEYS)
    return (x, y, phi, k1, k2)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass
class RunResult:
    """Everything one closed-loop task produced.

    Arrays are sampled at the control period; sample k holds the state at ``t[k]`` and the input
    applied from ``t[k]`` to ``t[k+1]`` (zero on the last sample). ``sigma[k]`` is 1 for a segment
    that is not rigid (soft or transitioning) and ``stiffness[k]`` names the state.

    ``wall_s`` is the wall-clock time of the run when whoever ran it measured it (the command
    line and the benchmark do); ``stored_compute`` is the compute summary of a result rebuilt
    from its JSON (:meth:`from_dict`), which does not hold the per-step times: None means
    "summarise ``compute_s``".

    Under the camera, ``estimated_final_error`` is the estimate's task error at the end,
    ``estimation`` the estimate's error against the truth (RMS over the run and at its end) and
    ``estimate_within_3_sigma`` the share of the steps, per coordinate (x, y, heading, each
    curvature), at which the truth lay within three standard deviations of the estimate (None
    when the configuration is measured exactly).

    ``realtime`` says that the run charged each controller step's compute in simulated time
    (:func:`~twosr_mpc.loop.simulator.run`); ``deadline_misses`` then counts the control ticks
    on which no fresh command was ready and ``deadline_miss_run_max`` the longest run of them
    in a row.
    """

    task: Task
    planner: str
    model: str
    plant: str
    robot_name: str
    status: str
    success: bool
    task_time_s: float
    t: np.ndarray
    q: np.ndarray
    stiffness: list[tuple[str, str]]
    v: np.ndarray
    wheel_speed_rad_s: np.ndarray
    compute_s: np.ndarray
    telemetry: dict[str, np.ndarray] = field(default_factory=dict)
    saturated_steps: int = 0
    heater_energy_j: float = 0.0
    heater_switches: tuple[int, int] = (0, 0)
    skid_m: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    true_robot: dict[str, Any] = field(default_factory=dict)
    planner_status: dict[str, int] = field(default_factory=dict)
    final_error: TaskError = field(default_factory=lambda: TaskError(math.nan, math.nan, math.nan))
    wall_s: float | None = None
    stored_compute: ComputeStats | None = None
    sensors: str = "ideal"
    estimated_final_error: TaskError | None = None
    estimation: dict[str, dict[str, float]] | None = None
    estimate_within_3_sigma: tuple[float, float, float, float, float] | None = None
    realtime: bool = False
    deadline_misses: int = 0
    deadline_miss_run_max: int = 0
    plan_age_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lanes: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def sigma(self) -> np.ndarray:
        """(n, 2) ints: 1 where a segment is not rigid."""
        return np.array([[int(s != "rigid") for s in pair] for pair in self.stiffness],
                        dtype=int).reshape(-1, 2)

    @property
    def mode_sequence(self) -> list[list[int]]:
        """The stiffness phases in order (1 = not rigid), consecutive repeats merged."""
        return _mode_sequence(self.sigma.tolist())

    @property
    def stiffness_switches(self) -> int:
        """How many times a segment left or regained the rigid state."""
        sig = self.sigma
        return int(np.sum(np.abs(np.diff(sig, axis=0)))) if len(sig) > 1 else 0

    @property
    def part_molten_moves(self) -> int:
        """Steps that changed a curvature or the body pose while a segment was part-molten:
        its least molten part above ``MELT_EPS`` and its most molten below ``1 - MELT_EPS`` at
        the step's start (the plant's truth, telemetry ``melt_min`` / ``melt_max``; 0 when the
        plant records none). The plant's rule makes this 0."""
        low, high = self.telemetry.get("melt_min"), self.telemetry.get("melt_max")
        if low is None or high is None or len(self.q) < 2:
            return 0
        eps = MELT_EPS
        part = np.any((high[:-1] > eps) & (low[:-1] < 1.0 - eps), axis=1)
        moved = np.any(self.q[1:] != self.q[:-1], axis=1)
        return int(np.sum(part & moved))

    @property
    def compute(self) -> ComputeStats:
        """The compute summary: :attr:`stored_compute`, else that of ``compute_s``."""
        return self.stored_compute if self.stored_compute is not None else ComputeStats.of(
            self.compute_s, self.realtime, self.deadline_misses, self.deadline_miss_run_max,
            self.plan_age_s, self.lanes)

    def to_dict(self) -> dict:
        """A JSON-ready dict (the ``solve --json`` output; :func:`fileio.write_json` turns the
        NaN task time of a run that failed into null)."""
        compute = self.compute.as_dict()
        if self.wall_s is not None:
            compute["wall_s"] = self.wall_s
        traj = {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "sigma": self.sigma.tolist(),
            "stiffness": [list(s) for s in self.stiffness],
            "v": self.v.tolist(),
            "wheel_speed_rad_s": self.wheel_speed_rad_s.tolist(),
        }
        traj.update({k: v.tolist() for k, v in self.telemetry.items()})
        return {
            "success": self.success,
            "status": self.status,
            "planner": self.planner,
            "model": self.model,
            "plant": self.plant,
            "robot": self.robot_name,
            "task": {"name": self.task.name, "start": list(self.task.start),
                     "target": list(self.task.target)},
            "task_time_s": self.task_time_s,
            "stiffness_switches": self.stiffness_switches,
            "mode_sequence": self.mode_sequence,
            "final_error": self.final_error.as_dict(),
            "heater_energy_j": self.heater_energy_j,
            "heater_switches": list(self.heater_switches),
            "skid_m": list(self.skid_m),
            "true_robot": dict(self.true_robot),
            "saturated_steps": self.saturated_steps,
            "planner_status": dict(self.planner_status),
            "compute": compute,
            "sensors": self.sensors,
            "estimated_final_error": (None if self.estimated_final_error is None
                                      else self.estimated_final_error.as_dict()),
            "estimation": None if self.estimation is None else {
                part: dict(values) for part, values in self.estimation.items()},
            "estimate_within_3_sigma": None if self.estimate_within_3_sigma is None else dict(
                zip(_Q_KEYS, self.estimate_within_3_sigma, strict=True)),
            "trajectory": traj,
        }

    @classmethod
    def from_dict(cls, data: Any) -> RunResult:
        """Rebuild a result from its JSON dict (:meth:`to_dict`, or a ``solve --json`` file read
        back), after :func:`validate`; ``compute_s`` is empty and the compute summary is the
        stored one. The task gets no tolerance overrides (the JSON does not hold them).

        Raises
        ------
        InputError
            When ``data`` is not a valid result (see :func:`validate`).
        """
        validate(data)
        task, traj, comp, err = data["task"], data["trajectory"], data["compute"], \
            data["final_error"]
        telemetry = {k: _floats(v) for k, v in traj.items() if k not in _TRAJECTORY_KEYS}
        return cls(
            task=Task(str(task["name"]), tuple(float(x) for x in task["start"]),
                      tuple(float(x) for x in task["target"])),
            planner=data["planner"],
            model=data["model"],
            plant=data["plant"],
            robot_name=data["robot"],
            status=data["status"],
            success=bool(data["success"]),
            task_time_s=_float_or_nan(data["task_time_s"]),
            t=_floats(traj["t"]),
            q=_floats(traj["q"]),
            stiffness=[(str(a), str(b)) for a, b in traj["stiffness"]],
            v=_floats(traj["v"]),
            wheel_speed_rad_s=_floats(traj["wheel_speed_rad_s"]),
            compute_s=np.zeros(0),
            telemetry=telemetry,
            saturated_steps=int(data["saturated_steps"]),
            heater_energy_j=float(data["heater_energy_j"]),
            heater_switches=(int(data["heater_switches"][0]), int(data["heater_switches"][1])),
            skid_m=tuple(float(d) for d in data["skid_m"]),  # type: ignore[arg-type]
            true_robot=dict(data["true_robot"]),
            planner_status={str(k): int(v) for k, v in data["planner_status"].items()},
            final_error=TaskError(*(_float_or_nan(err[k]) for k in _FINAL_ERROR_KEYS)),
            wall_s=None if comp.get("wall_s") is None else float(comp["wall_s"]),
            sensors=str(data.get("sensors", "ideal")),
            estimated_final_error=None if data.get("estimated_final_error") is None else
            TaskError(*(_float_or_nan(data["estimated_final_error"][k])
                        for k in _FINAL_ERROR_KEYS)),
            estimation=None if data.get("estimation") is None else {
                part: {k: float(data["estimation"][part][k]) for k in _FINAL_ERROR_KEYS}
                for part in _ESTIMATION_PARTS},
            estimate_within_3_sigma=_shares_from(data.get("estimate_within_3_sigma")),
            stored_compute=ComputeStats(
                total_s=float(comp["total_s"]), steps=int(comp["steps"]),
                per_step_p50_s=float(comp["per_step_p50_s"]),
                per_step_p95_s=float(comp["per_step_p95_s"]), max_s=float(comp["max_s"]),
                per_step_p999_s=float(comp.get("per_step_p999_s", comp["max_s"])),
                realtime=bool(comp.get("realtime", False)),
                deadline_misses=int(comp.get("deadline_misses", 0)),
                deadline_miss_run_max=int(comp.get("deadline_miss_run_max", 0)),
                plan_age_p50_s=float(comp.get("plan_age_p50_s", 0.0)),
                plan_age_p95_s=float(comp.get("plan_age_p95_s", 0.0)),
                plan_age_max_s=float(comp.get("plan_age_max_s", 0.0)),
                lanes={str(k): dict(v) for k, v in comp.get("lanes", {}).items()}),
            realtime=bool(comp.get("realtime", False)),
            deadline_misses=int(comp.get("deadline_misses", 0)),
            deadline_miss_run_max=int(comp.get("deadline_miss_run_max", 0)),
        )

    def summary(self) -> dict[str, Any]:
        """The run's figures as one flat row, keys :data:`SUMMARY_KEYS`: ``task_time_s`` is None
        when the task was not reached, a non-finite final error None, ``wall_s`` None when not
        measured; ``switches`` is :attr:`stiffness_switches`, ``heater_switches`` the two
        heaters' switches together and ``heater_switches_max`` the most of one heater's;
        ``estimate_final_*`` the estimate's errors against the truth at the end
        (``estimation["final"]``), ``estimate_within_3_sigma_min`` the smallest of
        :attr:`estimate_within_3_sigma` (None with the exact configuration); ``compute_*`` the
        per-step p50, p95, max and p99.9 of :attr:`compute`; ``realtime`` and the deadline
        misses as the run counted them (:class:`ComputeStats`)."""
        e = self.final_error
        c = self.compute
        est = None if self.estimation is None else self.estimation["final"]
        return {
            "task": self.task.name, "planner": self.planner, "model": self.model,
            "plant": self.plant, "success": bool(self.success), "status": self.status,
            "task_time_s": float(self.task_time_s) if self.success else None,
            "switches": self.stiffness_switches, "heater_energy_j": float(self.heater_energy_j),
            "heater_switches": int(sum(self.heater_switches)),
            "heater_switches_max": int(max(self.heater_switches)),
            "part_molten_moves": self.part_molten_moves,
            "final_position_m": _finite_or_none(e.position_m),
            "final_orientation_rad": _finite_or_none(e.orientation_rad),
            "final_curvature_per_m": _finite_or_none(e.curvature_per_m),
            **{f"estimate_final_{k}": None if est is None else _finite_or_none(est[k])
               for k in _FINAL_ERROR_KEYS},
            "estimate_within_3_sigma_min": (None if self.estimate_within_3_sigma is None
                                            else min(self.estimate_within_3_sigma)),
            "compute_p50_s": c.per_step_p50_s, "compute_p95_s": c.per_step_p95_s,
            "compute_max_s": c.max_s, "wall_s": self.wall_s,
            "planner_status": dict(self.planner_status), "compute_p999_s": c.per_step_p999_s,
            "realtime": c.realtime, "deadline_misses": c.deadline_misses,
            "deadline_miss_run_max": c.deadline_miss_run_max,
            "plan_age_p50_s": c.plan_age_p50_s, "plan_age_max_s": c.plan_age_max_s,
            "modes_latency_max_s": c.lane_latency_max_s("modes"),
            "motion_latency_max_s": c.lane_latency_max_s("motion"),
            "compute_steps": c.steps,
        }


def as_result(result: Any) -> RunResult:
    """``result`` as a RunResult: a RunResult (checked through its :meth:`~RunResult.to_dict`)
    or a result's JSON dict (:meth:`RunResult.from_dict`).

    Raises
    ------
    InputError
        When it is neither, or does not pass :func:`validate`.
    """
    if isinstance(result, RunResult):
        validate(result.to_dict())
        return result
    if not isinstance(result, Mapping):
        raise InputError(f"result must be a mapping or a RunResult, got {type(result).__name__}")
    return RunResult.from_dict(result)


# --------------------------------------------------------------------------------------------
# The schema
# --------------------------------------------------------------------------------------------


def _mode_sequence(sigma: list[list[int]]) -> list[list[int]]:
    phases: list[list[int]] = []
    for s in sigma:
        if not phases or phases[-1] != s:
            phases.append([int(s[0]), int(s[1])])
    return phases


def _floats(value: Any) -> np.ndarray:
    """A validated JSON array as floats (null -> NaN)."""
    return np.asarray(value, dtype=float)


def _float_or_nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def _keys(parent: Any, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(parent, Mapping):
        raise InputError(f"{where} must be an object, got {type(parent).__name__}")
    missing = [k for k in keys if k not in parent]
    if missing:
        raise InputError(f"{where} has no {', '.join(repr(k) for k in missing)}")


def _number(value: Any, what: str, *, nullable: bool = False) -> None:
    """A finite number >= 0 (or null / NaN, when nullable)."""
    if nullable and (value is None or (_is_real(value) and math.isnan(float(value)))):
        return
    ok = _is_real(value)
    try:
        ok = ok and math.isfinite(float(value)) and float(value) >= 0.0
    except OverflowError:
        ok = False
    if not ok:
        raise InputError(f"{what} must be a finite number >= 0{' or null' if nullable else ''}, "
                         f"got {short_repr(value)}")


def _count(value: Any, what: str) -> None:
    if not (_is_int(value) and value >= 0):
        raise InputError(f"{what} must be an integer >= 0, got {short_repr(value)}")


def _array(value: Any, what: str, tail: tuple[int, ...] | None, n: int | None = None
           ) -> np.ndarray:
    """``value`` as a finite float array of shape ``(n, *tail)`` (any number of rows when n is
    None; any shape of at least one axis when tail is None)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged
        raise InputError(f"{what} must be a rectangular array of numbers") from None
    if raw.dtype.kind == "O" and not any(isinstance(x, (str, bytes, bool, np.bool_))
                                         for x in raw.flat):
        try:
            raw = raw.astype(float)  # null -> NaN, refused below
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{what} must be a rectangular array of numbers") from None
    if raw.dtype.kind not in "iuf":
        raise InputError(f"{what} must be a rectangular array of numbers")
    arr = raw.astype(float)
    if tail is None:
        if arr.ndim == 0:
            raise InputError(f"{what} must be an array of one value per sample, got a scalar")
    elif arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
        want = "(" + ", ".join(["n", *(str(w) for w in tail)]) + (",)" if not tail else ")")
        raise InputError(f"{what} must have shape {want}, got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(f"{what} has {arr.shape[0]} samples, t has {n}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be finite")
    return arr


def _validate_trajectory(traj: Any) -> list[list[int]]:
    """Check the trajectory; return its sigma as lists."""
    _keys(traj, _TRAJECTORY_KEYS, "trajectory")
    t = _array(traj["t"], "trajectory t", ())
    n = t.shape[0]
    if n == 0:
        raise InputError("the trajectory is empty")
    if np.any(np.diff(t) < 0.0):
        raise InputError("trajectory t must be non-decreasing")
    _array(traj["q"], "trajectory q", (5,), n)
    sigma = _array(traj["sigma"], "trajectory sigma", (2,), n)
    if not np.all((sigma == 0.0) | (sigma == 1.0)):
        raise InputError("trajectory sigma must hold only 0 (rigid) and 1 (soft)")
    raw = traj["stiffness"]
    ok = isinstance(raw, (list, tuple)) and len(raw) == n and all(
        isinstance(p, (list, tuple)) and len(p) == 2
        and all(isinstance(s, str) and s in SEGMENT_STATES for s in p) for p in raw)
    if not ok:
        raise InputError(f"trajectory stiffness must be {n} pairs of "
                         f"{', '.join(SEGMENT_STATES)}")
    for k, (pair, sig) in enumerate(zip(raw, sigma.tolist(), strict=True)):
        if [int(s != "rigid") for s in pair] != sig:
            raise InputError(f"trajectory sigma {[int(x) for x in sig]} at sample {k} does not "
                             f"match its stiffness {list(pair)} (1: not rigid)")
    _array(traj["v"], "trajectory v", (5,), n)
    _array(traj["wheel_speed_rad_s"], "trajectory wheel_speed_rad_s", (4,), n)
    for key, value in traj.items():
        if key not in _TRAJECTORY_KEYS:
            width = _TELEMETRY_WIDTHS.get(str(key))
            _array(value, f"trajectory {key}", None if width is None else (width,), n)
    return sigma.astype(int).tolist()


def validate(data: Any) -> None:
    """Check a result's JSON dict (:meth:`RunResult.to_dict`, or a ``solve --json`` file read
    back): every key, the types, the shapes and lengths of the trajectory's arrays (``t`` (n,)
    non-decreasing with n >= 1, ``q`` (n, 5), ``sigma`` (n, 2) of 0/1 matching ``stiffness``,
    n pairs of :data:`SEGMENT_STATES`, ``v`` (n, 5), ``wheel_speed_rad_s`` (n, 4), every other
    key the plant's telemetry of n rows, all finite), the derived ``mode_sequence`` and
    ``stiffness_switches``, and a task time that is a number when the task was reached and null
    when not. Keys it does not know outside the trajectory are ignored.

    Raises
    ------
    InputError
        Naming the first problem found, in one line.
    """
    if not isinstance(data, Mapping):
        raise InputError(f"result must be a mapping, got {type(data).__name__}")
    _keys(data, _TOP_KEYS, "result")
    if not isinstance(data["success"], (bool, np.bool_)):
        raise InputError(f"result success must be true or false, got "
                         f"{short_repr(data['success'])}")
    for key in _STRING_KEYS:
        if not isinstance(data[key], str):
            raise InputError(f"result {key} must be a string, got {short_repr(data[key])}")
    task = data["task"]
    _keys(task, _TASK_KEYS, "result['task']")
    if not isinstance(task["name"], str):
        raise InputError(f"task name must be a string, got {short_repr(task['name'])}")
    for key in ("start", "target"):
        arr = _array(task[key], f"task {key}", ())
        if arr.shape != (5,):
            raise InputError(f"task {key} must be 5 numbers, got {arr.size}")
    sigma = _validate_trajectory(data["trajectory"])
    if data["mode_sequence"] != _mode_sequence(sigma):
        raise InputError("result mode_sequence does not match the trajectory's stiffness")
    switches = data["stiffness_switches"]
    _count(switches, "result stiffness_switches")
    if switches != int(np.sum(np.abs(np.diff(np.asarray(sigma), axis=0)))):
        raise InputError("result stiffness_switches does not match the trajectory's stiffness")
    if data["success"]:
        _number(data["task_time_s"], "result task_time_s (the task was reached)")
    elif not (data["task_time_s"] is None or (_is_real(data["task_time_s"])
                                              and math.isnan(float(data["task_time_s"])))):
        raise InputError(f"result task_time_s must be null when the task was not reached, "
                         f"got {short_repr(data['task_time_s'])}")
    err = data["final_error"]
    _keys(err, _FINAL_ERROR_KEYS, "result['final_error']")
    for key in _FINAL_ERROR_KEYS:
        _number(err[key], f"final_error {key}", nullable=True)
    # written since the camera (older results have none of these)
    if not isinstance(data.get("sensors", "ideal"), str):
        raise InputError(f"result sensors must be a string, got {short_repr(data['sensors'])}")
    est = data.get("estimated_final_error")
    if est is not None:
        _keys(est, _FINAL_ERROR_KEYS, "result['estimated_final_error']")
        for key in _FINAL_ERROR_KEYS:
            _number(est[key], f"estimated_final_error {key}", nullable=True)
    estimation = data.get("estimation")
    if estimation is not None:
        _keys(estimation, _ESTIMATION_PARTS, "result['estimation']")
        for part in _ESTIMATION_PARTS:
            _keys(estimation[part], _FINAL_ERROR_KEYS, f"result['estimation']['{part}']")
            for key in _FINAL_ERROR_KEYS:
                _number(estimation[part][key], f"estimation {part} {key}")
    inside = data.get("estimate_within_3_sigma")
    if inside is not None:
        _keys(inside, _Q_KEYS, "result['estimate_within_3_sigma']")
        for key in _Q_KEYS:
            _number(inside[key], f"estimate_within_3_sigma {key}")
            if not 0.0 <= float(inside[key]) <= 1.0:
                raise InputError(f"result estimate_within_3_sigma {key} must be a share in "
                                 f"[0, 1], got {inside[key]!r}")
    _number(data["heater_energy_j"], "result heater_energy_j")
    hs = data["heater_switches"]
    if not (isinstance(hs, (list, tuple)) and len(hs) == 2):
        raise InputError(f"result heater_switches must be 2 integers, got {short_repr(hs)}")
    for j, n in enumerate(hs):
        _count(n, f"result heater_switches[{j}]")
    skid = _array(data["skid_m"], "result skid_m", ())
    if skid.shape != (4,) or np.any(skid < 0):
        raise InputError(f"result skid_m must be 4 distances >= 0, got "
                         f"{short_repr(data['skid_m'])}")
    if not isinstance(data["true_robot"], Mapping):
        raise InputError(f"result true_robot must be a mapping, got "
                         f"{short_repr(data['true_robot'])}")
    _count(data["saturated_steps"], "result saturated_steps")
    status = data["planner_status"]
    if not isinstance(status, Mapping) or not all(
            isinstance(k, str) and _is_int(v) and v >= 0 for k, v in status.items()):
        raise InputError("result planner_status must map names to integers >= 0, got "
                         f"{short_repr(status)}")
    comp = data["compute"]
    _keys(comp, _COMPUTE_KEYS, "result['compute']")
    _count(comp["steps"], "compute steps")
    for key in ("total_s", "per_step_p50_s", "per_step_p95_s", "max_s"):
        _number(comp[key], f"compute {key}")
    if comp.get("wall_s") is not None:
        _number(comp["wall_s"], "compute wall_s")
    if "per_step_p999_s" in comp:  # older results have none of these
        _number(comp["per_step_p999_s"], "compute per_step_p999_s")
    if "realtime" in comp and not isinstance(comp["realtime"], bool):
        raise InputError(f"compute realtime must be true or false, got {comp['realtime']!r}")
    for key in ("deadline_misses", "deadline_miss_run_max"):
        if key in comp:
            _count(comp[key], f"compute {key}")
    for key in ("plan_age_p50_s", "plan_age_p95_s", "plan_age_max_s"):
        if key in comp:
            _number(comp[key], f"compute {key}")
    lanes = comp.get("lanes", {})
    if not isinstance(lanes, Mapping) or not all(
            isinstance(k, str) and isinstance(v, Mapping) and _is_real(v.get("latency_max_s"))
            for k, v in lanes.items()):
        raise InputError(f"compute lanes must map lane names to job summaries, got "
                         f"{short_repr(lanes)}")
