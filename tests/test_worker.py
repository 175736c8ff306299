"""The loop's workers (:mod:`twosr_mpc.loop.worker`): a job of the simulated worker takes its
measured wall time in simulated time on its lane, one job after another per lane, and its result
is ready at the first control tick at or after its end; the inline worker's are ready at once.
Checked exactly with a fake clock."""

from __future__ import annotations

import pytest
from fake_clock import FakeClock

from twosr_mpc.errors import InputError
from twosr_mpc.loop.worker import InlineWorker, SimulatedWorker, lane_summary

DT_S = 0.02
#: Slack on exact simulated times (s).
TIME_TOL_S = 1e-12


def _costing(clock: FakeClock, seconds: float, value: object = None):
    """A job that takes ``seconds`` on ``clock`` and returns ``value``."""
    def job():
        clock.now += seconds
        return value
    return job


def test_a_job_is_ready_at_the_first_tick_after_its_end():
    clock = FakeClock()
    worker = SimulatedWorker(DT_S, clock)
    job = worker.submit("motion", 0.10, _costing(clock, 0.045, "plan"))
    # 0.10 + 0.045 = 0.145: ready at the tick of 0.16
    assert abs(job.record.ready_s - 0.16) <= TIME_TOL_S
    assert not job.ready(0.14)
    assert job.ready(0.16)
    assert job.result() == "plan"
    assert abs(worker.busy_s - 0.045) <= TIME_TOL_S


def test_a_lane_runs_its_jobs_one_after_another_and_lanes_run_side_by_side():
    clock = FakeClock()
    worker = SimulatedWorker(DT_S, clock)
    first = worker.submit("modes", 0.0, _costing(clock, 0.30))
    queued = worker.submit("modes", 0.02, _costing(clock, 0.05))
    beside = worker.submit("motion", 0.02, _costing(clock, 0.05))
    assert abs(first.record.ready_s - 0.30) <= TIME_TOL_S
    # the second modes job starts when the first ends (0.30) and is ready at 0.36
    assert abs(queued.record.started_s - 0.30) <= TIME_TOL_S
    assert abs(queued.record.ready_s - 0.36) <= TIME_TOL_S
    # the motion lane was free: 0.02 + 0.05 = 0.07, ready at 0.08
    assert abs(beside.record.ready_s - 0.08) <= TIME_TOL_S
    assert abs(worker.busy_s - 0.40) <= TIME_TOL_S
    summary = lane_summary(worker.records)
    assert summary["modes"]["jobs"] == 2
    assert abs(summary["modes"]["latency_max_s"] - 0.34) <= TIME_TOL_S
    assert abs(summary["motion"]["compute_max_s"] - 0.05) <= TIME_TOL_S


def test_a_job_that_raises_raises_where_its_result_is_read():
    clock = FakeClock()
    worker = SimulatedWorker(DT_S, clock)

    def failing():
        clock.now += 0.01
        raise RuntimeError("solver exploded")

    job = worker.submit("modes", 0.0, failing)  # the loop is not interrupted
    assert job.ready(0.02)
    with pytest.raises(RuntimeError, match="solver exploded"):
        job.result()


def test_the_inline_worker_is_done_at_once_and_charges_nothing_aside():
    clock = FakeClock()
    worker = InlineWorker(clock)
    job = worker.submit("motion", 0.5, _costing(clock, 0.2, 7))
    assert job.ready(0.5) and job.result() == 7
    assert worker.busy_s == 0.0
    assert abs(worker.records[0].compute_s - 0.2) <= TIME_TOL_S


def test_a_lane_needs_a_name_and_a_time():
    worker = SimulatedWorker(DT_S, FakeClock())
    with pytest.raises(InputError, match="lane needs a name"):
        worker.submit("", 0.0, lambda: None)
    with pytest.raises(InputError, match="job submission time"):
        worker.submit("modes", float("nan"), lambda: None)
    with pytest.raises(InputError, match="control period"):
        SimulatedWorker(0.0)
