"""The mixed-integer MPC: a heater schedule (MILP, :mod:`~.schedule`) on top, motion NLPs below
(:mod:`~.motion` for bends and tracking, :mod:`~.drive` for the minimum-time rigid drive, with
shared ipopt helpers in :mod:`~.nlp`); :class:`~.planner.MPCPlanner` runs them in the loop."""

from twosr_mpc.controllers.mpc.planner import MPCOptions, MPCPlanner

__all__ = ["MPCOptions", "MPCPlanner"]
