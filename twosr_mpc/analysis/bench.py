"""Benchmark sweeps: planners x tasks x seeds through the thermal plant, resumable.

::

    runs = [BenchRun(task, planner, seed) for task in tasks
            for planner in ("greedy", "greedy-weighted", "mpc") for seed in range(3)]
    rows = run_bench(runs, executor=None, out_dir="bench-out")

Every finished run is appended at once to ``out_dir/runs.jsonl`` (one JSON object a line,
flushed), so a sweep that is killed keeps what it finished, and a second call skips the runs
whose :attr:`BenchRun.key` is already there. At the end ``runs.csv`` (one row per requested run)
and ``summary.md`` (:func:`summarise`) are written atomically. A row is the run's
:meth:`~twosr_mpc.loop.result.RunResult.summary` with the run's key, seed and slip and the lower
bound on its task time. The pictures of a sweep are drawn by
:func:`twosr_mpc.viz.bench_plots.write_plots` (the command line calls it after :func:`run_bench`).

The runner takes any :class:`concurrent.futures.Executor` (the command line builds a
:class:`~concurrent.futures.ProcessPoolExecutor` for ``-j N``); :func:`run_one` is a top-level
function of picklable arguments, so it runs in another process as well as in this one. The
closed loop is not thread-safe (the CasADi Functions are built once per robot and shared), so
runs in threads of one process take turns (a lock); for parallel runs use processes.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import math
import re
import statistics
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

from twosr_mpc.analysis.comparison import comparison_table
from twosr_mpc.config.params import Robot
from twosr_mpc.config.suites import SUITE_GROUPS
from twosr_mpc.config.tasks import Task
from twosr_mpc.controllers import GREEDY_PLANNERS
from twosr_mpc.fileio import jsonable, write_atomic

__all__ = ["BenchRun", "COLUMNS", "run_one", "run_bench", "run_bench_jobs", "summarise",
           "read_rows", "TqdmProgress", "stderr_progress", "RUNS_JSONL", "RUNS_CSV", "SUMMARY_MD",
           "SUITE_GROUPS"]

RUNS_JSONL, RUNS_CSV, SUMMARY_MD = "runs.jsonl", "runs.csv", "summary.md"


#: The columns of a row, in the order of ``runs.csv``: the run's key, task, planner, seed,
#: model and slip, the lower bound on its task time and the ratio to it, and the rest from
#: :meth:`~twosr_mpc.loop.result.RunResult.summary`.
COLUMNS = (
    "key", "task", "planner", "seed", "model", "slip", "variation", "oracle", "sensors",
    "success",
    "status", "task_time_s", "lower_bound_s", "ratio_to_bound", "switches", "heater_switches",
    "heater_switches_max", "part_molten_moves", "heater_energy_j", "final_position_m",
    "final_orientation_rad", "final_curvature_per_m", "estimate_final_position_m",
    "estimate_final_orientation_rad", "estimate_final_curvature_per_m",
    "estimate_within_3_sigma_min", "compute_p50_s",
    "compute_p95_s", "compute_max_s", "wall_s", "planner_status", "compute_p999_s", "realtime",
    "deadline_misses", "deadline_miss_run_max", "plan_age_p50_s", "plan_age_max_s",
    "modes_latency_max_s", "motion_latency_max_s", "compute_steps",
)

#: Serialises runs in threads of one process (the shared CasADi Functions are not thread-safe).
_RUN_LOCK = threading.Lock()

@dataclass(frozen=True)
class BenchRun:
    """One closed-loop run of a sweep: a task, a planner, the slip seed, the model, the slip,
    the true robot and whose robot the controller has.

    ``variation``: the plant's robot is :func:`~twosr_mpc.config.variation.sample_robot` of the
    robot file with this seed (``None``: the robot file's own). ``oracle``: the controller is
    given the plant's robot as its model (else the robot file's). ``sensors``: what measures the
    configuration (:data:`~twosr_mpc.plants.thermal.SENSOR_PROFILES`; the camera's noise is
    seeded with ``seed``). ``realtime``: the controller's compute is charged in simulated time
    (:func:`~twosr_mpc.loop.simulator.run`).
    """

    task: Task
    planner: str
    seed: int = 0
    model: str = "exact"
    slip: float = 0.0
    variation: int | None = None
    oracle: bool = False
    sensors: str = "ideal"
    realtime: bool = False

    @property
    def key(self) -> str:
        """A stable identifier: the names and numbers of the run and a digest of the task's
        definition (so that a task edited in its suite file is not taken for the old one)."""
        t = self.task
        tol = None if t.tolerances is None else (
            t.tolerances.position_m, t.tolerances.orientation_rad, t.tolerances.curvature_per_m)
        digest = hashlib.sha1(repr((tuple(t.start), tuple(t.target), tol)).encode()).hexdigest()
        robot = "" if self.variation is None else f"|variation={int(self.variation)}"
        robot += "|oracle" if self.oracle else ""
        robot += "" if self.sensors == "ideal" else f"|sensors={self.sensors}"  # older keys kept
        robot += "|realtime" if self.realtime else ""
        return (f"{t.name}|{self.planner}|{self.model}|seed={int(self.seed)}"
                f"|slip={float(self.slip)!r}{robot}|{digest[:10]}")


@functools.cache
def _robot(robot_path: str | None):
    from twosr_mpc.config.params import load_robot

    return load_robot(robot_path)


def run_one(run: BenchRun, robot_path: str | None = None) -> dict:
    """Run one task in closed loop through the thermal plant and return its row (see
    :data:`COLUMNS`; ``planner_status`` is a dict, ``task_time_s`` and ``ratio_to_bound`` are
    None when the task was not reached)."""
    from twosr_mpc.analysis.bounds import task_time_lower_bound
    from twosr_mpc.config.variation import sample_robot
    from twosr_mpc.controllers import make_planner
    from twosr_mpc.loop.simulator import DEFAULT_MAX_TIME_S
    from twosr_mpc.loop.simulator import run as run_loop
    from twosr_mpc.plants.thermal import PlantOptions, ThermalPlant

    with _RUN_LOCK:
        robot = _robot(robot_path)
        true = robot if run.variation is None else sample_robot(robot, int(run.variation))
        plant = ThermalPlant(true, run.model, PlantOptions(slip_sigma=run.slip, seed=run.seed,
                                                           sensors=run.sensors))
        controller = make_planner(run.planner, true if run.oracle else robot, run.model,
                                  dt_s=plant.dt_s)
        t0 = time.perf_counter()
        res = run_loop(controller, run.task, plant, DEFAULT_MAX_TIME_S, realtime=run.realtime)
        res.wall_s = time.perf_counter() - t0
        lb = float(task_time_lower_bound(run.task, true, run.model).total_s)
    summary = res.summary()
    time_s = summary["task_time_s"]
    row = {**summary, "key": run.key, "seed": int(run.seed), "slip": float(run.slip),
           "variation": None if run.variation is None else int(run.variation),
           "oracle": bool(run.oracle), "sensors": run.sensors, "lower_bound_s": lb,
           "ratio_to_bound": time_s / lb if time_s is not None and lb > 0 else None}
    return {col: row[col] for col in COLUMNS}


def rebound(row: dict, robot: Robot) -> dict:
    """``row`` with ``lower_bound_s`` and ``ratio_to_bound`` computed again by the present
    bound (:func:`~twosr_mpc.analysis.bounds.task_time_lower_bound`), for the row's shipped
    task, model and true robot: the bound is a property of those, not of the run, so a row
    measured before the bound was sharpened can be judged against the sharper one. The other
    columns are unchanged. ``robot`` is the robot file the sweep ran with (its true robots are
    sampled from it).

    Raises
    ------
    InputError
        When the row's task is not a shipped one.
    """
    from twosr_mpc.analysis.bounds import task_time_lower_bound
    from twosr_mpc.config.suites import find_case
    from twosr_mpc.config.variation import sample_robot

    true = robot if row.get("variation") is None else sample_robot(robot, int(row["variation"]))
    lb = float(task_time_lower_bound(find_case(row["task"], robot), true, row["model"]).total_s)
    time_s = row.get("task_time_s")
    return {**row, "lower_bound_s": lb,
            "ratio_to_bound": time_s / lb if time_s is not None and lb > 0 else None}


def _write_text(path: Path, text: str) -> None:
    def write(f: IO[Any]) -> None:
        f.write(text)

    write_atomic(path, write)


def _error_row(run: BenchRun, exc: BaseException) -> dict:
    """The row of a run that raised: failed, status ``error``; it is not saved to runs.jsonl,
    so a resumed sweep tries it again."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(key=run.key, task=run.task.name, planner=run.planner, seed=int(run.seed),
               model=run.model, slip=float(run.slip), sensors=run.sensors,
               realtime=bool(run.realtime), success=False,
               status=f"error: {type(exc).__name__}: {exc}".splitlines()[0], planner_status={})
    return row


def read_rows(path: str | Path) -> dict[str, dict]:
    """The rows of a ``runs.jsonl`` by key (later lines win); unreadable lines, such as the last
    one of a sweep killed while writing, are skipped."""
    rows: dict[str, dict] = {}
    p = Path(path)
    if not p.is_file():
        return rows
    with p.open(encoding="utf-8") as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and isinstance(row.get("key"), str):
                rows[row["key"]] = row
    return rows


_COUNT = re.compile(r"^\[(\d+)/(\d+)\]")


class TqdmProgress:
    """A progress callback for :func:`run_bench` that keeps one :mod:`tqdm` bar on stderr.

    A line that starts ``[done/total]`` moves the bar (a new bar starts when the total changes
    or the count goes back, as in a second sweep) and is written above it with
    :meth:`tqdm.write`; any other line (a traceback) is written as it is. :meth:`close` ends the
    bar; :func:`run_bench` calls it when the sweep ends, and the bar ends by itself when its
    count reaches the total.
    """

    def __init__(self, desc: str = "bench") -> None:
        self.desc = desc
        self.bar: tqdm | None = None

    def __call__(self, line: str) -> None:
        tqdm.write(line, file=sys.stderr)  # above the bar
        count = _COUNT.match(line)
        if count is None:
            return
        done, total = int(count[1]), int(count[2])
        if self.bar is not None and (self.bar.total != total or done < self.bar.n):
            self.close()
        if self.bar is None:  # starts at the first count: runs skipped or finished before it
            self.bar = tqdm(total=total, initial=done, desc=self.desc, unit="run",
                            file=sys.stderr, dynamic_ncols=True)
        else:
            self.bar.update(done - self.bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        """End the bar, if one is shown."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


#: The progress callback of the command line: one tqdm bar on stderr.
stderr_progress = TqdmProgress()


def _describe(row: dict) -> str:
    head = f"{row['task']} {row['planner']} seed {row['seed']}"
    if row.get("success"):
        return f"{head}: reached {row['task_time_s']:.1f} s"
    return f"{head}: FAILED ({row.get('status')})"


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        clean = jsonable(row)
        out = []
        for col in COLUMNS:
            v = clean.get(col)
            if isinstance(v, dict):
                v = json.dumps(v, sort_keys=True)
            out.append("" if v is None else v)
        writer.writerow(out)
    return buf.getvalue()


def run_bench(
    runs: Iterable[BenchRun],
    executor: Executor | None = None,
    out_dir: str | Path = "bench-out",
    robot_path: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict]:
    """Run every run not yet in ``out_dir/runs.jsonl`` and return the rows of all of them.

    Parameters
    ----------
    runs : iterable of BenchRun
        Repeats (same key) are run once.
    executor : concurrent.futures.Executor, optional
        Where :func:`run_one` runs; None: here, one after the other.
    out_dir : path
        An existing directory (or one whose parent exists: it is created).
    robot_path : str, optional
        The robot TOML file (default: the prototype).
    progress : callable, optional
        Called with one line per finished run, each starting ``[done/total]`` (and with the
        traceback of a run that raised here), e.g. :data:`stderr_progress`; when it has a
        ``close`` method, that is called at the end of the sweep (also when it stops on an
        exception).

    Returns
    -------
    list of dict
        The rows in the order of ``runs``; ``runs.csv`` holds the same rows and ``summary.md``
        their :func:`summarise`. A run that raises gets a failed row with status
        ``error: ...`` and is not saved to runs.jsonl.
    """
    unique: dict[str, BenchRun] = {}
    for r in runs:
        unique.setdefault(r.key, r)
    out = Path(out_dir)
    out.mkdir(exist_ok=True)
    jsonl = out / RUNS_JSONL
    done = read_rows(jsonl)
    rows: dict[str, dict] = {k: done[k] for k in unique if k in done}
    todo = [r for k, r in unique.items() if k not in done]
    total = len(unique)
    try:
        if progress is not None and rows:
            progress(f"[{len(rows)}/{total}] skipping {len(rows)} finished runs ({jsonl})")
        _run_all(todo, rows, total, jsonl, executor, robot_path, progress)
    finally:
        close = getattr(progress, "close", None)
        if callable(close):
            close()

    ordered = [rows[k] for k in unique]
    _write_text(out / RUNS_CSV, _csv_text(ordered))
    _write_text(out / SUMMARY_MD, summarise(ordered))
    return ordered



def run_bench_jobs(runs: Iterable[BenchRun], jobs: int = 1, out_dir: str | Path = "bench-out",
                   robot_path: str | None = None,
                   progress: Callable[[str], None] | None = stderr_progress) -> list[dict]:
    """:func:`run_bench` over ``jobs`` worker processes (here, one after the other, when
    ``jobs`` is 1 or there is only one run): the sweep scripts' way of running."""
    runs = list(runs)
    if jobs > 1 and len(runs) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=min(jobs, len(runs))) as pool:
            return run_bench(runs, pool, out_dir, robot_path, progress)
    return run_bench(runs, None, out_dir, robot_path, progress)

def _run_all(todo: list[BenchRun], rows: dict[str, dict], total: int, jsonl: Path,
             executor: Executor | None, robot_path: str | None,
             progress: Callable[[str], None] | None) -> None:
    """Run ``todo``, appending each finished row to ``jsonl`` and to ``rows``."""
    with jsonl.open("a+", encoding="utf-8") as fh:
        fh.seek(0, 2)
        if fh.tell() > 0:  # a sweep killed mid-line: start on a fresh line
            fh.seek(fh.tell() - 1)
            if fh.read(1) != "\n":
                fh.write("\n")

        def finish(run: BenchRun, row: dict | None, exc: BaseException | None) -> None:
            if row is None:
                assert exc is not None
                row = _error_row(run, exc)
            else:
                fh.write(json.dumps(jsonable(row), allow_nan=False) + "\n")
                fh.flush()
            rows[run.key] = row
            if progress is not None:
                progress(f"[{len(rows)}/{total}] {_describe(row)}")

        if executor is None:
            for r in todo:
                try:
                    row = run_one(r, robot_path)
                except Exception as exc:  # recorded as a failed row
                    if progress is not None:
                        progress(traceback.format_exc().rstrip())
                    finish(r, None, exc)
                else:
                    finish(r, row, None)
        else:
            futures: dict[Future, BenchRun] = {
                executor.submit(run_one, r, robot_path): r for r in todo}
            try:
                for fut in as_completed(futures):
                    failure = fut.exception()
                    finish(futures[fut], None if failure else fut.result(), failure)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise


def _fmt(x: float | None, spec: str = ".1f") -> str:
    return "—" if x is None or not math.isfinite(x) else format(x, spec)


def _mean(xs: list[float]) -> float | None:
    return statistics.fmean(xs) if xs else None


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def summarise(rows: list[dict]) -> str:
    """A Markdown table with one line per planner (and model and slip, when a sweep mixes them):
    runs, success rate, median and mean task time of the reached runs, the mean ratio of the task
    time to the greedy planner's on the same task, seed, model and slip (both reached; when greedy
    ran), the median ratio to the lower bound, the mean switches, the mean heater energy and the
    largest per-run compute p95.

    When the MPC and a greedy planner both ran, a second table follows: the MPC against each
    baseline (the per-task faster greedy, then each greedy alone) per group of tasks
    (:func:`twosr_mpc.analysis.comparison.comparison_table`)."""
    groups: dict[tuple, list[dict]] = {}
    def model_of(r: dict) -> str:  # the model, the camera when it measured, realtime
        sensors = r.get("sensors") or "ideal"
        label = r["model"] if sensors == "ideal" else f"{r['model']}, {sensors} sensors"
        return label + (", realtime" if r.get("realtime") else "")

    for row in rows:
        groups.setdefault((row["planner"], model_of(row), row["slip"]), []).append(row)
    greedy = {(r["task"], r["seed"], model_of(r), r["slip"]): r for r in rows
              if r["planner"] == "greedy" and r.get("success")}
    lines = [
        "| planner | model | slip | runs | success | median time (s) | mean time (s) "
        "| mean ratio to greedy | median ratio to bound | mean switches "
        "| mean heater energy (J) | compute p95 max (ms) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (planner, model, slip), rs in groups.items():
        ok = [r for r in rs if r.get("success")]
        times = [r["task_time_s"] for r in ok]
        to_greedy = [r["task_time_s"] / g["task_time_s"] for r in ok
                     if (g := greedy.get((r["task"], r["seed"], model_of(r), r["slip"])))
                     and g["task_time_s"] > 0]
        bound = [r["ratio_to_bound"] for r in ok if r.get("ratio_to_bound") is not None]
        switches = [r["switches"] for r in rs if r.get("switches") is not None]
        energy = [r["heater_energy_j"] for r in rs if r.get("heater_energy_j") is not None]
        p95 = [r["compute_p95_s"] for r in rs if r.get("compute_p95_s") is not None]
        lines.append(
            f"| {planner} | {model} | {slip:g} | {len(rs)} | {len(ok) / len(rs):.0%} "
            f"| {_fmt(_median(times))} | {_fmt(_mean(times))} | {_fmt(_mean(to_greedy), '.3f')} "
            f"| {_fmt(_median(bound), '.3f')} | {_fmt(_mean(switches))} "
            f"| {_fmt(_mean(energy), '.0f')} | {_fmt(max(p95) * 1e3 if p95 else None, '.2f')} |")
    text = "\n".join(lines) + "\n"
    planners = {r["planner"] for r in rows}
    if "mpc" in planners and planners & set(GREEDY_PLANNERS):
        text += "\nThe MPC against the greedy baselines, paired by task, seed, model and slip:\n\n"
        text += comparison_table(rows)
    return text
