"""The MPC on true robots that are not its model: the issue's figures from a sweep's rows.

A sweep (``benchmarks/true_robots.py``) runs each task on true robots sampled from the robot
file's ``[variation]`` table (the row's ``variation`` is the sample's seed) with the controller
keeping the robot file: the MPC, both greedy baselines, and the *oracle* (the MPC given the true
robot as its model, ``oracle`` true). :func:`true_robot_figures` reads off:

* the MPC's success and its runs that ended with ``max_time``;
* its runs over the heater-switch bound, :data:`HEATER_SWITCHES_PER_SEGMENT` switches of one
  heater (one heating cycle per segment, each switch one intended transition);
* its task time over the oracle's on the same true robot and task, median and largest;
* the share of pairs on which it was no slower than the faster greedy
  (:data:`~twosr_mpc.analysis.comparison.FASTER_GREEDY`);
* the steps, over every run, that moved the robot while a segment was part-molten.

::

    rows = read_rows("true-robots/runs.jsonl").values()
    print(targets_table(rows, load_robot()))
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from twosr_mpc.analysis.comparison import (
    FASTER_GREEDY,
    SLOWER_SLACK_S,
    baseline_row,
    pair_runs,
)
from twosr_mpc.config.params import Robot
from twosr_mpc.config.variation import sample_robot, variation_values

__all__ = ["HEATER_SWITCHES_PER_SEGMENT", "TrueRobotFigures", "true_robot_figures",
           "targets_table", "per_robot_table"]

#: The MPC's heater-switch bound per segment per task.
HEATER_SWITCHES_PER_SEGMENT = 2

Row = Mapping[str, Any]


@dataclass(frozen=True)
class TrueRobotFigures:
    """The issue's figures of a sampled-robot sweep (see the module docstring).

    Attributes
    ----------
    mpc_runs, reached, max_time, over_switches : int
        The MPC's runs (not the oracle's), those that reached, those that ended with
        ``max_time`` and those with more than the bound's switches of one heater.
    oracle_ratios : tuple of float
        The MPC's task time over the oracle's, per (robot, task) where both reached.
    no_slower, paired : int
        Pairs with a faster-greedy run that reached, and of those the ones the MPC reached no
        slower.
    part_molten_moves : int
        Steps of all runs that moved the robot while a segment was part-molten.
    not_reached : tuple of str
        Each run that did not reach, described.
    """

    mpc_runs: int
    reached: int
    max_time: int
    over_switches: int
    oracle_ratios: tuple[float, ...]
    no_slower: int
    paired: int
    part_molten_moves: int
    not_reached: tuple[str, ...]

    @property
    def ratio_median(self) -> float | None:
        """Median of :attr:`oracle_ratios` (None without any)."""
        return statistics.median(self.oracle_ratios) if self.oracle_ratios else None

    @property
    def ratio_max(self) -> float | None:
        """Largest of :attr:`oracle_ratios` (None without any)."""
        return max(self.oracle_ratios) if self.oracle_ratios else None

    @property
    def no_slower_share(self) -> float | None:
        """``no_slower / paired`` (None without pairs)."""
        return self.no_slower / self.paired if self.paired else None


def _over(row: Row) -> bool:
    """Whether a run switched one heater more often than the bound (the sum of both against
    twice the bound in rows of earlier sweeps, which lack ``heater_switches_max``)."""
    most = row.get("heater_switches_max")
    if most is not None:
        return int(most) > HEATER_SWITCHES_PER_SEGMENT
    total = row.get("heater_switches")
    return total is not None and int(total) > 2 * HEATER_SWITCHES_PER_SEGMENT


def _pairs(rows: list[Row]) -> list[tuple[Row, Row | None, Row | None]]:
    """Per (true robot, task, ...): the MPC's row, the oracle's on the same robot and task, and
    the faster greedy's (None where it did not run)."""
    oracle = {key: by_planner["mpc"] for key, by_planner in
              pair_runs(r for r in rows if r.get("oracle")).items() if "mpc" in by_planner}
    out = []
    for key, by_planner in pair_runs(r for r in rows if not r.get("oracle")).items():
        m = by_planner.get("mpc")
        if m is not None:
            # the oracle's run differs only in its flag: same task, robot, seed and sensors
            out.append((m, oracle.get((*key[:5], True, *key[6:])),
                        baseline_row(by_planner, FASTER_GREEDY)))
    return out


def _reached(row: Row | None) -> bool:
    return row is not None and bool(row["success"])


def _ratio(a: Row, b: Row) -> float:
    return float(a["task_time_s"]) / float(b["task_time_s"])


def _no_slower(mpc: Row, baseline: Row) -> bool:
    return bool(mpc["success"]) and (
        float(mpc["task_time_s"]) <= float(baseline["task_time_s"]) + SLOWER_SLACK_S)


def true_robot_figures(rows: Iterable[Row]) -> TrueRobotFigures:
    """The figures of a sweep's rows (:func:`twosr_mpc.analysis.bench.read_rows`)."""
    rows = list(rows)
    mpc = [r for r in rows if r["planner"] == "mpc" and not r.get("oracle")]
    pairs = _pairs(rows)
    ratios = [_ratio(m, o) for m, o, _ in pairs if o is not None and _reached(m) and _reached(o)]
    with_greedy = [(m, g) for m, _, g in pairs if g is not None and _reached(g)]
    paired = len(with_greedy)
    no_slower = sum(int(_no_slower(m, g)) for m, g in with_greedy)
    failed = tuple(
        f"{r['task']} {r['planner']}{' oracle' if r.get('oracle') else ''} robot "
        f"{r['variation']} ({r['status']})" for r in rows if not r["success"])
    return TrueRobotFigures(
        mpc_runs=len(mpc), reached=sum(int(bool(r["success"])) for r in mpc),
        max_time=sum(int(r["status"] == "max_time") for r in mpc),
        over_switches=sum(int(_over(r)) for r in mpc), oracle_ratios=tuple(ratios),
        no_slower=no_slower, paired=paired,
        part_molten_moves=sum(int(r.get("part_molten_moves") or 0) for r in rows),
        not_reached=failed)


def _fmt(value: float | None, spec: str) -> str:
    return "—" if value is None else format(value, spec)


def targets_table(rows: Iterable[Row], robot: Robot | None = None) -> str:
    """The figures as Markdown, with :func:`per_robot_table` below them when ``robot`` (the
    controller's robot file, from which the true robots were sampled) is given."""
    rows = list(rows)
    f = true_robot_figures(rows)
    share = f.no_slower_share
    lines = [
        "| figure | value |", "|---|---|",
        f"| MPC runs (true robots × tasks) | {f.mpc_runs} |",
        f"| MPC success | {f.reached}/{f.mpc_runs} |",
        f"| MPC runs ending with max_time | {f.max_time} |",
        f"| MPC runs over {HEATER_SWITCHES_PER_SEGMENT} switches of one heater "
        f"| {f.over_switches} |",
        f"| MPC / oracle, median | {_fmt(f.ratio_median, '.3f')} |",
        f"| MPC / oracle, largest | {_fmt(f.ratio_max, '.3f')} |",
        f"| MPC no slower than the faster greedy | {f.no_slower}/{f.paired} "
        f"({_fmt(None if share is None else 100.0 * share, '.1f')} %) |",
        f"| steps moved while a segment was part-molten (all runs) | {f.part_molten_moves} |",
    ]
    if robot is not None:
        lines += ["", per_robot_table(rows, robot)]
    if f.not_reached:
        lines += ["", "Runs that did not reach: " + ", ".join(f.not_reached)]
    return "\n".join(lines) + "\n"


def per_robot_table(rows: Iterable[Row], robot: Robot) -> str:
    """Per true robot: how it differs from ``robot`` (the file it was sampled from), and the MPC
    against its oracle and against the faster greedy, as Markdown."""
    rows = list(rows)
    out = ["| robot | room (C) | coil R | latent heat | room loss | alloy mass | wheel radius "
           "| MPC / oracle, median (max) | MPC / faster greedy, median (max) | tasks |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for v in sorted({r["variation"] for r in rows if r.get("variation") is not None}):
        pairs = [(m, o, g) for m, o, g in _pairs([r for r in rows if r.get("variation") == v])
                 if _reached(m)]
        vs_oracle = [_ratio(m, o) for m, o, _ in pairs if o is not None and _reached(o)]
        vs_greedy = [_ratio(m, g) for m, _, g in pairs if g is not None and _reached(g)]
        if not vs_oracle:
            continue
        x = variation_values(sample_robot(robot, int(v)), robot)
        greedy = (f"{statistics.median(vs_greedy):.3f} ({max(vs_greedy):.3f})" if vs_greedy
                  else "—")
        out.append(
            f"| {v} | {x['ambient_c']:.1f} | {x['coil_resistance_ratio']:.3f} "
            f"| {x['latent_heat_ratio']:.3f} | {x['room_loss_ratio']:.3f} "
            f"| {x['alloy_mass_ratio']:.3f} | {x['wheel_radius_ratio']:.3f} "
            f"| {statistics.median(vs_oracle):.3f} ({max(vs_oracle):.3f}) "
            f"| {greedy} | {len(vs_oracle)} |")
    return "\n".join(out)
