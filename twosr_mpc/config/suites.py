"""Task-suite files, the shipped suites and the lookup of a shipped task by name.

A suite file is TOML with an optional ``name`` and ``description`` and one ``[[task]]`` table
per task::

    [[task]]
    name = "paper-1"
    start = [0.26, 0.23, -0.3, 28.0, -16.0]     # x_m, y_m, phi_rad, kappa1_per_m, kappa2_per_m
    target = [0.24, 0.21, 0.5, 28.0, 3.0]
    # optional per-task overrides of the robot's tolerances:
    # tolerances = { position_m = 0.005 }

The paper's five pose-shape experiments ship as ``models/paper_tasks.toml``; the shipped suites
(:data:`DEFAULT_SUITE_FILES`) are in the package's ``config/data``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from twosr_mpc.config.params import MAX_MAGNITUDE, Robot, Tolerances, load_toml, parse_toml
from twosr_mpc.config.tasks import Task
from twosr_mpc.errors import ConfigError, InputError

__all__ = ["Suite", "load_suite", "suite_from_dict", "default_suites", "find_case",
           "DEFAULT_SUITE_FILES", "SUITE_GROUPS"]


#: The suites shipped with the package, in the order the bench runs them.
DEFAULT_SUITE_FILES = ("paper_tasks.toml", "random_tasks.toml", "uniform_tasks.toml",
                       "scenarios.toml")

#: The shipped suites by the prefixes of their task names (a bench row names its task, not its
#: suite): (group name, prefix or tuple of prefixes for ``str.startswith``).
SUITE_GROUPS = (("paper", "paper-"), ("random", "random-"), ("uniform", "uniform-"),
                ("scenarios", ("cylinder-", "cube-")))


@dataclass(frozen=True)
class Suite:
    """A named list of tasks."""

    name: str
    tasks: tuple[Task, ...]
    description: str = ""

    def get(self, name: str) -> Task:
        """The task called ``name``; :class:`~twosr_mpc.InputError` when the suite has none.

        Parameters
        ----------
        name : str
            The task's name.
        """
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
        raw = resources.files("twosr_mpc.config.data").joinpath(fname).read_bytes()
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
