"""A progress watchdog for the closed loop: a robot that is told to move but gets no nearer.

A planner predicts its progress with the model; a fault the model does not know of (a stalled
wheel, a segment that will not bend) makes it command motion that never comes. The simulator
(:func:`twosr_mpc.loop.simulator.run`) therefore watches the *measured* task error while the wheels
are commanded to turn: if over ``window_s`` seconds of such commanded motion the weighted error
has not dropped by ``min_drop`` of its value, the run ends with the status ``"stalled"``. Time
spent waiting (wheels at rest, e.g. for a segment to melt) does not count, so thermal
transitions never trip it.

The error is the task's unless the controller names the goal of its present motion
(``Command.info["motion_goal"]``, :data:`MOTION_GOAL`): then it is the error to that goal, over
the coordinates it aims at, and a new goal starts a new window. A motion may rightly move away
from the task's target for a while: the single bend of a hybrid plan takes one curvature away
from its target so that the two differ as the target's do, before a Case-3 bend takes both to
it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twosr_mpc.errors import InputError, require_number

__all__ = ["WatchdogOptions", "ProgressWatchdog", "MOTION_GOAL"]

#: The key of ``Command.info`` under which a controller names the goal of its present motion: a
#: configuration (5 values) with NaN for the coordinates it does not aim at.
MOTION_GOAL = "motion_goal"


@dataclass(frozen=True)
class WatchdogOptions:
    """Settings of :class:`ProgressWatchdog`.

    Attributes
    ----------
    window_s : float
        Seconds of commanded motion over which some progress is required.
    min_drop : float
        Fraction of the weighted error it must lose in a window, in (0, 1).
    moving_fraction : float
        The wheels count as commanded to turn when the fastest one is asked for more than this
        fraction of the wheel-speed limit.
    """

    window_s: float = 3.0
    min_drop: float = 0.01
    moving_fraction: float = 0.05

    def __post_init__(self) -> None:
        require_number(self.window_s, "watchdog window_s")
        for name in ("min_drop", "moving_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value < 1):
                raise InputError(f"watchdog {name} must be in (0, 1), got {value!r}")


class ProgressWatchdog:
    """Counts commanded-motion time and the error at the start of the current window."""

    def __init__(self, options: WatchdogOptions | None = None) -> None:
        self.options = options or WatchdogOptions()
        self.reset()

    def reset(self) -> None:
        """Forget the motion time and the window's starting error (a new task)."""
        self._moving_s = 0.0
        self._error_at_start: float | None = None
        self._phase: object = None

    def update(self, dt_s: float, error: float, moving: bool, phase: object = None) -> bool:
        """Account one step of ``dt_s`` that ended with weighted ``error``; True when stalled.

        Parameters
        ----------
        dt_s : float
            The step's length (s).
        error : float
            The weighted error after the step (any norm, the same every step of a phase).
        moving : bool
            Whether the wheels were commanded to turn during the step.
        phase : hashable, optional
            What the error is measured to (e.g. the motion's goal); a moving step of another
            phase than the last starts a new window.
        """
        if not moving:
            return False
        if phase != self._phase:
            self._phase, self._error_at_start = phase, None
        if self._error_at_start is None:
            self._error_at_start, self._moving_s = error, 0.0
            return False
        self._moving_s += dt_s
        if self._moving_s < self.options.window_s - 1e-9:
            return False
        stalled = not error <= (1.0 - self.options.min_drop) * self._error_at_start
        self._error_at_start, self._moving_s = error, 0.0
        return stalled
