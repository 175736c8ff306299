"""The mode layer of the MPC: a mixed-integer schedule of the heaters and the motion phases.

The remaining task is planned in continuous time from now (t = 0) to its end T, which is itself
a decision (the horizon shrinks as the task proceeds). Each segment j may run up to K heating
cycles (``max_cycles``; K = 1 is what the MPC uses, since it re-plans whenever something
changes), and per cycle k the decisions are

* ``c[j,k]`` (binary): the cycle is run (a segment whose curvature is to change runs at least
  one; cycle k + 1 only after cycle k, which removes symmetric copies);
* ``ta[j,k] <= tb[j,k] <= te[j,k]``: the heater goes on at ``ta`` (for cycle 0: or stays on,
  when it is on now), the segment is bent from ``tb`` for ``w[j,k]`` seconds, the heater goes
  off at ``te``; the bending work is shared among the cycles, ``sum_k w[j,k] = bend_s[j]``;

and for the body ``td`` (start of ``wd`` seconds of rigid driving, in one piece). Binaries
``y[k,m]`` order the bends of cycle k of segment 0 and cycle m of segment 1, and ``z[j,k]``
put the driving before or after each cycle.

The thermal model's current state gives the delays (a warm segment re-melts sooner): heating
from now, a segment stays solid for ``pre[j]`` (so the robot may drive rigidly while it heats)
and is fully molten after ``melt[j]``; after its heater goes off it is solid again after
``solidify[j]``; a segment that is not solid now is solid at the earliest
after ``rigid_in[j]``. A later cycle starts from a solid segment and uses ``pre_again`` and
``melt_again`` (by default the first cycle's, which the MPC sets from the room temperature: a
segment that has just solidified is warmer, so these are upper bounds). The rules:

* a bend needs the segment molten: ``tb >= ta + melt``, ``te >= tb + w``;
* a segment is solid again before its next cycle: ``ta[j,k+1] >= te[j,k] + solidify[j]``;
* a bend needs the other segment fully solid, to anchor it (a part-molten alloy holds
  nothing, and with both molten only Case 3 moves, which changes both curvatures together): for
  every pair of cycles of the two segments, by ``y``, the first bend ends before the other
  segment stops being solid (``tb + w <= ta' + pre'``: the other may heat meanwhile, below its
  solidus) and the other's bend begins once the first is solid again
  (``tb' >= te + solidify``);
* a bend with the other segment as its anchor waits until that one is solid,
  ``tb >= rigid_in'`` (it may be molten or mushy now);
* or, by the binary ``u``, both first cycles bend together in Case 3 for ``joint_s`` seconds
  (offered only when one Case-3 bend does both segments' work): ``tb[0,0] = tb[1,0]``, each
  molten by its own rows;
* or, by ``h[a]`` (a *hybrid* plan), segment a first bends alone from ``tdf`` for
  ``diff_s[a]`` seconds, until the curvatures differ as the target's do, molten
  (``tdf >= ta[a,0] + melt[a]``) with b still solid (``tdf + diff_s[a] <= ta[b,0] + pre[b]``,
  ``tdf >= rigid_in[b]``), and then both bend together as above, from
  ``tb[a,0] >= tdf + diff_s[a]``;
* driving needs both segments solid: by ``z[j,k]``, ``td + wd <= ta + pre`` or
  ``td >= te + solidify`` for every cycle run, and ``td >= rigid_in``;
* the end: ``T >= te + solidify`` for every cycle run, ``T >= rigid_in``, ``T >= td + wd``:
  the target within tolerance and every segment rigid.

Cost (seconds): ``T + energy_weight * heater power * total heating time + switch_cost * heater
switches``. The structure never changes for a given K, so the HiGHS solver
(``casadi.conic``) is built once and every re-plan passes new numbers. Its answer is checked
(finite, integral, feasible) before use; :func:`enumerate_modes` solves the same problem by
enumerating every mode sequence (how many cycles each segment runs, whether the first two bend
jointly, the order of every other pair of bends, the side of every cycle the driving is on) with
an LP for each, as an independent reference. With K = 1 there are 25 such sequences; with
K = 2, 833; the MILP's size grows as K^2 (the pairs of cycles) while the enumeration grows as
2^(K^2).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from twosr_mpc.errors import InputError, require_number

__all__ = ["ScheduleProblem", "Schedule", "Cycle", "ScheduleSolver", "PLACEMENTS", "MAX_CYCLES"]

#: How far from 0 or 1 a binary may be and still count as integral.
INTEGRALITY_TOL = 1e-6
#: Allowed constraint violation of an accepted answer (seconds).
FEASIBILITY_TOL = 1e-5
#: Where the rigid driving can go (with one cycle per segment).
PLACEMENTS = ("before", "between", "after")
#: Largest number of cycles per segment the module builds problems for.
MAX_CYCLES = 6


class _Layout:
    """Names and indices of the variables for K cycles per segment: continuous first."""

    def __init__(self, k: int) -> None:
        self.k = k
        cont = [f"{v}{j}_{c}" for j in (0, 1) for c in range(k) for v in ("ta", "tb", "te", "w")]
        cont += ["td", "T", "tdf"]
        binary = [f"c{j}_{c}" for j in (0, 1) for c in range(k)]
        binary += [f"y{a}_{b}" for a in range(k) for b in range(k)]
        binary += [f"z{j}_{c}" for j in (0, 1) for c in range(k)]
        binary += ["u", "h0", "h1"]
        self.continuous, self.binary = cont, binary
        self.names = cont + binary
        self.ix = {name: i for i, name in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)


def check_cycles(max_cycles: object) -> int:
    """``max_cycles`` if it is an allowed number of cycles per segment, else an InputError."""
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or not (
            1 <= max_cycles <= MAX_CYCLES):
        raise InputError(f"max_cycles must be an integer from 1 to {MAX_CYCLES}, "
                         f"got {max_cycles!r}")
    return max_cycles


_LAYOUTS: dict[int, _Layout] = {}


def _layout(k: int) -> _Layout:
    if k not in _LAYOUTS:
        _LAYOUTS[k] = _Layout(check_cycles(k))
    return _LAYOUTS[k]


@dataclass(frozen=True)
class ScheduleProblem:
    """The numbers of one mode-layer problem (times in seconds, per segment as pairs).

    Attributes
    ----------
    pre, melt, solidify, rigid_in : tuple of float
        Thermal delays from the current state (see the module docstring).
    heater_now : tuple of int
        Heater requests in force (1: on).
    bend_s : tuple of float
        Bending time each segment still needs (0: its curvature is done).
    drive_s : float
        Rigid driving time still needed.
    power_w : float
        Heater power assumed for the energy cost.
    energy_weight_s_per_j, switch_cost_s : float
        Weights of heater energy and of each heater switch against time.
    horizon_s : float
        Upper bound on every time (the big-M of the disjunctions).
    pre_again, melt_again : tuple of float or None
        The delays of a later cycle, from a solid segment (``None``: ``pre`` and ``melt``).
    first : int or None
        When both segments bend: the segment that must bend first (e.g. because the other order
        would curl the LUs into each other); ``None``: either.
    joint_s : float or None
        When one Case-3 bend (both segments molten, both LUs driving) does both segments' work:
        its duration; ``None``: no joint bend (the curvatures change by different amounts).
    hybrid : tuple of two (float, float) or None
        Per segment a: ``(diff_s, joint_s)`` when a may first bend alone (the other solid) for
        ``diff_s`` seconds, until the curvatures differ as the target's do, and both then bend
        together in Case 3 for ``joint_s``; ``None`` where that does not apply.
    heat_latched, cool_latched : tuple of bool
        The heater latch (no chattering): a heater that is on stays on until its segment is
        molten, one that is off stays off until its segment is solid. ``heat_latched[j]``: the
        heater is on and the segment not yet molten, so its cycle runs and the heater goes off
        no sooner than ``melt[j]``; ``cool_latched[j]``: the heater is off and the segment not
        yet solid, so it goes on no sooner than ``rigid_in[j]``.
    """

    pre: tuple[float, float]
    melt: tuple[float, float]
    solidify: tuple[float, float]
    rigid_in: tuple[float, float]
    heater_now: tuple[int, int]
    bend_s: tuple[float, float]
    drive_s: float
    power_w: float = 5.0
    energy_weight_s_per_j: float = 0.01
    switch_cost_s: float = 2.0
    horizon_s: float = 3000.0
    pre_again: tuple[float, float] | None = None
    melt_again: tuple[float, float] | None = None
    first: int | None = None
    joint_s: float | None = None
    hybrid: tuple[tuple[float, float] | None, tuple[float, float] | None] = (None, None)
    heat_latched: tuple[bool, bool] = (False, False)
    cool_latched: tuple[bool, bool] = (False, False)

    def __post_init__(self) -> None:
        for j in (0, 1):
            if self.heat_latched[j] and not self.heater_now[j]:
                raise InputError("schedule heat_latched needs the heater on")
            if self.cool_latched[j] and self.heater_now[j]:
                raise InputError("schedule cool_latched needs the heater off")
        for name in ("pre", "melt", "solidify", "rigid_in", "bend_s", "pre_again", "melt_again"):
            vals = getattr(self, name)
            if vals is None and name.endswith("_again"):
                continue
            if len(vals) != 2 or not all(math.isfinite(v) and v >= 0 for v in vals):
                raise InputError(f"schedule {name} must be two finite numbers >= 0, got {vals}")
        if tuple(self.heater_now) not in ((0, 0), (0, 1), (1, 0), (1, 1)):
            raise InputError(f"schedule heater_now must be two values of 0 or 1, got "
                             f"{self.heater_now}")
        for name in ("drive_s", "power_w", "energy_weight_s_per_j", "switch_cost_s"):
            require_number(getattr(self, name), f"schedule {name}", strict=False)
        require_number(self.horizon_s, "schedule horizon_s")
        if self.first not in (None, 0, 1) or isinstance(self.first, bool):
            raise InputError(f"schedule first must be 0, 1 or None, got {self.first!r}")
        if self.joint_s is not None:
            require_number(self.joint_s, "schedule joint_s", strict=False)
        if len(self.hybrid) != 2:
            raise InputError(f"schedule hybrid must be a pair, got {self.hybrid!r}")
        for pair in self.hybrid:
            if pair is not None and (len(pair) != 2 or not all(
                    math.isfinite(v) and v >= 0 for v in pair)):
                raise InputError(f"schedule hybrid entries must be None or two finite numbers "
                                 f">= 0, got {pair!r}")

    def delays(self, j: int, k: int) -> tuple[float, float]:
        """(pre, melt) of cycle k of segment j."""
        if k == 0:
            return self.pre[j], self.melt[j]
        pre = self.pre if self.pre_again is None else self.pre_again
        melt = self.melt if self.melt_again is None else self.melt_again
        return pre[j], melt[j]


@dataclass(frozen=True)
class Cycle:
    """One heating cycle of a segment (times from the moment of planning, s)."""

    heat_on_s: float
    bend_at_s: float
    bend_s: float
    heat_off_s: float


@dataclass(frozen=True)
class Schedule:
    """A solved schedule (times from the moment of planning, in seconds).

    Attributes
    ----------
    cycles : tuple of two tuples of Cycle
        The cycles each segment runs, in order.
    drive_before : tuple of two tuples of bool
        Per cycle run: whether the driving comes before it (else after it).
    drive_at_s, drive_s : float
        Start and duration of the rigid driving.
    end_s : float
        The planned task end T.
    cost : float
    status : str
        ``"optimal"`` (MILP) or ``"enumerated"``.
    solve_time_s : float
    joint : bool
        Both segments' first cycles bend together, in Case 3.
    hybrid : int or None
        The segment that first bends alone, before both bend together (a hybrid plan).
    diff_at_s : float
        When that single bend starts (0 without a hybrid plan).
    """

    cycles: tuple[tuple[Cycle, ...], tuple[Cycle, ...]]
    drive_before: tuple[tuple[bool, ...], tuple[bool, ...]]
    drive_at_s: float
    drive_s: float
    end_s: float
    cost: float
    status: str
    solve_time_s: float = 0.0
    joint: bool = False
    hybrid: int | None = None
    diff_at_s: float = 0.0

    @property
    def cycle(self) -> tuple[bool, bool]:
        """Whether each segment runs a cycle."""
        return (bool(self.cycles[0]), bool(self.cycles[1]))

    def _first(self, attr: str) -> tuple[float, float]:
        return tuple(  # type: ignore[return-value]
            getattr(c[0], attr) if c else 0.0 for c in self.cycles)

    @property
    def heat_on_s(self) -> tuple[float, float]:
        """When each segment's first cycle heats (0 for a segment without one)."""
        return self._first("heat_on_s")

    @property
    def bend_at_s(self) -> tuple[float, float]:
        """When each segment's first cycle starts bending (0 for a segment without one)."""
        return self._first("bend_at_s")

    @property
    def heat_off_s(self) -> tuple[float, float]:
        """When each segment's first cycle stops heating (0 for a segment without one)."""
        return self._first("heat_off_s")

    @property
    def first(self) -> int:
        """The segment that bends first (0 when only one or neither cycles)."""
        if all(self.cycle):
            return int(self.bend_at_s[1] < self.bend_at_s[0])
        return 0 if self.cycle[0] or not self.cycle[1] else 1

    @property
    def switches(self) -> int:
        """Heater switches the plan makes (on and off per cycle)."""
        return 2 * sum(len(c) for c in self.cycles)

    @property
    def placement(self) -> str:
        """Where the driving lies among the cycles: ``"before"`` all, ``"after"`` all, or
        ``"between"`` (:data:`PLACEMENTS`)."""
        sides = [b for seg in self.drive_before for b in seg]
        if all(sides):
            return "before"
        return "after" if not any(sides) else "between"

    def heater(self, t_s: float) -> tuple[int, int]:
        """The heater requests the plan makes at time t_s after planning."""
        return tuple(  # type: ignore[return-value]
            int(any(c.heat_on_s <= t_s + 1e-9 and t_s < c.heat_off_s for c in self.cycles[j]))
            for j in (0, 1)
        )


def _problem_rows(p: ScheduleProblem, k: int):
    """Constraint rows ``lo <= a . x <= hi`` as (dict, lo, hi), bounds and the cost vector."""
    lay = _layout(k)
    big = p.horizon_s
    rows: list[tuple[dict[str, float], float, float]] = []
    inf = math.inf

    def le(terms: dict[str, float], rhs: float) -> None:
        rows.append((terms, -inf, rhs))

    for j in (0, 1):
        for c in range(k):
            ta, tb, te, w, cj = (f"ta{j}_{c}", f"tb{j}_{c}", f"te{j}_{c}", f"w{j}_{c}",
                                 f"c{j}_{c}")
            pre, melt = p.delays(j, c)
            # a cycle not run keeps its times and its work at 0
            for t in (ta, tb, te, w):
                le({t: 1.0, cj: -big}, 0.0)
            le({ta: 1.0, tb: -1.0}, 0.0)
            # bend when molten: tb >= ta + melt (if run)
            le({ta: 1.0, tb: -1.0, cj: big}, big - melt)
            # heater stays on through the bend: te >= tb + w
            le({tb: 1.0, w: 1.0, te: -1.0}, 0.0)
            # end after solidifying
            le({te: 1.0, "T": -1.0, cj: big}, big - p.solidify[j])
            # the driving is before this cycle stops being solid or after it is solid again
            z = f"z{j}_{c}"
            le({"td": 1.0, ta: -1.0, z: big, cj: big}, 2 * big - p.drive_s + pre)  # z = 1
            le({te: 1.0, "td": -1.0, z: -big, cj: big}, big - p.solidify[j])  # z = 0
            if c + 1 < k:  # the next cycle only after this one, once solid again
                nxt = f"c{j}_{c + 1}"
                le({nxt: 1.0, cj: -1.0}, 0.0)
                le({te: 1.0, f"ta{j}_{c + 1}": -1.0, nxt: big}, big - p.solidify[j])
        le({"T": -1.0}, -p.rigid_in[j])
        le({"td": -1.0}, -p.rigid_in[j])  # nothing drives before a warm segment is solid
        # the heater latch: on until molten (te >= ta + melt), off until solid (ta >= rigid_in)
        le({f"ta{j}_0": 1.0, f"te{j}_0": -1.0}, -p.melt[j] if p.heat_latched[j] else 0.0)
        le({f"ta{j}_0": -1.0, f"c{j}_0": big},
           big - (p.rigid_in[j] if p.cool_latched[j] else 0.0))
        # the bending work is shared among the cycles; a joint bend does it in joint_s, in cycle
        # 0, and a hybrid plan's joint bend in its own joint time (its single bend before it)
        joint_s = p.joint_s if p.joint_s is not None else 0.0
        work = {f"w{j}_{c}": 1.0 for c in range(k)}
        work["u"] = p.bend_s[j] - joint_s
        for a in (0, 1):
            pair = p.hybrid[a]
            after = pair[1] if pair is not None else 0.0
            work[f"h{a}"] = p.bend_s[j] - after
        rows.append((work, p.bend_s[j], p.bend_s[j]))
        for flag in ("u", "h0", "h1"):
            le({flag: 1.0, f"c{j}_0": -1.0}, 0.0)
            for c in range(1, k):
                le({f"w{j}_{c}": 1.0, flag: big}, big)
    le({"u": 1.0, "h0": 1.0, "h1": 1.0}, 1.0)
    together = {"u": big, "h0": big, "h1": big}
    # a bend anchored by the other segment waits until that one is solid (it may be molten or
    # mushy now): tb[b,m] >= rigid_in[a] for every cycle run, but for a bend of both together
    for b in (0, 1):
        for c in range(k):
            anchor = {f"tb{b}_{c}": -1.0, f"c{b}_{c}": p.rigid_in[1 - b]}
            if c == 0:
                anchor.update({"u": -big, "h0": -big, "h1": -big})
            le(anchor, 0.0)
    # a joint bend (alone or after a hybrid plan's single bend): both first cycles bend at the
    # same time (and both are molten: each cycle's own rows)
    le({"tb0_0": 1.0, "tb1_0": -1.0, **together}, big)
    le({"tb1_0": 1.0, "tb0_0": -1.0, **together}, big)
    # a hybrid plan: segment a, molten, bends alone from tdf while b is still solid, then both
    for a in (0, 1):  # (the rows stand, relaxed, when there is no hybrid plan: a fixed pattern)
        b = 1 - a
        pair = p.hybrid[a]
        diff_s = pair[0] if pair is not None else 0.0
        h = f"h{a}"
        le({f"ta{a}_0": 1.0, "tdf": -1.0, h: big}, big - p.delays(a, 0)[1])
        le({"tdf": 1.0, f"ta{b}_0": -1.0, h: big}, big + p.delays(b, 0)[0] - diff_s)
        le({"tdf": 1.0, f"tb{a}_0": -1.0, h: big}, big - diff_s)
        le({"tdf": -1.0, h: p.rigid_in[b]}, 0.0)  # the single bend's anchor is solid
    # every pair of cycles of the two segments bends one after the other, each bend anchored by
    # the other segment fully solid: y = 1: cycle a of segment 0 first; the rows relax by big
    # for each condition that fails (and for the joint bend of the first cycles)
    for a in range(k):
        for b in range(k):
            y, c0, c1 = f"y{a}_{b}", f"c0_{a}", f"c1_{b}"
            pre0, _ = p.delays(0, a)
            pre1, _ = p.delays(1, b)
            both = {c0: big, c1: big}
            if a == 0 and b == 0:
                both.update({"u": -big, "h0": -big, "h1": -big})
            # 0 first: tb0 + w0 <= ta1 + pre1 and te0 + solidify0 <= tb1
            le({f"tb0_{a}": 1.0, f"w0_{a}": 1.0, f"ta1_{b}": -1.0, y: big, **both},
               3 * big + pre1)
            le({f"te0_{a}": 1.0, f"tb1_{b}": -1.0, y: big, **both}, 3 * big - p.solidify[0])
            # 1 first: mirrored
            le({f"tb1_{b}": 1.0, f"w1_{b}": 1.0, f"ta0_{a}": -1.0, y: -big, **both},
               2 * big + pre0)
            le({f"te1_{b}": 1.0, f"tb0_{a}": -1.0, y: -big, **both}, 2 * big - p.solidify[1])
    le({"td": 1.0, "T": -1.0}, -p.drive_s)
    lbx = np.zeros(len(lay))
    ubx = np.full(len(lay), p.horizon_s)
    for name in lay.binary:
        ubx[lay.ix[name]] = 1.0
    for j in (0, 1):
        if p.bend_s[j] > 0 or p.heat_latched[j]:
            lbx[lay.ix[f"c{j}_0"]] = 1.0  # a curvature to change, or a latched heater: a cycle
        if p.heater_now[j]:
            ubx[lay.ix[f"ta{j}_0"]] = 0.0  # a heater that is on goes on (or off at once)
    if p.joint_s is None:
        ubx[lay.ix["u"]] = 0.0
    for a in (0, 1):
        if p.hybrid[a] is None:
            ubx[lay.ix[f"h{a}"]] = 0.0
    if p.first is not None:  # every pair of bends in the order asked for
        for a in range(k):
            for b in range(k):
                lbx[lay.ix[f"y{a}_{b}"]] = ubx[lay.ix[f"y{a}_{b}"]] = float(p.first == 0)
    cost = np.zeros(len(lay))
    cost[lay.ix["T"]] = 1.0
    heat = p.energy_weight_s_per_j * p.power_w
    for j in (0, 1):
        for c in range(k):
            cost[lay.ix[f"te{j}_{c}"]] += heat
            cost[lay.ix[f"ta{j}_{c}"]] -= heat
            # switches: a new cycle is on + off (2); a heater on now switches off once anyway
            on_now = c == 0 and p.heater_now[j]
            cost[lay.ix[f"c{j}_{c}"]] += 0.0 if on_now else 2.0 * p.switch_cost_s
    offset = p.switch_cost_s * sum(p.heater_now)
    return rows, lbx, ubx, cost, offset


def _matrix(rows, k: int) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    ix = _layout(k).ix
    ri, ci, vals, lo, hi = [], [], [], [], []
    for i, (terms, lo_i, hi_i) in enumerate(rows):
        for name, v in terms.items():
            ri.append(i)
            ci.append(ix[name])
            vals.append(v)
        lo.append(lo_i)
        hi.append(hi_i)
    amat = sp.csc_matrix((vals, (ri, ci)), shape=(len(rows), len(ix)))
    amat.sum_duplicates()
    amat.sort_indices()
    return amat, np.asarray(lo), np.asarray(hi)


def _to_schedule(x: np.ndarray, p: ScheduleProblem, k: int, cost: float, status: str,
                 elapsed: float) -> Schedule:
    ix = _layout(k).ix
    run = [[c for c in range(k) if round(x[ix[f"c{j}_{c}"]]) == 1] for j in (0, 1)]
    cycles = tuple(
        tuple(Cycle(float(x[ix[f"ta{j}_{c}"]]), float(x[ix[f"tb{j}_{c}"]]),
                    float(x[ix[f"w{j}_{c}"]]), float(x[ix[f"te{j}_{c}"]])) for c in run[j])
        for j in (0, 1))
    before = tuple(tuple(bool(round(x[ix[f"z{j}_{c}"]])) for c in run[j]) for j in (0, 1))
    hybrid = next((a for a in (0, 1) if round(x[ix[f"h{a}"]]) == 1), None)
    return Schedule(cycles=cycles, drive_before=before,  # type: ignore[arg-type]
                    drive_at_s=float(x[ix["td"]]),
                    drive_s=p.drive_s, end_s=float(x[ix["T"]]), cost=cost, status=status,
                    solve_time_s=elapsed, joint=bool(round(x[ix["u"]])),
                    hybrid=hybrid, diff_at_s=float(x[ix["tdf"]]) if hybrid is not None else 0.0)


@dataclass(frozen=True)
class _Data:
    """One problem's numbers: ``lo <= amat x <= hi``, ``lbx <= x <= ubx``, cost ``c x + offset``."""

    amat: sp.csc_matrix
    lo: np.ndarray
    hi: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    cost: np.ndarray
    offset: float


def _problem_data(p: ScheduleProblem, k: int) -> _Data:
    rows, lbx, ubx, cost, offset = _problem_rows(p, k)
    amat, lo, hi = _matrix(rows, k)
    return _Data(amat, lo, hi, lbx, ubx, cost, offset)


def check_answer(x: object, p: ScheduleProblem, max_cycles: int = 1) -> np.ndarray | None:
    """Return x (binaries rounded) when it is finite, integral and feasible; else ``None``."""
    return _checked(x, max_cycles, _problem_data(p, max_cycles))


def _checked(x: object, k: int, data: _Data) -> np.ndarray | None:
    lay = _layout(k)
    arr = np.asarray(x, dtype=float).ravel()
    if arr.shape != (len(lay),) or not np.all(np.isfinite(arr)):
        return None
    lbx, ubx = data.lbx, data.ubx
    ib = [lay.ix[n] for n in lay.binary]
    if np.any(np.abs(arr[ib] - np.round(arr[ib])) > INTEGRALITY_TOL):
        return None
    arr = arr.copy()
    arr[ib] = np.round(arr[ib])
    if np.any(arr < lbx - FEASIBILITY_TOL) or np.any(arr > ubx + FEASIBILITY_TOL):
        return None
    ax = data.amat @ arr
    if np.any(ax < data.lo - FEASIBILITY_TOL) or np.any(ax > data.hi + FEASIBILITY_TOL):
        return None
    return arr


class ScheduleSolver:
    """Solves :class:`ScheduleProblem` with HiGHS (through ``casadi.conic``), built once.

    Parameters
    ----------
    time_limit_s : float
        HiGHS time limit per solve; an answer that is not optimal is refused.
    max_cycles : int
        Heating cycles allowed per segment (K).
    """

    def __init__(self, time_limit_s: float = 1.0, max_cycles: int = 1) -> None:
        self.max_cycles = check_cycles(max_cycles)
        lay = _layout(max_cycles)
        probe = ScheduleProblem((1, 1), (1, 1), (1, 1), (1, 1), (0, 0), (1, 1), 1.0,
                                joint_s=2.0, hybrid=((3.0, 4.0), (5.0, 6.0)))
        amat = _problem_data(probe, max_cycles).amat
        # every coefficient that any problem can have is structurally present in the probe
        self._pattern = ca.Sparsity(amat.shape[0], amat.shape[1], amat.indptr.tolist(),
                                    amat.indices.tolist())
        discrete = [name in lay.binary for name in lay.names]
        self._solver = ca.conic("schedule", "highs",
                                {"h": ca.Sparsity(len(lay), len(lay)), "a": self._pattern},
                                {"discrete": discrete, "error_on_fail": False,
                                 "highs": {"output_flag": False, "time_limit": time_limit_s,
                                           "mip_rel_gap": 1e-9, "mip_abs_gap": 1e-7}})
        self.builds = 1
        self.solves = 0

    @property
    def n_variables(self) -> tuple[int, int]:
        """(continuous, binary) variables of the MILP."""
        lay = _layout(self.max_cycles)
        return len(lay.continuous), len(lay.binary)

    def _polish(self, raw: np.ndarray, d: _Data, amat: ca.DM) -> np.ndarray | None:
        """Re-solve with every binary fixed at HiGHS's (rounded) choice: a binary within
        HiGHS's integrality tolerance, times a big-M of the horizon, can leave the rounded
        answer short of the rows by more than the feasibility tolerance; the times of the same
        mode sequence then come from an LP (the binaries fixed by their bounds). ``None`` when
        that fails or does not check either."""
        lay = _layout(self.max_cycles)
        ib = [lay.ix[n] for n in lay.binary]
        if not np.all(np.isfinite(raw)):
            return None
        lbx, ubx = d.lbx.copy(), d.ubx.copy()
        lbx[ib] = ubx[ib] = np.round(raw[ib])
        try:
            res = self._solver(g=d.cost, a=amat, lba=d.lo, uba=d.hi, lbx=lbx, ubx=ubx)
        except RuntimeError:
            return None
        if not self._solver.stats().get("success", False):
            return None
        return _checked(np.asarray(res["x"]).ravel(), self.max_cycles, d)

    def solve(self, problem: ScheduleProblem) -> Schedule | None:
        """The optimal schedule, or ``None`` when HiGHS fails or its answer does not check."""
        t0 = time.perf_counter()
        self.solves += 1
        d = _problem_data(problem, self.max_cycles)  # built once, for the solve and the check
        if d.amat.nnz != self._pattern.nnz():  # cannot happen: the rows' structure is fixed
            raise RuntimeError("schedule constraint pattern changed")
        amat = ca.DM(self._pattern, d.amat.data)
        try:
            res = self._solver(g=d.cost, a=amat, lba=d.lo, uba=d.hi, lbx=d.lbx, ubx=d.ubx)
        except RuntimeError:
            return None
        if not self._solver.stats().get("success", False):
            return None
        raw = np.asarray(res["x"]).ravel()
        x = _checked(raw, self.max_cycles, d)
        if x is None:
            x = self._polish(raw, d, amat)
        if x is None:
            return None
        return _to_schedule(x, problem, self.max_cycles, float(d.cost @ x + d.offset),
                            "optimal", time.perf_counter() - t0)


