"""The MPC's mode layer: the MILP (HiGHS) against enumeration of every mode sequence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twosr_mpc import InputError
from twosr_mpc.controllers.mpc import schedule as sched
from twosr_mpc.controllers.mpc.schedule import MAX_CYCLES, ScheduleProblem, ScheduleSolver
from twosr_mpc.testing.schedules import enumerate_modes, mode_sequences, random_problem

#: The MILP's optimal cost must equal the enumeration's within this (seconds).
COST_ATOL_S = 1e-4
#: Number of random instances compared (one cycle per segment; two, whose enumeration is slower).
N_RANDOM = 150
N_RANDOM_TWO_CYCLES = 12

NOMINAL = dict(pre=(40.0, 40.0), melt=(100.0, 100.0), solidify=(88.0, 88.0),
               rigid_in=(0.0, 0.0), heater_now=(0, 0))


@pytest.fixture(scope="module")
def solver() -> ScheduleSolver:
    return ScheduleSolver()


@pytest.mark.closed_loop
def test_milp_equals_enumeration_of_mode_sequences(solver):
    rng = np.random.default_rng(7)
    for _ in range(N_RANDOM):
        p = random_problem(rng)
        milp = solver.solve(p)
        ref = enumerate_modes(p)
        assert (milp is None) == (ref is None), p
        if ref is not None:
            assert milp.cost == pytest.approx(ref.cost, abs=COST_ATOL_S), p
    assert solver.builds == 1  # one HiGHS instance served every problem


@pytest.mark.closed_loop
def test_two_cycle_milp_equals_enumeration_and_never_costs_more(solver):
    two = ScheduleSolver(max_cycles=2)
    rng = np.random.default_rng(11)
    for _ in range(N_RANDOM_TWO_CYCLES):
        p = random_problem(rng)
        milp, ref, one = two.solve(p), enumerate_modes(p, max_cycles=2), solver.solve(p)
        assert (milp is None) == (ref is None) == (one is None), p
        if ref is not None:
            assert milp.cost == pytest.approx(ref.cost, abs=COST_ATOL_S), p
            assert milp.cost <= one.cost + COST_ATOL_S  # more freedom never costs more
            for seg in milp.cycles:  # cycles in order, each solid again before the next
                for a, b in zip(seg, seg[1:], strict=False):
                    assert b.heat_on_s >= a.heat_off_s
            work = (p.joint_s if milp.joint else p.bend_s[0] if milp.hybrid is None
                    else p.hybrid[milp.hybrid][1])  # a joint bend does the work in its own time
            assert sum(c.bend_s for c in milp.cycles[0]) == pytest.approx(work)


def test_mode_sequence_counts():
    # K = 1: nothing; one segment (drive before or after); both (2 orders, or joint, or either
    # hybrid, x 2 x 2 sides)
    assert len(mode_sequences(1)) == 1 + 2 + 2 + 8 + 3 * 4
    # K: every order of the pairs; with both running, also the first pair together in one of
    # three ways, ordered no more
    assert len(mode_sequences(2)) == sum(2 ** (a * b + a + b) for a in range(3) for b in range(3)) \
        + 3 * sum(2 ** (a * b - 1 + a + b) for a in range(1, 3) for b in range(1, 3))
    for bad in (0, MAX_CYCLES + 1, 1.5, True):
        with pytest.raises(InputError, match="max_cycles must be an integer"):
            ScheduleSolver(max_cycles=bad)


def test_one_segment_plan_drives_while_heating(solver):
    p = ScheduleProblem(**NOMINAL, bend_s=(2.0, 0.0), drive_s=3.0)
    s = solver.solve(p)
    assert s.cycle == (True, False)
    assert s.heat_on_s[0] == pytest.approx(0.0, abs=1e-6)
    assert s.placement == "before"  # the driving overlaps the heating
    assert s.drive_at_s + 3.0 <= 40.0 + 1e-6
    assert s.end_s == pytest.approx(100 + 2 + 88, abs=1e-6)


def test_two_segment_plan_staggers_the_heaters(solver):
    """Bending both needs each molten while the other is fully solid: the second heater starts
    so that its segment melts just as the first is solid again (melt, bend, solidify, bend,
    solidify), and it is still solid when the first bend ends."""
    p = ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0)
    s = solver.solve(p)
    first, second = s.first, 1 - s.first
    assert s.cycle == (True, True) and not s.joint
    assert s.heat_on_s[first] == pytest.approx(0.0, abs=1e-6)
    assert s.heat_on_s[second] == pytest.approx(2.0 + 88.0, abs=1e-6)  # bend + solidify
    assert s.heat_on_s[second] + 40.0 >= s.bend_at_s[first] + 2.0 - 1e-6  # solid through it
    assert s.bend_at_s[second] >= s.heat_off_s[first] + 88.0 - 1e-6
    assert s.end_s == pytest.approx(100 + 2 + 88 + 2 + 88, abs=1e-6)


def test_joint_bend_melts_both_together(solver):
    """When one Case-3 bend does both segments' work, both melt at once and bend together."""
    p = ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0, joint_s=3.0)
    s = solver.solve(p)
    assert s.joint and s.cycle == (True, True)
    assert s.heat_on_s == pytest.approx((0.0, 0.0), abs=1e-6)
    assert s.bend_at_s[0] == pytest.approx(s.bend_at_s[1], abs=1e-6)
    assert s.end_s == pytest.approx(100 + 3 + 88, abs=1e-6)


def test_hybrid_plan_bends_the_difference_alone_then_both(solver):
    """Segment 0 bends alone while 1 heats below its solidus, then 1 melts and both bend in
    Case 3: melt + bend + (remelt) + bend + solidify, shorter than the sequential plan."""
    p = ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0, hybrid=((1.0, 2.0), None))
    s = solver.solve(p)
    assert s.hybrid == 0 and not s.joint
    assert s.diff_at_s == pytest.approx(100.0, abs=1e-6)
    assert s.heat_on_s[1] + 40.0 >= s.diff_at_s + 1.0 - 1e-6  # 1 solid through the single bend
    assert s.bend_at_s[0] == pytest.approx(s.bend_at_s[1], abs=1e-6)
    assert s.end_s == pytest.approx(100 + 1 + (100 - 40) + 2 + 88, abs=1e-6)


def test_heater_latch_holds_a_heating_segment_until_molten(solver):
    """A heater that is on with its segment not yet molten stays on until it is, even with no
    bend left: its cycle runs, so the heater switches once per intended transition."""
    p = ScheduleProblem(**{**NOMINAL, "heater_now": (1, 0)}, bend_s=(0.0, 0.0), drive_s=0.0,
                        heat_latched=(True, False))
    s = solver.solve(p)
    assert s.cycle == (True, False)
    assert s.heat_off_s[0] >= 100.0 - 1e-6 and s.heater(50.0) == (1, 0)
    free = solver.solve(ScheduleProblem(**{**NOMINAL, "heater_now": (1, 0)}, bend_s=(0.0, 0.0),
                                        drive_s=0.0))
    assert free.heater(0.0) == (0, 0)  # without the latch it would switch off at once


def test_heater_latch_holds_a_cooling_segment_until_solid(solver):
    p = ScheduleProblem(**{**NOMINAL, "rigid_in": (30.0, 0.0)}, bend_s=(2.0, 0.0), drive_s=0.0,
                        cool_latched=(True, False))
    s = solver.solve(p)
    assert s.heat_on_s[0] >= 30.0 - 1e-6 and s.heater(10.0) == (0, 0)
    with pytest.raises(InputError, match="cool_latched needs the heater off"):
        ScheduleProblem(**{**NOMINAL, "heater_now": (1, 0)}, bend_s=(2.0, 0.0), drive_s=0.0,
                        cool_latched=(True, False))


def test_nothing_to_do_costs_nothing(solver):
    s = solver.solve(ScheduleProblem(**NOMINAL, bend_s=(0.0, 0.0), drive_s=0.0))
    assert s.cycle == (False, False) and s.cost == pytest.approx(0.0, abs=1e-9)


def test_heater_now_on_is_switched_off_when_not_needed(solver):
    p = ScheduleProblem(**{**NOMINAL, "heater_now": (1, 0), "rigid_in": (20.0, 0.0)},
                        bend_s=(0.0, 0.0), drive_s=0.0)
    s = solver.solve(p)
    assert s.heater(0.0) == (0, 0)
    assert s.end_s == pytest.approx(20.0, abs=1e-6)


def test_heater_timeline(solver):
    s = solver.solve(ScheduleProblem(**NOMINAL, bend_s=(2.0, 0.0), drive_s=0.0))
    assert s.heater(0.0) == (1, 0)
    assert s.heater(s.heat_off_s[0] + 1.0) == (0, 0)


def test_garbage_answers_are_refused(solver, monkeypatch):
    p = ScheduleProblem(**NOMINAL, bend_s=(2.0, 0.0), drive_s=0.0)
    good = solver.solve(p)
    assert good is not None
    layout = sched._layout(1)
    n = len(layout)
    assert sched.check_answer(np.full(n, np.nan), p) is None
    fractional = np.zeros(n)
    fractional[layout.ix["c0_0"]] = 0.5
    assert sched.check_answer(fractional, p) is None
    assert sched.check_answer(np.zeros(n), p) is None  # infeasible: segment 0 must cycle

    class Broken:
        def __call__(self, **kwargs):
            return {"x": np.full(n, math.nan)}

        def stats(self):
            return {"success": True}

    monkeypatch.setattr(solver, "_solver", Broken())
    assert solver.solve(p) is None


def test_problem_validation():
    with pytest.raises(InputError, match="melt must be two finite numbers >= 0"):
        ScheduleProblem(**{**NOMINAL, "melt": (math.nan, 1.0)}, bend_s=(0, 0), drive_s=0)
    with pytest.raises(InputError, match="heater_now must be two values of 0 or 1"):
        ScheduleProblem(**{**NOMINAL, "heater_now": (2, 0)}, bend_s=(0, 0), drive_s=0)
    with pytest.raises(InputError, match="drive_s must be a finite number >= 0"):
        ScheduleProblem(**NOMINAL, bend_s=(0, 0), drive_s=-1.0)


def test_a_required_bend_order_is_kept(solver):
    free = solver.solve(ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0))
    forced = 1 - free.first
    s = solver.solve(ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0, first=forced))
    ref = enumerate_modes(ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0,
                                          first=forced))
    assert s.first == forced and s.cost == pytest.approx(ref.cost, abs=COST_ATOL_S)
    assert s.cost >= free.cost - COST_ATOL_S
    with pytest.raises(InputError, match="first must be 0, 1 or None"):
        ScheduleProblem(**NOMINAL, bend_s=(2.0, 2.0), drive_s=0.0, first=2)


def test_a_binary_at_the_integrality_tolerance_is_polished_not_refused(solver):
    """HiGHS may return a binary 1.4e-7 from 1 (within its integrality tolerance); times the
    horizon's big-M of 3000 s, the rounded answer missed a row by 4e-4 s and the check refused
    a schedule that exists. The solver re-solves the times with the binaries fixed."""
    p = ScheduleProblem(
        pre=(41.519994804190056, 14.864950708369657), melt=(100.84377554254549, 86.5642896634637),
        solidify=(80.35837249457677, 63.481271423727975), rigid_in=(0.0, 30.0),
        heater_now=(0, 0), bend_s=(1.5, 3.0), drive_s=0.0, power_w=5.0,
        energy_weight_s_per_j=0.01, switch_cost_s=2.0, horizon_s=3000.0,
        hybrid=((0.8196654172815541, 2.714186126528353),
                (0.8121844454849523, 1.7463054587658466)),
        cool_latched=(True, False))
    milp, ref = solver.solve(p), enumerate_modes(p)
    assert ref is not None and milp is not None
    assert milp.cost == pytest.approx(ref.cost, abs=COST_ATOL_S)
    assert milp.hybrid == ref.hybrid == 1
