"""The planners under the camera: the issue's figures from a bench sweep's rows.

A sweep runs the paper's tasks and the uniform suite with ``--sensors paper`` and several seeds
(each seed its own camera noise, drops and thermistor noise), and the MPC with ``--sensors
ideal`` on the same tasks and seeds for its time without the camera. :func:`sensing_figures`
reads off, for one kind of task and one slip:

* each planner's success under the camera (judged on the truth);
* the MPC's median task time under the camera over its median with the ideal sensors, on the
  runs both have (same task, seed, model and slip); a run that did not reach counts as an
  infinite time, so failures raise the median rather than drop out of it;
* the RMS over the MPC's camera runs of the estimate's error at the end of the task, in
  position, heading and curvature (the row's ``estimate_final_*``);
* per MPC camera run, the share of its steps at which the truth lay within 3 standard
  deviations of the estimate, in the worst of the five coordinates
  (``estimate_within_3_sigma_min``): a consistent filter keeps it near 99.7 %;
* per planner, that share pooled over its camera runs that reached, each weighted by its
  length (``task_time_s``; a run that did not reach has no recorded length and is left out),
  and the number of its runs below :data:`RUN_COVERAGE_MARK`.

::

    rows = read_rows("bench-out/runs.jsonl").values()
    print(sensing_table(rows))
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["ESTIMATE_PARTS", "RUN_COVERAGE_MARK", "SensingFigures", "sensing_figures",
           "sensing_table"]

Row = Mapping[str, Any]

#: The estimate's final errors a row carries, in the order the figures give them.
ESTIMATE_PARTS = ("estimate_final_position_m", "estimate_final_orientation_rad",
                  "estimate_final_curvature_per_m")

#: A run whose worst-coordinate 3-sigma share is below this is counted as low (the issue's
#: "the truth within 3 sigma on at least 99 % of steps", applied run by run).
RUN_COVERAGE_MARK = 0.99


@dataclass(frozen=True)
class SensingFigures:
    """The figures of one kind of task at one slip (see the module docstring).

    Attributes
    ----------
    success : dict of str to (int, int)
        Per planner, camera runs that reached and camera runs.
    mpc_camera_s, mpc_ideal_s : tuple of float
        The MPC's task times on the paired runs, under the camera and with the ideal sensors
        (``inf`` for a run that did not reach).
    estimate_rms : tuple of 3 floats or None
        RMS of the estimate's final error over the MPC's camera runs: position (m), heading
        (rad), curvature (1/m, the larger of the two). None without such runs.
    not_reached : tuple of str
        Each MPC camera run that did not reach, described.
    within_3_sigma : tuple of float
        Per MPC camera run that recorded it, ``estimate_within_3_sigma_min``.
    coverage : dict of str to tuple of (float, float)
        Per planner, ``(estimate_within_3_sigma_min, task_time_s)`` of each camera run that
        reached and recorded it.
    """

    success: dict[str, tuple[int, int]]
    mpc_camera_s: tuple[float, ...]
    mpc_ideal_s: tuple[float, ...]
    estimate_rms: tuple[float, float, float] | None
    not_reached: tuple[str, ...]
    within_3_sigma: tuple[float, ...] = ()
    coverage: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)

    def pooled_within_3_sigma(self, planner: str) -> float | None:
        """The planner's worst-coordinate 3-sigma share over its camera runs that reached,
        weighted by their length (None without such runs)."""
        runs = self.coverage.get(planner, ())
        total_s = sum(w for _, w in runs)
        return sum(c * w for c, w in runs) / total_s if total_s > 0 else None

    def runs_below_mark(self, planner: str) -> int:
        """How many of the planner's camera runs that reached fall below
        :data:`RUN_COVERAGE_MARK`."""
        return sum(c < RUN_COVERAGE_MARK for c, _ in self.coverage.get(planner, ()))

    def rate(self, planner: str) -> float | None:
        """The planner's success rate under the camera (None without runs)."""
        ok, n = self.success.get(planner, (0, 0))
        return ok / n if n else None

    @property
    def time_ratio(self) -> float | None:
        """Median camera time over median ideal time on the paired runs (None without pairs;
        ``inf`` when the camera's median run did not reach)."""
        if not self.mpc_camera_s:
            return None
        return statistics.median(self.mpc_camera_s) / statistics.median(self.mpc_ideal_s)


def _time(row: Row) -> float:
    return float(row["task_time_s"]) if row.get("success") else math.inf


def _pair_key(row: Row) -> tuple:
    return (row["task"], int(row.get("seed") or 0), row.get("model"), float(row.get("slip") or 0))


def sensing_figures(rows: Iterable[Row], prefix: str = "", slip: float = 0.0) -> SensingFigures:
    """The figures of the rows whose task name starts with ``prefix``, at ``slip``, on the
    nominal robot (rows of sampled true robots and of oracles are left out).

    Parameters
    ----------
    rows : iterable of mapping
        Bench rows (:data:`twosr_mpc.analysis.bench.COLUMNS`).
    prefix : str
        The tasks' common prefix (``"paper-"``, ``"uniform-"``; ``""`` for all).
    slip : float
        The wheel slip the runs were made with.

    Returns
    -------
    SensingFigures
    """
    chosen = [r for r in rows if str(r["task"]).startswith(prefix)
              and float(r.get("slip") or 0.0) == float(slip)
              and r.get("variation") is None and not r.get("oracle")]
    camera = [r for r in chosen if (r.get("sensors") or "ideal") == "paper"]
    ideal = {_pair_key(r): r for r in chosen
             if (r.get("sensors") or "ideal") == "ideal" and r["planner"] == "mpc"}
    success: dict[str, tuple[int, int]] = {}
    for r in camera:
        ok, n = success.get(r["planner"], (0, 0))
        success[r["planner"]] = (ok + bool(r.get("success")), n + 1)
    mpc = sorted((r for r in camera if r["planner"] == "mpc"), key=_pair_key)
    paired = [(r, ideal[_pair_key(r)]) for r in mpc if _pair_key(r) in ideal]
    finals = [[float(r[p]) for p in ESTIMATE_PARTS] for r in mpc
              if all(r.get(p) is not None for p in ESTIMATE_PARTS)]
    rms: tuple[float, float, float] | None = None
    if finals:
        p, h, k = (math.sqrt(sum(f[i] ** 2 for f in finals) / len(finals)) for i in range(3))
        rms = (p, h, k)
    missed = tuple(f"{r['task']} seed {r.get('seed')}: {r.get('status')}" for r in mpc
                   if not r.get("success"))
    coverage: dict[str, list[tuple[float, float]]] = {}
    for r in camera:
        if r.get("success") and r.get("estimate_within_3_sigma_min") is not None:
            coverage.setdefault(r["planner"], []).append(
                (float(r["estimate_within_3_sigma_min"]), float(r["task_time_s"])))
    return SensingFigures(success=success,
                          mpc_camera_s=tuple(_time(c) for c, _ in paired),
                          mpc_ideal_s=tuple(_time(i) for _, i in paired),
                          estimate_rms=rms, not_reached=missed,
                          within_3_sigma=tuple(float(r["estimate_within_3_sigma_min"]) for r in mpc
                                               if r.get("estimate_within_3_sigma_min") is not None),
                          coverage={p: tuple(c) for p, c in coverage.items()})


def _fmt(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def sensing_table(rows: Iterable[Row], groups: Iterable[tuple[str, str]] = (
        ("paper", "paper-"), ("uniform", "uniform-"), ("all", "")),
        planners: Iterable[str] = ("mpc", "greedy", "greedy-weighted")) -> str:
    """A Markdown table of :func:`sensing_figures` per group of tasks and per slip found in the
    rows: success rates, the MPC's time ratio, the estimate's final RMS errors and its 3-sigma
    shares; then, per slip over all the tasks, each planner's pooled 3-sigma share and its runs
    below :data:`RUN_COVERAGE_MARK`, and the MPC's camera runs that did not reach."""
    rows = list(rows)
    names = list(planners)
    slips = sorted({float(r.get("slip") or 0.0) for r in rows
                    if (r.get("sensors") or "ideal") == "paper"})
    head = ("| tasks | slip | " + " | ".join(f"`{p}` success" for p in names)
            + " | MPC camera / ideal (median) | pairs | final estimate RMS: mm, mrad, 1/m "
            + "| truth within 3 sigma, median / least run |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    missed: list[str] = []
    pooled: list[str] = []
    for slip in slips:
        for label, prefix in groups:
            f = sensing_figures(rows, prefix, slip)
            if not f.success:
                continue
            rates = []
            for p in names:
                ok, n = f.success.get(p, (0, 0))
                rates.append(f"{ok}/{n} ({100.0 * ok / n:.1f} %)" if n else "—")
            rms = ("—" if f.estimate_rms is None else
                   f"{f.estimate_rms[0] * 1e3:.2f}, {f.estimate_rms[1] * 1e3:.2f}, "
                   f"{f.estimate_rms[2]:.3f}")
            inside = ("—" if not f.within_3_sigma else
                      f"{100 * statistics.median(f.within_3_sigma):.1f} % / "
                      f"{100 * min(f.within_3_sigma):.1f} %")
            lines.append(f"| {label} | {slip:g} | " + " | ".join(rates)
                         + f" | {_fmt(f.time_ratio, '.3f')} | {len(f.mpc_camera_s)} | {rms} "
                         + f"| {inside} |")
            if label == "all":
                missed += [f"slip {slip:g}: {m}" for m in f.not_reached]
                shares = [f"`{p}` {100 * share:.1f} % ({f.runs_below_mark(p)})" for p in names
                          if (share := f.pooled_within_3_sigma(p)) is not None]
                if shares:
                    pooled.append(f"slip {slip:g}: " + ", ".join(shares))
    if pooled:
        lines += ["", "Truth within 3 sigma in the worst coordinate, pooled over the runs that "
                  f"reached by their length (runs below {100 * RUN_COVERAGE_MARK:g} %): "
                  + "; ".join(pooled)]
    if missed:
        lines += ["", "MPC camera runs that did not reach: " + "; ".join(missed)]
    return "\n".join(lines)
