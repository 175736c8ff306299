"""Pictures of a planner benchmark: task-time CDFs, paired task times (bars for a few tasks, a
scatter for many), compute histograms.

The same discipline as :mod:`twosr_mpc.viz.plotting`: no :mod:`matplotlib.pyplot`, no
``matplotlib.use``; each figure is a :class:`~matplotlib.figure.Figure` on an Agg canvas and the
PNG is written atomically through :func:`twosr_mpc.fileio.write_atomic`, so a file is either left
as it was or replaced by a complete picture.

:func:`write_plots` writes the pictures of a sweep beside its tables (``twosr-mpc bench`` calls it
after :func:`twosr_mpc.analysis.bench.run_bench`).

Every function takes ``rows``, one mapping per benchmark run, with at least ``task``,
``planner``, ``seed``, ``success``, ``task_time_s`` (a number when the run succeeded, ``None``
when it failed) and ``compute_p95_s`` (the run's 95th-percentile compute time per step, in s;
``None`` for a run that raised). The rows are checked before anything is drawn: empty rows, a
missing key or a malformed value raise :class:`~twosr_mpc.errors.TwosrError` (a ``ValueError``)
and nothing is written.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twosr_mpc.analysis.comparison import FASTER_GREEDY, faster_greedy_rows
from twosr_mpc.controllers import GREEDY_PLANNERS
from twosr_mpc.errors import TwosrError
from twosr_mpc.fileio import write_atomic

__all__ = ["REQUIRED_KEYS", "PLOTS", "PAIRED_BARS_MAX_TASKS", "plot_time_cdf",
           "plot_paired_bars", "plot_paired_scatter", "plot_compute_hist", "write_plots"]

#: The keys every row must have.
REQUIRED_KEYS = ("task", "planner", "seed", "success", "task_time_s", "compute_p95_s")

#: Planner colours (others cycle through the default palette).
PLANNER_COLORS = {"mpc": "#1f77b4", "greedy": "#ff7f0e", "greedy-weighted": "#bcbd22",
                  FASTER_GREEDY: "#d95f02"}
_PALETTE = ("#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _fail(what: str, msg: str) -> TwosrError:
    return TwosrError(f"cannot plot {what}: {msg}")


def _is_number(x: object) -> bool:
    return (isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))
            and math.isfinite(float(x)))


def _check_rows(rows: Any, what: str) -> list[Mapping[str, Any]]:
    """The rows as a list, each checked; a TwosrError naming the first problem otherwise."""
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence):
        raise _fail(what, f"rows must be a list of mappings, got {type(rows).__name__}")
    if len(rows) == 0:
        raise _fail(what, "rows is empty")
    out = []
    for i, row in enumerate(rows):
        where = f"row {i}"
        if not isinstance(row, Mapping):
            raise _fail(what, f"{where} must be a mapping, got {type(row).__name__}")
        for key in REQUIRED_KEYS:
            if key not in row:
                raise _fail(what, f"{where} has no {key!r}")
        if not isinstance(row["task"], str) or not isinstance(row["planner"], str):
            raise _fail(what, f"{where}: 'task' and 'planner' must be strings")
        if not isinstance(row["success"], (bool, np.bool_)):
            raise _fail(what, f"{where}: 'success' must be true or false")
        t = row["task_time_s"]
        if row["success"]:
            if not _is_number(t) or t < 0:
                raise _fail(what, f"{where}: a successful run needs a finite 'task_time_s' >= 0, "
                                  f"got {t!r}")
        elif t is not None and not _is_number(t):
            raise _fail(what, f"{where}: 'task_time_s' must be a number or None, got {t!r}")
        c = row["compute_p95_s"]
        if c is not None and (not _is_number(c) or c < 0):
            raise _fail(what, f"{where}: 'compute_p95_s' must be a number >= 0 or None, "
                              f"got {c!r}")
        out.append(row)
    return out


def _planners(rows: list[Mapping[str, Any]]) -> list[str]:
    """Planner names, mpc and greedy first, then the others in order of appearance."""
    seen = list(dict.fromkeys(r["planner"] for r in rows))
    return [p for p in ("mpc", "greedy") if p in seen] + [p for p in seen
                                                          if p not in ("mpc", "greedy")]


def _color(planner: str, order: list[str]) -> str:
    if planner in PLANNER_COLORS:
        return PLANNER_COLORS[planner]
    others = [p for p in order if p not in PLANNER_COLORS]
    return _PALETTE[others.index(planner) % len(_PALETTE)]


def _time(row: Mapping[str, Any]) -> float:
    """The run's task time, +inf when it failed."""
    return float(row["task_time_s"]) if row["success"] else math.inf


def _new_figure(size: tuple[float, float]) -> tuple[Figure, Any]:
    fig = Figure(figsize=size, dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.grid(True, color="#e6e6e6", linewidth=0.6)
    ax.set_axisbelow(True)
    return fig, ax


def _save(fig: Figure, path: str | os.PathLike[str]) -> None:
    write_atomic(path, lambda fh: fig.savefig(fh, format="png"), binary=True)


def _pairs(rows: list[Mapping[str, Any]], what: str, baseline: str
           ) -> tuple[list[str], dict[tuple[str, str], dict[Any, Mapping[str, Any]]]]:
    """The tasks run by both mpc and the baseline with a common seed, in order of appearance,
    and the runs by (task, planner) and seed; a TwosrError when there are none."""
    pair = ("mpc", baseline)
    missing = [p for p in pair if not any(r["planner"] == p for r in rows)]
    if missing:
        raise _fail(what, f"no rows of planner {missing[0]!r} (need both mpc and {baseline})")
    by: dict[tuple[str, str], dict[Any, Mapping[str, Any]]] = {}
    for r in rows:
        if r["planner"] in pair:
            by.setdefault((r["task"], r["planner"]), {})[r["seed"]] = r
    tasks = [t for t in dict.fromkeys(r["task"] for r in rows)
             if (t, "mpc") in by and (t, baseline) in by
             and set(by[t, "mpc"]) & set(by[t, baseline])]
    if not tasks:
        raise _fail(what, f"no task has a seed run by both mpc and {baseline}")
    return tasks, by


def _common_seeds(by: dict[tuple[str, str], dict[Any, Mapping[str, Any]]], task: str,
                  baseline: str) -> list:
    return sorted(set(by[task, "mpc"]) & set(by[task, baseline]), key=repr)


# --------------------------------------------------------------------------------------------


def plot_time_cdf(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]) -> None:
    """Write the empirical CDF of the task time, one step curve per planner.

    The fraction is over all of a planner's runs, a failed run counting as an infinite time, so a
    planner whose runs did not all succeed ends below 1 (the legend gives ``reached/runs``).
    """
    rows = _check_rows(rows, "task-time CDF")
    planners = _planners(rows)
    finite = [_time(r) for r in rows if r["success"]]
    t_max = max(finite) if finite else 1.0
    t_end = t_max * 1.05 if t_max > 0 else 1.0
    fig, ax = _new_figure((8.0, 5.0))
    for p in planners:
        times = np.sort([_time(r) for r in rows if r["planner"] == p])
        n = times.size
        ok = times[np.isfinite(times)]
        x = np.r_[0.0, ok, t_end]
        y = np.r_[0.0, np.arange(1, ok.size + 1) / n, ok.size / n]
        ax.step(x, y, where="post", color=_color(p, planners), linewidth=1.8,
                label=f"{p} ({ok.size}/{n} reached)")
    ax.axhline(1.0, color="#888888", linestyle=":", linewidth=1.0)
    ax.set_xlim(0.0, t_end)
    ax.set_ylim(0.0, 1.05)
    ax.set_xlabel("task time (s)")
    ax.set_ylabel("fraction of runs reached")
    ax.set_title("Task-time CDF per planner (failed runs count as never reached)", fontsize=11)
    ax.legend(loc="lower right", fontsize=9)
    _save(fig, path)


def plot_paired_bars(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str],
                     baseline: str = "greedy") -> None:
    """Write, per task, the MPC's and the baseline's task times as side-by-side bars.

    The runs are paired by task and seed: only the seeds run by both planners on a task count.
    A bar is the mean task time over those seeds' successful runs; a task whose runs failed for
    a planner gets a ``k/n failed`` note above its bar (a hatched empty bar when none succeeded).
    Needs rows of both the ``mpc`` and the ``baseline`` planner (``greedy`` by default; the
    per-task :data:`~twosr_mpc.analysis.comparison.FASTER_GREEDY` rows of
    :func:`~twosr_mpc.analysis.comparison.faster_greedy_rows` work too); others are ignored.
    """
    what = "paired task-time bars"
    tasks, by = _pairs(_check_rows(rows, what), what, baseline)
    pair = ("mpc", baseline)
    fig, ax = _new_figure((max(6.0, 0.7 * len(tasks) + 2.5), 5.0))
    width = 0.38
    x = np.arange(len(tasks))
    top = 0.0
    notes: list[tuple[float, float, str]] = []
    for k, p in enumerate(pair):
        heights, fails = [], []
        for t in tasks:
            times = [_time(by[t, p][s]) for s in _common_seeds(by, t, baseline)]
            ok = [v for v in times if math.isfinite(v)]
            heights.append(float(np.mean(ok)) if ok else 0.0)
            fails.append((len(times) - len(ok), len(times)))
        xs = x + (k - 0.5) * width
        bars = ax.bar(xs, heights, width, color=_color(p, list(pair)), label=p,
                      edgecolor="#333333", linewidth=0.5)
        for bar, h, (nf, n) in zip(bars, heights, fails, strict=True):
            if nf:
                if nf == n:
                    bar.set_hatch("//")
                    bar.set_facecolor("none")
                notes.append((bar.get_x() + width / 2, h, f"{nf}/{n} failed"))
        top = max(top, max(heights))
    pad = 0.02 * top if top > 0 else 0.02
    for xn, h, text in notes:
        ax.text(xn, h + pad, text, ha="center", va="bottom", fontsize=7, rotation=90,
                color="#b00000")
    ax.set_ylim(0.0, (top if top > 0 else 1.0) * 1.25)
    ax.set_xticks(x, tasks, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("task time (s), mean over paired seeds")
    ax.set_title(f"MPC vs {baseline} task time per task (paired by task and seed)", fontsize=11)
    ax.legend(loc="upper left", fontsize=9)
    _save(fig, path)


#: The saving drawn as a reference line in the paired scatter (the MPC issue's target).
REFERENCE_SAVING = 0.15


def plot_paired_scatter(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str],
                        baseline: str = "greedy") -> None:
    """Write the MPC's task time as a fraction of the baseline's against the baseline's task
    time, one point per task and common seed (log x axis).

    Below 1 the MPC was faster; a dashed line marks a saving of :data:`REFERENCE_SAVING`. A pair
    in which a planner failed is drawn as a red cross on the top edge (the MPC failed) or the
    bottom edge (only the baseline failed; at the baseline's axis end when both did) and counted
    in the legend. Needs rows of both the ``mpc`` and the ``baseline`` planner (as
    :func:`plot_paired_bars`); other planners are ignored. Readable for hundreds of tasks, where
    :func:`plot_paired_bars` is not.
    """
    what = "paired task-time scatter"
    tasks, by = _pairs(_check_rows(rows, what), what, baseline)
    pts = [(_time(by[t, baseline][s]), _time(by[t, "mpc"][s]))
           for t in tasks for s in _common_seeds(by, t, baseline)]
    ok = np.array([pt for pt in pts if all(math.isfinite(v) and v > 0 for v in pt)]).reshape(-1, 2)
    ratio = ok[:, 1] / ok[:, 0] if ok.size else np.zeros(0)
    greedy_times = [g for g, _ in pts if math.isfinite(g) and g > 0]
    x_lo = min(greedy_times) / 1.5 if greedy_times else 0.1
    x_hi = max(greedy_times) * 1.5 if greedy_times else 10.0
    y_top = max(1.1, float(ratio.max()) * 1.05) if ratio.size else 1.1
    bad_x, bad_y = [], []
    for g, m in pts:
        if math.isfinite(g) and math.isfinite(m):
            continue
        bad_x.append(g if math.isfinite(g) and g > 0 else x_hi / 1.2)
        bad_y.append(y_top if not math.isfinite(m) else 0.0)
    fig, ax = _new_figure((8.0, 5.0))
    ax.axhline(1.0, color="#555555", linewidth=1.0, label="equal time")
    ax.axhline(1.0 - REFERENCE_SAVING, color="#555555", linewidth=1.0, linestyle="--",
               label=f"MPC {REFERENCE_SAVING:.0%} shorter")
    if ratio.size:
        faster = int(np.sum(ratio < 1.0))
        ax.scatter(ok[:, 0], ratio, s=18, color=PLANNER_COLORS["mpc"], alpha=0.75,
                   edgecolor="#333333", linewidth=0.4,
                   label=f"{ratio.size} pairs reached by both (MPC faster on {faster}, "
                         f"mean saving {1.0 - float(ratio.mean()):.1%})")
    if bad_x:
        ax.scatter(bad_x, bad_y, marker="x", s=40, color="#b00000", clip_on=False,
                   label=f"{len(bad_x)} pairs with a failed run (on the edge)")
    ax.set_xscale("log")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(0.0, y_top)
    ax.set_xlabel(f"{baseline} task time (s)")
    ax.set_ylabel(f"MPC task time / {baseline} task time")
    ax.set_title(f"MPC vs {baseline}, paired by task and seed", fontsize=11)
    ax.legend(loc="lower left", fontsize=8)
    _save(fig, path)


def plot_compute_hist(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]) -> None:
    """Write a histogram of the runs' compute p95 (ms per step), log x axis, one per planner.

    Runs without a positive ``compute_p95_s`` (``None``: the run raised; 0: no timed step) cannot
    go on a log axis; they are left out and counted in the legend.
    """
    what = "compute histogram"
    rows = _check_rows(rows, what)
    planners = _planners(rows)
    values = {p: np.array([1000.0 * float(r["compute_p95_s"]) for r in rows
                           if r["planner"] == p and r["compute_p95_s"] is not None
                           and r["compute_p95_s"] > 0])
              for p in planners}
    allv = np.concatenate(list(values.values()))
    if allv.size == 0:
        raise _fail(what, "no row has a positive 'compute_p95_s'")
    lo, hi = float(allv.min()), float(allv.max())
    if hi <= lo * 1.0001:
        lo, hi = lo / 2.0, hi * 2.0
    bins = np.geomspace(lo, hi, 31)
    fig, ax = _new_figure((8.0, 5.0))
    for p in planners:
        v = values[p]
        n = sum(1 for r in rows if r["planner"] == p)
        label = f"{p} ({v.size} runs" + (f", {n - v.size} untimed)" if n > v.size else ")")
        if v.size:
            ax.hist(v, bins=bins, color=_color(p, planners), alpha=0.6, label=label,
                    edgecolor="#333333", linewidth=0.4)
        else:
            ax.plot([], [], color=_color(p, planners), label=label)
    ax.set_xscale("log")
    ax.set_xlabel("compute p95 per step (ms)")
    ax.set_ylabel("runs")
    ax.set_title("Per-run compute time, 95th percentile per step", fontsize=11)
    ax.legend(loc="upper right", fontsize=9)
    _save(fig, path)


# --------------------------------------------------------------------------------------------

#: The pictures :func:`write_plots` writes beside a sweep's tables, by file name.
PLOTS: dict[str, Callable[..., None]] = {
    "time_cdf.png": plot_time_cdf, "paired_scatter.png": plot_paired_scatter,
    "paired_bars.png": plot_paired_bars, "compute_hist.png": plot_compute_hist}
#: The paired bars are drawn only for sweeps of at most this many tasks (beyond, one bar pair
#: per task makes a picture too wide to read; the paired scatter shows every task).
PAIRED_BARS_MAX_TASKS = 40
_PAIRED = (plot_paired_bars, plot_paired_scatter)


def write_plots(rows: Sequence[Mapping[str, Any]], out: str | os.PathLike[str]) -> list[str]:
    """Write the task-time CDF, the paired scatter of the MPC against the per-task faster greedy
    (:data:`~twosr_mpc.analysis.comparison.FASTER_GREEDY`) and, for at most
    :data:`PAIRED_BARS_MAX_TASKS` tasks, bars (both only when the MPC and a greedy planner
    ran), and the compute histogram into the directory ``out``; returns the files written. A
    picture that cannot be drawn (e.g. nothing succeeded) is left out: the tables still
    stand."""
    planners = {r["planner"] for r in rows}
    n_tasks = len({r["task"] for r in rows})
    paired = ("mpc" in planners and bool(planners & set(GREEDY_PLANNERS)))
    paired_rows = [*rows, *faster_greedy_rows(rows)] if paired else []
    written = []
    for fname, plot in PLOTS.items():
        if plot in _PAIRED and not paired:
            continue
        if plot is plot_paired_bars and n_tasks > PAIRED_BARS_MAX_TASKS:
            continue
        try:
            if plot in _PAIRED:
                plot(paired_rows, Path(out) / fname, baseline=FASTER_GREEDY)
            else:
                plot(rows, Path(out) / fname)
        except TwosrError:
            continue
        written.append(fname)
    return written
