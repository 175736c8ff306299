"""The cost of the compute budget: a planner with compute charged in simulated time against the
same planner with free compute, from a bench sweep's rows.

A sweep runs each task twice, with free compute and with ``--realtime``
(:func:`~twosr_mpc.loop.simulator.run`), on the same machine in one run. :func:`realtime_figures`
reads off, for one kind of task:

* success of each, and the runs that reached with one but not the other;
* the median task time with compute charged over the median with free compute, on the tasks both
  ran (a run that did not reach counts as an infinite time), and the largest ratio of a pair;
* the deadline misses over all the control steps of the realtime runs, and the longest run of
  misses in a row;
* the per-step compute (the estimator's update and the controller's step): the largest of the
  runs' p99.9 and of their maxima;
* the age of the plans the commands were sampled from (median over the runs of their p50, and
  the largest age) and the longest latency of a job of each worker lane.

::

    rows = read_rows("bench-out/runs.jsonl").values()
    print(realtime_table(rows))
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from twosr_mpc.config.suites import SUITE_GROUPS

__all__ = ["RealtimeFigures", "realtime_figures", "realtime_table", "REALTIME_TARGETS"]

Row = Mapping[str, Any]

#: The issue's targets: deadline misses at most this share of the realtime runs' steps, never
#: more than this many in a row; the median task time within this fraction of free compute's;
#: per-step compute p99.9 at most this (s).
REALTIME_TARGETS = {"miss_share": 0.001, "miss_run": 2, "time_rel": 0.02, "p999_s": 0.020}


@dataclass(frozen=True)
class RealtimeFigures:
    """The figures of one planner on one kind of task (see the module docstring).

    Attributes
    ----------
    reached : tuple of (int, int)
        Runs that reached and runs, with free compute and with compute charged.
    lost, gained : tuple of str
        Tasks reached with free compute but not with compute charged, and the other way round.
    free_s, realtime_s : tuple of float
        The paired task times (``inf`` for a run that did not reach).
    misses, steps : int
        Deadline misses and control steps over the realtime runs.
    miss_run_max : int
        The longest run of misses in a row in any realtime run.
    p999_max_s, compute_max_s : float
        The largest per-run p99.9 and maximum of the per-step compute of the realtime runs.
    plan_age_p50_s, plan_age_max_s : float
        The median over the realtime runs of their plan-age p50, and the largest plan age.
    latency_max_s : dict of str to float
        Per worker lane, the longest job latency of any realtime run.
    """

    reached: tuple[tuple[int, int], tuple[int, int]]
    lost: tuple[str, ...]
    gained: tuple[str, ...]
    free_s: tuple[float, ...]
    realtime_s: tuple[float, ...]
    misses: int
    steps: int
    miss_run_max: int
    p999_max_s: float
    compute_max_s: float
    plan_age_p50_s: float
    plan_age_max_s: float
    latency_max_s: dict[str, float]

    @property
    def time_ratio(self) -> float:
        """Median task time with compute charged over the median with free compute."""
        if not self.free_s:
            return math.nan
        return statistics.median(self.realtime_s) / statistics.median(self.free_s)

    @property
    def worst_pair_ratio(self) -> float:
        """The largest ratio of one task's two times."""
        ratios = [r / f for f, r in zip(self.free_s, self.realtime_s, strict=True)
                  if math.isfinite(f) and f > 0]
        return max(ratios, default=math.nan)

    @property
    def miss_share(self) -> float:
        """Deadline misses over the realtime runs' control steps."""
        return self.misses / self.steps if self.steps else 0.0


def _pair_key(row: Row) -> tuple:
    return (row["task"], row["planner"], row["model"], row["seed"], row["slip"],
            row.get("sensors", "ideal"), row.get("variation"), bool(row.get("oracle")))


def _time(row: Row) -> float:
    return float(row["task_time_s"]) if row.get("success") else math.inf


def realtime_figures(rows: Iterable[Row], planner: str = "mpc",
                     prefix: str | tuple[str, ...] = "") -> RealtimeFigures:
    """The figures of ``planner`` over the rows whose task name starts with ``prefix`` (every
    task by default) that ran both with free compute and with compute charged."""
    free: dict[tuple, Row] = {}
    timed: dict[tuple, Row] = {}
    for row in rows:
        if row.get("planner") != planner or row.get("status") == "error":
            continue
        if not str(row["task"]).startswith(prefix):
            continue
        (timed if row.get("realtime") else free)[_pair_key(row)] = row
    pairs = sorted(set(free) & set(timed))
    f_rows = [free[k] for k in pairs]
    t_rows = [timed[k] for k in pairs]
    lanes: dict[str, float] = {}
    for row in t_rows:
        for lane in ("modes", "motion"):
            v = row.get(f"{lane}_latency_max_s")
            if v is not None:
                lanes[lane] = max(lanes.get(lane, 0.0), float(v))
    return RealtimeFigures(
        reached=((sum(bool(r["success"]) for r in f_rows), len(f_rows)),
                 (sum(bool(r["success"]) for r in t_rows), len(t_rows))),
        lost=tuple(k[0] for k in pairs if free[k]["success"] and not timed[k]["success"]),
        gained=tuple(k[0] for k in pairs if timed[k]["success"] and not free[k]["success"]),
        free_s=tuple(_time(r) for r in f_rows),
        realtime_s=tuple(_time(r) for r in t_rows),
        misses=sum(int(r.get("deadline_misses") or 0) for r in t_rows),
        steps=sum(int(r.get("compute_steps") or 0) for r in t_rows),
        miss_run_max=max((int(r.get("deadline_miss_run_max") or 0) for r in t_rows), default=0),
        p999_max_s=max((float(r["compute_p999_s"]) for r in t_rows), default=0.0),
        compute_max_s=max((float(r["compute_max_s"]) for r in t_rows), default=0.0),
        plan_age_p50_s=statistics.median(
            [float(r.get("plan_age_p50_s") or 0.0) for r in t_rows]) if t_rows else 0.0,
        plan_age_max_s=max((float(r.get("plan_age_max_s") or 0.0) for r in t_rows),
                           default=0.0),
        latency_max_s=lanes,
    )


def _ms(x: float) -> str:
    return f"{x * 1e3:.1f}"


def realtime_table(rows: Iterable[Row], planner: str = "mpc") -> str:
    """A markdown table of :func:`realtime_figures` per kind of task (the shipped suites'
    groups, then all), with the targets checked on the whole."""
    rows = list(rows)
    head = ("| tasks | reached free | reached realtime | median time realtime / free | "
            "worst pair | misses / steps | longest run | p99.9 max (ms) | max (ms) | "
            "plan age p50 / max (s) | modes / motion latency max (s) |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    groups: list[tuple[str, str | tuple[str, ...]]] = [
        (name, prefix if isinstance(prefix, str) else tuple(prefix))
        for name, prefix in SUITE_GROUPS] + [("all", "")]
    fig_all = None
    for name, prefix in groups:
        fig = realtime_figures(rows, planner, prefix)
        if not fig.free_s:
            continue
        (fr, fn), (tr, tn) = fig.reached
        lat = fig.latency_max_s
        lines.append(
            f"| {name} | {fr}/{fn} | {tr}/{tn} | {fig.time_ratio:.4f} | "
            f"{fig.worst_pair_ratio:.3f} | {fig.misses}/{fig.steps} ({fig.miss_share:.3%}) | "
            f"{fig.miss_run_max} | {_ms(fig.p999_max_s)} | {_ms(fig.compute_max_s)} | "
            f"{fig.plan_age_p50_s:.2f} / {fig.plan_age_max_s:.2f} | "
            f"{lat.get('modes', math.nan):.2f} / {lat.get('motion', math.nan):.2f} |")
        fig_all = fig
    if fig_all is None:
        return "no task ran both with free compute and with compute charged\n"
    t = REALTIME_TARGETS
    checks = [
        ("deadline misses <= 0.1 % of steps", fig_all.miss_share <= t["miss_share"]),
        ("no more than 2 misses in a row", fig_all.miss_run_max <= t["miss_run"]),
        ("median task time within 2 % of free compute",
         abs(fig_all.time_ratio - 1.0) <= t["time_rel"]),
        ("success unchanged", not fig_all.lost),
        ("per-step compute p99.9 <= 20 ms in every run", fig_all.p999_max_s <= t["p999_s"]),
    ]
    lines.append("")
    lines += [f"- {'met' if ok else 'NOT met'}: {what}" for what, ok in checks]
    if fig_all.lost:
        lines.append(f"- reached only with free compute: {', '.join(fig_all.lost)}")
    if fig_all.gained:
        lines.append(f"- reached only with compute charged: {', '.join(fig_all.gained)}")
    return "\n".join(lines) + "\n"
