"""The interfaces of the closed loop: the messages between plant and controller, and the
protocols of the three parts.

The loop (:func:`twosr_mpc.loop.simulator.run`) is, as do-mpc writes its own::

    u = controller.make_step(x)
    y = plant.make_step(u)
    x = estimator.make_step(y)

A :class:`Plant` keeps the truth and returns a :class:`Measurement` (what the robot's sensors
give); an :class:`Estimator` turns measurements into the state a controller acts on; a
:class:`Controller` only plans: it never advances time and sees the plant only through what
the estimator hands it. Plants and controllers import this module, never each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task

__all__ = ["Measurement", "Command", "Controller", "Plant", "Estimator"]


@dataclass(frozen=True)
class Measurement:
    """What the plant reports after a step.

    Attributes
    ----------
    t_s : float
        Plant time.
    q : ndarray, shape (5,)
        Measured configuration.
    stiffness : tuple of str
        Each segment's state as the stiffness controller reports it: ``"rigid"`` (fully solid),
        ``"soft"`` (fully molten) or ``"transitioning"``.
    temperature_c : ndarray, shape (2,), optional
        The thermistors' readings (plants with a thermal model).
    fault : str or None
        A fault the plant detected; the closed loop stops with it as the status.
    """

    t_s: float
    q: np.ndarray
    stiffness: tuple[str, str]
    temperature_c: np.ndarray | None = None
    fault: str | None = None

    @property
    def mode(self) -> tuple[int, int] | None:
        """The stiffness mode (0 rigid, 1 soft per segment) once both segments have settled,
        ``None`` while either is transitioning."""
        if "transitioning" in self.stiffness:
            return None
        return (int(self.stiffness[0] == "soft"), int(self.stiffness[1] == "soft"))

    @property
    def rigid(self) -> bool:
        """Both segments fully solid (the shape is locked)."""
        return self.stiffness == ("rigid", "rigid")


@dataclass(frozen=True)
class Command:
    """What a controller asks of the plant for the next step.

    Attributes
    ----------
    sigma : tuple of int
        Requested stiffness of each segment.
    v : ndarray, shape (5,)
        Requested input ``[v1, v2, u0, v0, r0]``.
    status : str or None
        Set when the controller ends the task itself (e.g. ``"stalled"``); the loop stops.
    info : dict
        Free-form diagnostics of the step (e.g. which fall-back was used).
    """

    sigma: tuple[int, int]
    v: np.ndarray
    status: str | None = None
    info: dict = field(default_factory=dict)


@runtime_checkable
class Controller(Protocol):
    """A planner that runs in the closed loop."""

    name: str

    def reset(self, task: Task) -> None:
        """Prepare for a new task (clears any state of a previous one)."""

    def make_step(self, y: Measurement) -> Command:
        """The command for the next control period, from the latest measurement."""


@runtime_checkable
class Plant(Protocol):
    """What the closed loop needs of a plant: it keeps the truth and advances time.

    Attributes
    ----------
    name : str
        The plant's kind, recorded in the result (``"thermal"``, ``"ideal"``).
    robot : Robot
        The robot the plant simulates.
    model : str
        The kinematic model that moves it.
    dt_s : float
        The control period: one :meth:`make_step` advances time by this. Controllers receive
        it from here.
    last_v, last_omega : ndarray
        The input the robot executed in the last step and the wheels' effective speeds.
    saturated : bool
        Whether the last command was cut down to the motor limits.
    """

    name: str
    robot: Robot
    model: str
    dt_s: float
    last_v: np.ndarray
    last_omega: np.ndarray
    saturated: bool

    @property
    def heater_energy_j(self) -> float:
        """Electrical energy spent in the heaters so far (J)."""

    def reset(self, q0: np.ndarray) -> Measurement:
        """Start a new task at configuration ``q0``, both segments rigid; the first reading."""

    def make_step(self, u: Command) -> Measurement:
        """Apply ``u`` for one control period; the reading at its end."""

    def telemetry(self) -> dict[str, np.ndarray]:
        """Per-step signals of the truth to record with the result (never seen by controllers)."""


@runtime_checkable
class Estimator(Protocol):
    """Turns the plant's measurements into the state a controller acts on."""

    def reset(self, task: Task, y0: Measurement) -> Measurement:
        """Start a new task from the first measurement; the first estimate."""

    def make_step(self, y: Measurement) -> Measurement:
        """The estimate after the latest measurement."""
