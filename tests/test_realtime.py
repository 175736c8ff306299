"""Compute charged in simulated time (``run(..., realtime=True)``): a command reaches the plant
at the first control tick after its computation ends, the last command (or the fallback it
declared) holds until then, and the ticks without a fresh command are counted. Checked
exactly with a fake clock, and with a controller that really sleeps (the wall clock is the one
real measurement here)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fake_clock import FakeClock

from twosr_mpc.config.params import CONTROL_PERIOD_S
from twosr_mpc.config.suites import find_case
from twosr_mpc.fileio import write_json
from twosr_mpc.loop.interfaces import Command
from twosr_mpc.loop.result import RunResult
from twosr_mpc.loop.simulator import run
from twosr_mpc.model.modes import RIGID
from twosr_mpc.plants import IdealPlant

#: Compute times of the fake controller's steps, in turn (s): 1, 3, 1 and 2 ticks of 20 ms.
DURATIONS_S = (0.005, 0.05, 0.005, 0.03)
#: The command numbers the plant gets on ticks 0-8 with those times (None: the rest command
#: the loop starts with; -1: a command's declared fallback). A step started at tick k that
#: took c seconds arrives at tick k + max(1, ceil(c / 20 ms)).
APPLIED = [None, 0, 0, 0, 1, 2, 2, 3, 4]
APPLIED_WITH_FALLBACK = [None, 0, -1, -1, 1, 2, -1, 3, 4]
#: Ticks 2, 3 and 6 have no fresh command; 2 and 3 are in a row.
MISSES, MISS_RUN = 3, 2
#: The sleeping controller's step (s): at least 3 ticks each.
SLEEP_S = 0.05
SLEEP_TICKS = 12


class _Timed:
    """A controller whose steps take ``durations`` on ``clock`` (or really sleep), each command
    numbered in ``info["n"]``, with a numbered fallback when ``fallback`` is set."""

    name = "timed"

    def __init__(self, robot, durations=(), clock=None, sleep_s=0.0, fallback=False) -> None:
        self.robot, self.durations, self.clock = robot, durations, clock
        self.sleep_s, self.fallback, self.calls = sleep_s, fallback, 0

    def reset(self, task) -> None:
        self.calls = 0

    def make_step(self, x) -> Command:
        n = self.calls
        self.calls += 1
        if self.clock is not None:
            self.clock.now += self.durations[n % len(self.durations)]
        if self.sleep_s:
            time.sleep(self.sleep_s)
        back = Command(RIGID, np.zeros(5), info={"n": -1}) if self.fallback else None
        return Command(RIGID, np.zeros(5), info={"n": n}, fallback=back)


class _SpyPlant(IdealPlant):
    """The ideal plant, recording the number of each command it is given."""

    def reset(self, q0):
        self.applied: list[int | None] = []
        return super().reset(q0)

    def make_step(self, u):
        self.applied.append(u.info.get("n"))
        return super().make_step(u)


@pytest.fixture
def task(robot):
    return find_case("paper-1", robot)


@pytest.mark.parametrize(("fallback", "applied"), [(False, APPLIED),
                                                    (True, APPLIED_WITH_FALLBACK)])
def test_a_command_reaches_the_plant_at_the_first_tick_after_its_compute(
        robot, task, fallback, applied):
    plant, clock = _SpyPlant(robot), FakeClock()
    ctrl = _Timed(robot, DURATIONS_S, clock, fallback=fallback)
    res = run(ctrl, task, plant, max_time_s=len(applied) * CONTROL_PERIOD_S, realtime=True,
              clock=clock)
    assert plant.applied == applied
    assert res.realtime and res.deadline_misses == MISSES
    assert res.deadline_miss_run_max == MISS_RUN
    assert res.compute.steps == ctrl.calls == 6  # started at ticks 0, 1, 4, 5, 7, 8
    assert res.compute.max_s == pytest.approx(max(DURATIONS_S), abs=1e-12)


def test_without_realtime_every_command_is_applied_at_once(robot, task):
    plant, clock = _SpyPlant(robot), FakeClock()
    res = run(_Timed(robot, DURATIONS_S, clock), task, plant,
              max_time_s=len(APPLIED) * CONTROL_PERIOD_S)
    assert plant.applied == list(range(len(APPLIED)))
    assert not res.realtime and res.deadline_misses == 0 == res.deadline_miss_run_max


def test_a_fast_controller_misses_nothing_but_is_a_tick_late(robot, task):
    plant, clock = _SpyPlant(robot), FakeClock()
    res = run(_Timed(robot, (0.001,), clock), task, plant, max_time_s=10 * CONTROL_PERIOD_S,
              realtime=True, clock=clock)
    assert plant.applied == [None, *range(9)]
    assert res.deadline_misses == 0


@pytest.mark.closed_loop
def test_a_controller_that_sleeps_misses_its_deadlines_on_the_wall_clock(robot, task,
                                                                         tmp_path):
    """Each step sleeps 50 ms, so each command arrives at least 3 ticks after it was started:
    at least two ticks in three are misses, in runs of at least two; the JSON says so."""
    plant = _SpyPlant(robot)
    res = run(_Timed(robot, sleep_s=SLEEP_S), task, plant,
              max_time_s=SLEEP_TICKS * CONTROL_PERIOD_S, realtime=True)
    arrivals = [k for k in range(1, SLEEP_TICKS) if plant.applied[k] != plant.applied[k - 1]]
    assert all(b - a >= 3 for a, b in zip(arrivals, arrivals[1:], strict=False))
    assert res.deadline_misses >= (SLEEP_TICKS - 1) - len(arrivals) and len(arrivals) <= 4
    assert res.deadline_miss_run_max >= 2
    assert res.compute.per_step_p50_s >= SLEEP_S
    write_json(tmp_path / "run.json", res.to_dict())
    data = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
    comp = data["compute"]
    assert comp["realtime"] is True and comp["deadline_misses"] == res.deadline_misses
    assert comp["deadline_miss_run_max"] == res.deadline_miss_run_max
    assert comp["per_step_p999_s"] >= comp["per_step_p95_s"]
    back = RunResult.from_dict(data)
    assert back.compute.deadline_misses == res.deadline_misses and back.realtime


@pytest.mark.closed_loop
def test_solve_realtime_reports_the_misses(cli, tmp_path):
    """``solve --realtime`` charges the compute: the summary has a realtime line and the JSON's
    compute says realtime with its misses; without the flag it says neither."""
    path = tmp_path / "r.json"
    code, out, err = cli("solve", "--case", "random-033", "--planner", "greedy", "--plant",
                         "ideal", "--realtime", "--json", str(path))
    assert code == 0, err
    assert "realtime:" in out and "deadline misses" in out
    comp = json.loads(path.read_text(encoding="utf-8"))["compute"]
    assert comp["realtime"] is True and comp["deadline_misses"] >= 0
    code, out, err = cli("solve", "--case", "random-033", "--planner", "greedy", "--plant",
                         "ideal", "--json", str(path))
    assert code == 0, err
    assert "realtime:" not in out
    assert json.loads(path.read_text(encoding="utf-8"))["compute"]["realtime"] is False


def test_a_realtime_bench_run_has_its_own_key_and_the_free_ones_keep_theirs(task):
    """A realtime run is another run of the sweep (resumed apart); the keys of the runs with
    free compute are those of the sweeps recorded before realtime existed."""
    from twosr_mpc.analysis.bench import BenchRun

    free, timed = BenchRun(task, "mpc"), BenchRun(task, "mpc", realtime=True)
    assert "realtime" not in free.key and free.key.startswith("paper-1|mpc|exact|seed=0|slip=0.0|")
    assert timed.key == free.key.replace("|slip=0.0|", "|slip=0.0|realtime|")
