"""Where a controller's long computations run: beside the control loop, not inside its period.

A controller that solves optimisation problems splits its work in two. Its control step (what
:func:`~twosr_mpc.loop.simulator.run` times and, with ``realtime``, charges in simulated time)
only reads the latest results and samples the latest plan; the solves are *jobs* handed to a
:class:`Worker`, whose results it collects once they are ready::

    job = worker.submit("motion", x.t_s, lambda: planner.plan(...))
    ...                                   # later steps, the previous plan sampled meanwhile
    if job.ready(x.t_s):
        plan = job.result()

Two workers, both run by the loop (the only place where time advances), never by a controller:

* :class:`InlineWorker` (free compute): a job is done the moment it is submitted, so a
  controller behaves exactly as if it called the solver itself.
* :class:`SimulatedWorker` (``realtime``): each *lane* (``"modes"``, ``"motion"``, ...) is one
  processor core of its own, taking its jobs one after another. A job submitted at ``t_s``
  starts when its lane is free, runs for the wall time it took (``clock``), and its result is
  ready at the first control tick at or after its end. The job is computed at once (the run is
  reproducible, and the job sees the controller's state as it was when it was submitted) and
  its wall time is taken out of the control step that submitted it (:attr:`busy_s`): on the
  robot the lanes are threads on other cores of the controller's computer.

A job's exception is kept and raised by :meth:`Job.result`, as a
:class:`concurrent.futures.Future` does, so a failing solver is handled where its result is
used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np

from twosr_mpc.errors import InputError, require_number

__all__ = ["Job", "Worker", "InlineWorker", "SimulatedWorker", "JobRecord", "lane_summary"]

T = TypeVar("T")

#: Slack on comparisons of simulated times (s): far below a control period.
_TIME_EPS_S = 1e-9


@dataclass(frozen=True)
class JobRecord:
    """One finished job: its lane and name, when it was submitted, started and ready (simulated
    s) and the wall time it ran (s)."""

    lane: str
    name: str
    submitted_s: float
    started_s: float
    ready_s: float
    compute_s: float

    @property
    def latency_s(self) -> float:
        """From submission to the result being ready (s): queueing, computing and the wait for
        the next control tick."""
        return self.ready_s - self.submitted_s


class Job(Generic[T]):
    """The handle of one submitted computation.

    Parameters
    ----------
    record : JobRecord
        When it was submitted and when its result is ready.
    value : object
        The computation's result (when it returned).
    error : BaseException or None
        What it raised, if it did.
    """

    def __init__(self, record: JobRecord, value: T | None, error: BaseException | None) -> None:
        self.record = record
        self._value = value
        self._error = error

    def ready(self, t_s: float) -> bool:
        """Whether the result may be read at simulated time ``t_s``."""
        return t_s >= self.record.ready_s - _TIME_EPS_S

    def result(self) -> T:
        """The computation's result; raises what the computation raised."""
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]


@runtime_checkable
class Worker(Protocol):
    """Runs a controller's long computations beside its control steps (see the module
    docstring)."""

    #: Wall time (s) the worker has spent computing jobs so far; the loop takes the increase
    #: during a control step out of the step's charged compute.
    busy_s: float

    def submit(self, lane: str, t_s: float, fn: Callable[[], T], name: str = "") -> Job[T]:
        """Hand ``fn`` to ``lane`` at simulated time ``t_s``; its job handle."""


def _run(fn: Callable[[], T], clock: Callable[[], float]) -> tuple[T | None, BaseException | None,
                                                                   float]:
    t0 = clock()
    try:
        value, error = fn(), None
    except Exception as exc:  # kept for Job.result, as a Future keeps it
        value, error = None, exc
    return value, error, clock() - t0


@dataclass
class InlineWorker:
    """Free compute: every job is done when it is submitted (its result ready at once).

    Attributes
    ----------
    busy_s : float
        Always 0: the jobs' time is the control step's own, as if it had called the solver.
    records : list of JobRecord
        Every job run.
    """

    clock: Callable[[], float] = time.perf_counter
    busy_s: float = 0.0
    records: list[JobRecord] = field(default_factory=list)

    def submit(self, lane: str, t_s: float, fn: Callable[[], T], name: str = "") -> Job[T]:
        """Run ``fn`` now; its job, ready at ``t_s``."""
        value, error, c = _run(fn, self.clock)
        record = JobRecord(lane, name, t_s, t_s, t_s, c)
        self.records.append(record)
        return Job(record, value, error)


class SimulatedWorker:
    """Lanes of one core each, whose jobs take their measured wall time in simulated time (see
    the module docstring).

    Parameters
    ----------
    dt_s : float
        The control period: a result is ready at the first tick (a multiple of it) at or after
        its job's end.
    clock : callable, optional
        The wall clock jobs are timed with (the process's performance counter by default; tests
        pass a fake one).

    Attributes
    ----------
    busy_s : float
        Wall time spent computing jobs so far (s).
    records : list of JobRecord
        Every job run, in submission order.
    """

    def __init__(self, dt_s: float, clock: Callable[[], float] = time.perf_counter) -> None:
        self.dt_s = require_number(dt_s, "control period dt_s")
        self.clock = clock
        self.busy_s = 0.0
        self.records: list[JobRecord] = []
        self._free_at: dict[str, float] = {}

    def submit(self, lane: str, t_s: float, fn: Callable[[], T], name: str = "") -> Job[T]:
        """Queue ``fn`` on ``lane`` at ``t_s`` (computed now; its result ready later)."""
        if not lane:
            raise InputError("a worker lane needs a name")
        t = require_number(t_s, "job submission time t_s", strict=False)
        value, error, c = _run(fn, self.clock)
        self.busy_s += c
        start = max(t, self._free_at.get(lane, -math.inf))
        end = start + c
        self._free_at[lane] = end
        ready = math.ceil(end / self.dt_s - _TIME_EPS_S) * self.dt_s
        record = JobRecord(lane, name, t, start, max(ready, t), c)
        self.records.append(record)
        return Job(record, value, error)


def lane_summary(records: list[JobRecord]) -> dict[str, dict[str, Any]]:
    """Per lane: how many jobs ran and the p50, p95 and max of their latency and compute (s)."""
    out: dict[str, dict[str, Any]] = {}
    for lane in sorted({r.lane for r in records}):
        lat = np.asarray([r.latency_s for r in records if r.lane == lane])
        comp = np.asarray([r.compute_s for r in records if r.lane == lane])
        out[lane] = {"jobs": int(lat.size),
                     "latency_p50_s": float(np.percentile(lat, 50)),
                     "latency_p95_s": float(np.percentile(lat, 95)),
                     "latency_max_s": float(np.max(lat)),
                     "compute_p50_s": float(np.percentile(comp, 50)),
                     "compute_p95_s": float(np.percentile(comp, 95)),
                     "compute_max_s": float(np.max(comp))}
    return out
