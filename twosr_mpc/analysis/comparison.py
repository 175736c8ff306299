"""The MPC against the greedy baselines, paired by run, from the rows of a bench sweep.

Two greedy planners are baselines (:data:`~twosr_mpc.controllers.GREEDY_PLANNERS`): the paper's
Algorithm 1 (``greedy``) and its weighted variant (``greedy-weighted``). Each is faster on some
tasks and slower on others, so the headline baseline is :data:`FASTER_GREEDY`: on every task
(and seed, model and slip) the faster of the two that reached it. A run of the MPC is paired with
the baseline's run of the same task, seed, model and slip.

::

    rows = read_rows("bench-out/runs.jsonl")
    print(comparison_table(rows))
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from twosr_mpc.config.suites import SUITE_GROUPS
from twosr_mpc.controllers import GREEDY_PLANNERS

__all__ = ["BASELINES", "Comparison", "FASTER_GREEDY", "baseline_row", "compare",
           "comparison_table", "faster_greedy_rows", "pair_runs"]

#: The name of the per-task faster greedy baseline.
FASTER_GREEDY = "faster greedy"
#: The baselines the MPC is compared with: the per-task faster greedy, then each alone.
BASELINES = (FASTER_GREEDY, *GREEDY_PLANNERS)

#: Slack (s) below which the MPC counts as no slower than the baseline (floating point).
SLOWER_SLACK_S = 1e-6

Key = tuple[str, Any, str, float, Any, bool, str, bool]


def _key(row: Mapping[str, Any]) -> Key:
    """A run's pairing key: task, seed, model, slip, true robot (variation), whether the
    controller had the true robot (oracle), the sensors (rows of earlier sweeps: ideal) and
    whether compute was charged (earlier sweeps: free)."""
    return (row["task"], row["seed"], row.get("model", ""), row.get("slip", 0.0),
            row.get("variation"), bool(row.get("oracle", False)),
            str(row.get("sensors") or "ideal"), bool(row.get("realtime", False)))


def pair_runs(rows: Iterable[Mapping[str, Any]]) -> dict[Key, dict[str, Mapping[str, Any]]]:
    """The rows by (task, seed, model, slip, variation, oracle, sensors, realtime), then by
    planner."""
    pairs: dict[Key, dict[str, Mapping[str, Any]]] = {}
    for r in rows:
        pairs.setdefault(_key(r), {})[r["planner"]] = r
    return pairs


def baseline_row(runs: Mapping[str, Mapping[str, Any]], baseline: str
                 ) -> Mapping[str, Any] | None:
    """The baseline's row among one key's runs (by planner), or None when it did not run.

    For :data:`FASTER_GREEDY`: the greedy planner that reached the target soonest; when none of
    those that ran reached it, Algorithm 1's row (else the first that ran), a failure.
    """
    if baseline != FASTER_GREEDY:
        return runs.get(baseline)
    ran = [runs[p] for p in GREEDY_PLANNERS if p in runs]
    reached = [r for r in ran if r.get("success")]
    if reached:
        return min(reached, key=lambda r: float(r["task_time_s"]))
    return ran[0] if ran else None


def faster_greedy_rows(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, seed, model, slip) that a greedy planner ran: the
    :data:`FASTER_GREEDY` baseline's, a copy of the chosen planner's row with ``planner`` set to
    :data:`FASTER_GREEDY` and ``baseline_planner`` to the planner chosen."""
    out = []
    for runs in pair_runs(rows).values():
        row = baseline_row(runs, FASTER_GREEDY)
        if row is not None:
            out.append({**row, "planner": FASTER_GREEDY, "baseline_planner": row["planner"]})
    return out


@dataclass(frozen=True)
class Comparison:
    """The MPC against one baseline on one group of tasks.

    Attributes
    ----------
    group : str
        The group's name (e.g. ``"paper"``).
    baseline : str
        A name of :data:`BASELINES`.
    pairs : int
        Runs of the MPC with a baseline run of the same task, seed, model and slip.
    mpc_success, baseline_success : float
        Fraction of those pairs in which each reached the target.
    slower : tuple of str
        Tasks on which the MPC took longer than the baseline (both reached).
    mean_saving : float or None
        Mean of ``1 - t_mpc / t_baseline`` over the pairs where both reached.
    more_switches : int
        Pairs (both reached) in which the MPC switched stiffness more often.
    baseline_mean_s : float or None
        The baseline's mean task time over the pairs where both reached.
    """

    group: str
    baseline: str
    pairs: int
    mpc_success: float
    baseline_success: float
    slower: tuple[str, ...]
    mean_saving: float | None
    more_switches: int
    baseline_mean_s: float | None


def compare(rows: Iterable[Mapping[str, Any]], baseline: str, group: str = "all",
            prefix: str | tuple[str, ...] = "") -> Comparison | None:
    """The MPC against ``baseline`` on the tasks whose names start with ``prefix``.

    Parameters
    ----------
    rows : iterable of dict
        Rows of a bench sweep (:func:`twosr_mpc.analysis.bench.read_rows`).
    baseline : str
        A name of :data:`BASELINES`.
    group : str, optional
        The name reported for the group.
    prefix : str or tuple of str, optional
        Task-name prefixes of the group (``str.startswith``); all tasks by default.

    Returns
    -------
    Comparison or None
        None when no MPC run of the group has a baseline run beside it.
    """
    return _compare(pair_runs(rows), baseline, group, prefix)


def _compare(pairs: Mapping[Key, Mapping[str, Mapping[str, Any]]], baseline: str, group: str,
             prefix: str | tuple[str, ...]) -> Comparison | None:
    """:func:`compare` on rows already paired by :func:`pair_runs`."""
    if baseline not in BASELINES:
        raise ValueError(f"unknown baseline {baseline!r}: choose one of {', '.join(BASELINES)}")
    matched = []
    for (task, *_), runs in pairs.items():
        if not task.startswith(prefix) or "mpc" not in runs:
            continue
        base = baseline_row(runs, baseline)
        if base is not None:
            matched.append((runs["mpc"], base))
    if not matched:
        return None
    both = [(m, b) for m, b in matched if m.get("success") and b.get("success")]
    slower = tuple(m["task"] for m, b in both
                   if float(m["task_time_s"]) > float(b["task_time_s"]) + SLOWER_SLACK_S)
    savings = [1.0 - float(m["task_time_s"]) / float(b["task_time_s"]) for m, b in both
               if float(b["task_time_s"]) > 0]
    return Comparison(
        group=group, baseline=baseline, pairs=len(matched),
        mpc_success=sum(bool(m.get("success")) for m, _ in matched) / len(matched),
        baseline_success=sum(bool(b.get("success")) for _, b in matched) / len(matched),
        slower=slower,
        mean_saving=statistics.fmean(savings) if savings else None,
        more_switches=sum(int(m["switches"]) > int(b["switches"]) for m, b in both),
        baseline_mean_s=(statistics.fmean(float(b["task_time_s"]) for _, b in both)
                         if both else None))


def comparison_table(rows: Iterable[Mapping[str, Any]],
                     groups: Iterable[tuple[str, str | tuple[str, ...]]] | None = None) -> str:
    """A Markdown table: per group of tasks and per baseline of :data:`BASELINES`, the pairs,
    the baseline's mean time, the MPC's mean saving, whether it was never slower and never
    switched more, and both success rates. Groups default to the shipped suites
    (:data:`twosr_mpc.config.suites.SUITE_GROUPS`) and a last one of all tasks."""
    pairs = pair_runs(rows)
    groups = list(groups) if groups is not None else [*SUITE_GROUPS, ("all", "")]
    lines = ["| tasks | baseline | pairs | baseline mean (s) | MPC saving | never slower "
             "| switches never more | MPC success | baseline success |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, prefix in groups:
        for baseline in BASELINES:
            c = _compare(pairs, baseline, name, prefix)
            if c is None:
                continue
            mean = "—" if c.baseline_mean_s is None else f"{c.baseline_mean_s:.1f}"
            saving = "—" if c.mean_saving is None else f"{c.mean_saving:.1%}"
            slower = "yes" if not c.slower else f"no ({len(c.slower)})"
            more = "yes" if not c.more_switches else f"no ({c.more_switches})"
            lines.append(f"| {name} | {baseline} | {c.pairs} | {mean} | {saving} | {slower} "
                         f"| {more} | {c.mpc_success:.0%} | {c.baseline_success:.0%} |")
    return "\n".join(lines) + "\n"
