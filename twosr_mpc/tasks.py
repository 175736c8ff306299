"""Pose-shape tasks (start -> target configuration) and task-suite files.

A suite file is TOML with an optional ``name`` and ``description`` and one ``[[task]]`` table
per task::

    [[task]]
    name = "paper-1"
    start = [0.26, 0.23, -0.3, 28.0, -16.0]     # x_m, y_m, phi_rad, kappa1_per_m, kappa2_per_m
    target = [0.24, 0.21, 0.5, 28.0, 3.0]
    # optional per-task overrides of the robot's tolerances:
    # tolerances = { position_m = 0.005 }

The paper's five pose-shape experiments ship as ``models/paper_tasks.toml``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, InputError
from .geometry import self_collision
from .modes import as_q
from .params import MAX_MAGNITUDE, Robot, Tolerances, load_toml, parse_toml

__all__ = [
    "Task",
    "Suite",
    "TaskError",
    "load_suite",
    "suite_from_dict",
    "default_suites",
    "find_case",
    "task_error",
    "wrap_angle",
    "task_configuration",
    "DEFAULT_SUITE_FILES",
    "MAX_POSITION_M",
    "MAX_HEADING_RAD",
]

DEFAULT_SUITE_FILES = ("paper_tasks.toml", "random_tasks.toml", "uniform_tasks.toml",
                       "scenarios.toml")

#: Largest |x|, |y| of a task's configuration (m): the paper's workspace is 0.3 m across; far
#: beyond this the planners' weighted error (1 / position tolerance) overflows.
MAX_POSITION_M = 1.0e3
#: Largest |phi| of a task's configuration (rad); headings are compared modulo 2 pi, and beyond
#: this a heading has lost the precision that its tolerance needs.
MAX_HEADING_RAD = 1.0e3


def task_configuration(q: object, robot: Robot, what: str = "q") -> np.ndarray:
    """Validate a start or target configuration: 5 finite numbers, curvatures within 2 pi / l,
    |x|, |y| <= :data:`MAX_POSITION_M` and |phi| <= :data:`MAX_HEADING_RAD`, and no two parts
    of the body through each other (:func:`~twosr_mpc.geometry.self_collision`: the LU blocks,
    a block and the other half's segment or links, the two segments)."""
    arr = as_q(q, robot.geometry, what)
    for i, name, limit, unit in ((0, "x", MAX_POSITION_M, "m"), (1, "y", MAX_POSITION_M, "m"),
                                 (2, "phi", MAX_HEADING_RAD, "rad")):
        if abs(arr[i]) > limit:
            raise InputError(f"{what}: {name} = {arr[i]:g} {unit} is beyond its limit "
                             f"|{name}| <= {limit:g} {unit}")
    hit = self_collision(arr, robot)
    if hit == "lu1/lu2":
        raise InputError(f"{what}: curvatures ({arr[3]:g}, {arr[4]:g}) 1/m make the two LUs "
                         "overlap")
    if hit is not None:
        a, b = hit.split("/")
        raise InputError(f"{what}: curvatures ({arr[3]:g}, {arr[4]:g}) 1/m make {a} and {b} "
                         "pass through each other")
    return arr


def wrap_angle(a: float | np.ndarray) -> Any:
    """Wrap an angle (or array of angles) into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def error_vector(q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``target - q`` with the heading difference wrapped into [-pi, pi): the error every
    planner steers by (weighted by ``robot.weights``)."""
    e = np.asarray(target, dtype=float) - np.asarray(q, dtype=float)
    e[2] = float(wrap_angle(e[2]))
    return e


@dataclass(frozen=True)
class TaskError:
    """How far a configuration is from a target, per kind of coordinate."""

    position_m: float
    orientation_rad: float
    curvature_per_m: float

    def within(self, tol: Tolerances) -> bool:
        """Whether every part is within its tolerance."""
        return (
            self.position_m <= tol.position_m
            and self.orientation_rad <= tol.orientation_rad
            and self.curvature_per_m <= tol.curvature_per_m
        )

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def task_error(q: np.ndarray, target: np.ndarray) -> TaskError:
    """Position error (Euclidean), heading error (wrapped) and the larger curvature error."""
    d = np.asarray(target, dtype=float) - np.asarray(q, dtype=float)
    return TaskError(
        position_m=float(math.hypot(d[0], d[1])),
        orientation_rad=float(abs(wrap_angle(d[2]))),
        curvature_per_m=float(max(abs(d[3]), abs(d[4]))),
    )


@dataclass(frozen=True)
class Task:
    """A pose-shape task: reach ``target`` from ``start`` and end with both segments rigid.

    ``tolerances`` overrides the robot's when given.
    """

    name: str
    start: tuple[float, ...]
    target: tuple[float, ...]
    tolerances: Tolerances | None = None

    @classmethod
    def from_arrays(
        cls, name: str, start: object, target: object, robot: Robot,
        tolerances: Tolerances | None = None,
    ) -> Task:
        """Validate start and target (see :func:`task_configuration`)."""
        s = task_configuration(start, robot, "start")
        t = task_configuration(target, robot, "target")
        return cls(name, tuple(float(x) for x in s), tuple(float(x) for x in t), tolerances)

    def tol(self, robot: Robot) -> Tolerances:
        """The tolerances in force for this task."""
        return self.tolerances if self.tolerances is not None else robot.tolerances

    @property
    def start_q(self) -> np.ndarray:
        return np.asarray(self.start, dtype=float)

    @property
    def target_q(self) -> np.ndarray:
        return np.asarray(self.target, dtype=float)


@dataclass(frozen=True)
class Suite:
    """A named list of tasks."""

    name: str
    tasks: tuple[Task, ...]
    description: str = ""

    def get(self, name: str) -> Task:
        for task in self.tasks:
            if task.name == name:
                return task
        raise InputError(f"no task {name!r} in suite {self.name!r}")


_TOL_KEYS = {f.name for f in dataclasses.fields(Tolerances)}


def _task_from_table(item: Any, index: int, robot: Robot, source: str) -> Task:
    where = f"{source}: task {index + 1}"
    if not isinstance(item, dict):
        raise ConfigError(f"{where} must be a table")
    unknown = sorted(set(item) - {"name", "start", "target", "tolerances"})
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}")
    name = item.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"{where}: 'name' must be a non-empty string")
    where = f"{source}: task {name!r}"
    for key in ("start", "target"):
        if key not in item:
            raise ConfigError(f"{where}: missing key {key!r}")
        value = item[key]
        if not isinstance(value, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
        ):
            raise ConfigError(f"{where}: {key!r} must be a list of 5 numbers")
    tol = None
    if "tolerances" in item:
        table = item["tolerances"]
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: 'tolerances' must be a table")
        bad = sorted(set(table) - _TOL_KEYS)
        if bad:
            raise ConfigError(f"{where}: unknown tolerance {bad[0]!r}")
        values = dataclasses.asdict(robot.tolerances)
        for key, value in table.items():
            # nan and inf fail the comparison; ints are compared exactly (no overflow)
            if (not isinstance(value, (int, float)) or isinstance(value, bool)
                    or not 0 < value <= MAX_MAGNITUDE):
                raise ConfigError(f"{where}: tolerance {key!r} must be a number > 0 and "
                                  f"<= {MAX_MAGNITUDE:g}")
            values[key] = float(value)
        tol = Tolerances(**values)
    try:
        return Task.from_arrays(name, item["start"], item["target"], robot, tol)
    except InputError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def suite_from_dict(data: dict[str, Any], robot: Robot, source: str = "suite") -> Suite:
    """Build and validate a :class:`Suite` from a parsed TOML table."""
    unknown = sorted(set(data) - {"name", "description", "task"})
    if unknown:
        raise ConfigError(f"{source}: unknown key {unknown[0]!r}")
    name = data.get("name", source)
    if not isinstance(name, str):
        raise ConfigError(f"{source}: 'name' must be a string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{source}: 'description' must be a string")
    items = data.get("task")
    if not isinstance(items, list) or not items:
        raise ConfigError(f"{source}: needs at least one [[task]] table")
    tasks = tuple(_task_from_table(item, i, robot, source) for i, item in enumerate(items))
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{source}: task name {dup[0]!r} appears more than once")
    return Suite(name, tasks, description)


def load_suite(path: str | Path, robot: Robot) -> Suite:
    """Load and validate a task-suite file (see the module docstring for the format)."""
    p = Path(path)
    return suite_from_dict(load_toml(p, "suite file"), robot, f"suite file {p.name}")


def default_suites(robot: Robot) -> list[Suite]:
    """The suites shipped in ``models/``."""
    out = []
    for fname in DEFAULT_SUITE_FILES:
        raw = resources.files("twosr_mpc.models").joinpath(fname).read_bytes()
        source = f"suite file {fname}"
        out.append(suite_from_dict(parse_toml(raw, source), robot, source))
    return out


_CASES_SHOWN = 8


def find_case(name: str, robot: Robot) -> Task:
    """A task of the shipped suites by name, e.g. ``"paper-3"``."""
    known = []
    for suite in default_suites(robot):
        for task in suite.tasks:
            if task.name == name:
                return task
            known.append(task.name)
    shown = ", ".join(known[:_CASES_SHOWN])
    more = f" and {len(known) - _CASES_SHOWN} more" if len(known) > _CASES_SHOWN else ""
    raise InputError(f"unknown case {name!r}: known cases are {shown}{more} "
                     f"(see {', '.join(DEFAULT_SUITE_FILES)})")


#: The workspace of the paper's experiments, from which random tasks are drawn.
WORKSPACE = {"x_m": (0.22, 0.30), "y_m": (0.19, 0.31), "phi_rad": (-1.0, 1.0),
             "kappa_per_m": (-40.0, 40.0)}


#: The mixes of :func:`random_tasks`.
RANDOM_MIXES = ("kinds", "uniform")


def random_tasks(robot: Robot, n: int, seed: int, prefix: str = "random",
                 mix: str = "kinds") -> list[Task]:
    """A seeded random set of pose-shape tasks.

    Parameters
    ----------
    robot : Robot
        The robot the tasks are validated against.
    n : int
        How many tasks.
    seed : int
        Seed of the generator: ``numpy.random.default_rng(seed)`` for the kinds mix and
        ``default_rng([seed, 1])`` (another stream of the same seed) for the uniform mix, so that
        the two suites of one seed share no task; the tasks are a pure function of ``n``,
        ``seed`` and ``mix``.
    prefix : str
        Task names are ``f"{prefix}-{i:03d}"``, from 1.
    mix : {"kinds", "uniform"}
        How the target curvatures are drawn (below).

    Distribution, mix="kinds": start and target positions uniform in the paper's workspace
    (:data:`WORKSPACE`: x in [0.22, 0.30] m, y in [0.19, 0.31] m, heading in [-1, 1] rad), start
    curvatures uniform in [-40, 40] 1/m; the tasks cycle through four kinds, so a quarter need no
    reshaping (target curvatures = start), a quarter reshape VSS1 only, a quarter VSS2 only and a
    quarter both, each reshaped target curvature uniform in [-40, 40] 1/m and at least 3 1/m from
    its start (so that it really needs reshaping).

    Distribution, mix="uniform": start and target configurations drawn independently and
    uniformly from the paper's workspace (:data:`WORKSPACE`: x in [0.22, 0.30] m, y in
    [0.19, 0.31] m, heading in [-1, 1] rad, both curvatures in [-40, 40] 1/m); a segment then
    keeps its curvature (within the 1 1/m tolerance) only by chance.
    """
    if n < 1:
        raise InputError(f"random_tasks needs n >= 1, got {n}")
    if mix not in RANDOM_MIXES:
        raise InputError(f"random_tasks: unknown mix {mix!r}; choose one of "
                         f"{', '.join(RANDOM_MIXES)}")
    rng = np.random.default_rng(seed if mix == "kinds" else [seed, 1])
    lo = np.array([WORKSPACE[k][0] for k in ("x_m", "y_m", "phi_rad")])
    hi = np.array([WORKSPACE[k][1] for k in ("x_m", "y_m", "phi_rad")])
    klo, khi = WORKSPACE["kappa_per_m"]
    out = []
    for i in range(n):
        start_pose, target_pose = rng.uniform(lo, hi), rng.uniform(lo, hi)
        k0 = rng.uniform(klo, khi, 2)
        if mix == "uniform":
            k1 = rng.uniform(klo, khi, 2)
        else:
            kind = i % 4  # 0 none, 1 VSS1, 2 VSS2, 3 both
            k1 = k0.copy()
            for j, needed in ((0, kind in (1, 3)), (1, kind in (2, 3))):
                if needed:
                    while abs(k1[j] - k0[j]) < 3.0:
                        k1[j] = rng.uniform(klo, khi)
        out.append(Task.from_arrays(f"{prefix}-{i + 1:03d}", np.r_[start_pose, k0],
                                    np.r_[target_pose, k1], robot))
    return out
