"""The interfaces of the closed loop: the messages between plant and controller, and the
protocols of the three parts.

The loop (:func:`twosr_mpc.loop.simulator.run`) is, as do-mpc writes its own::

    u = controller.make_step(x)
    y = plant.make_step(u)
    x = estimator.make_step(u, y)

A :class:`Plant` keeps the truth and returns a :class:`Measurement` (what the robot's sensors
give, never a melt fraction or a stiffness); an :class:`Estimator` turns measurements into the
:class:`Estimate` a controller acts on; a :class:`Controller` only plans: it never advances
time and sees the plant only through what the estimator hands it. Plants and controllers import
this module, never each other.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.errors import InputError
from twosr_mpc.loop.worker import InlineWorker, Worker
from twosr_mpc.model.camera import CameraFrame

__all__ = ["Measurement", "Estimate", "Command", "Controller", "Plant", "Estimator", "Timing",
           "STIFFNESS_STATES", "mode_of", "exact_q"]


STIFFNESS_STATES = ("rigid", "soft", "transitioning")
"""The states of a segment: fully solid, fully molten, or neither."""


def mode_of(stiffness: tuple[str, str]) -> tuple[int, int] | None:
    """The stiffness mode (0 rigid, 1 soft per segment) once both segments are settled,
    ``None`` while either is transitioning."""
    if "transitioning" in stiffness:
        return None
    return (int(stiffness[0] == "soft"), int(stiffness[1] == "soft"))


@dataclass(frozen=True)
class Measurement:
    """What the robot's sensors give after a step (paper §II-B, §V); nothing of the alloy's
    phase, which no sensor measures.

    Attributes
    ----------
    t_s : float
        Time of the reading.
    q : ndarray, shape (5,), or None
        The configuration, exact, under the ``ideal`` sensors; ``None`` under the camera
        (``paper``), whose frames carry what is measured of it.
    frames : tuple of CameraFrame
        The camera frames that arrived during the last period, oldest first, each with its
        capture time (:mod:`twosr_mpc.model.camera`); empty under the ``ideal`` sensors.
    thermistor_counts : ndarray of int, shape (2,), optional
        Each segment's thermistor channel as the board's ADC reads it (counts); ``None`` for a
        plant without thermal sensors (the ideal plant, whose stiffness is the command).
    heater_current_a : ndarray, shape (2,), optional
        The heater currents the board senses (its inner loop regulates them).
    wheel_speed_rad_s : ndarray, shape (4,), optional
        The wheels' speeds from their encoders over the last period.
    fault : str or None
        A fault the robot's board detected; the closed loop stops with it as the status.
    """

    t_s: float
    q: np.ndarray | None
    thermistor_counts: np.ndarray | None = None
    heater_current_a: np.ndarray | None = None
    wheel_speed_rad_s: np.ndarray | None = None
    fault: str | None = None
    frames: tuple[CameraFrame, ...] = ()


def exact_q(y: Measurement, who: str) -> np.ndarray:
    """The measurement's exact configuration, for an estimator that has no filter of its own
    (``who`` names it in the error).

    Raises
    ------
    InputError
        Under the camera, which gives frames and no exact configuration.
    """
    if y.q is None:
        raise InputError(f"the {who} estimator needs the exact configuration (the ideal "
                         f"sensors); under the camera use the sensor estimator")
    return y.q


@dataclass(frozen=True)
class Estimate:
    """What a controller acts on: the estimator's view of the robot.

    Attributes
    ----------
    t_s : float
    q : ndarray, shape (5,)
        Estimated configuration.
    stiffness : tuple of str
        Each segment's state as the estimator decides it, with its margins: ``"soft"`` only
        when confidently fully molten, ``"rigid"`` only when confidently fully solid, else
        ``"transitioning"``.
    melt_fraction, melt_sigma : ndarray, shape (2,), optional
        Estimated melt fraction of each segment and its standard deviation.
    temperature_c : ndarray, shape (2,), optional
        Estimated alloy temperature of each segment.
    predictor : callable, optional
        ``predictor(segment=None) -> FibreThermal``: a thermal model of the robot at the
        estimated state, with the estimator's adapted parameters (those of ``segment`` when
        given), for a planner to predict delays with (a new object each call, the planner's to
        step).
    soft_wait_s : tuple of float
        Per segment, how long the estimator will wait, once its model says the segment is
        molten, before it calls it soft (its dwell; what is left of it while it runs): a planner
        adds it to a predicted melting time.
    fault : str or None
        The measurement's fault, passed on.
    q_covariance : ndarray, shape (5, 5), optional
        The configuration's covariance when it is estimated (the camera); ``None`` when the
        configuration is measured exactly.
    soft_curvature_sigma : float
        The standard deviation the estimator settles to on a soft segment's curvature (1/m;
        0 when the configuration is measured exactly): how finely a curvature can be judged
        while its alloy is molten, so the least error a bend can correct.
    """

    t_s: float
    q: np.ndarray
    stiffness: tuple[str, str]
    melt_fraction: np.ndarray | None = None
    melt_sigma: np.ndarray | None = None
    temperature_c: np.ndarray | None = None
    predictor: Callable[..., Any] | None = None
    soft_wait_s: tuple[float, float] = (0.0, 0.0)
    fault: str | None = None
    q_covariance: np.ndarray | None = None
    soft_curvature_sigma: float = 0.0

    @property
    def mode(self) -> tuple[int, int] | None:
        """The stiffness mode (0 rigid, 1 soft per segment) once both segments are settled,
        ``None`` while either is transitioning."""
        return mode_of(self.stiffness)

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
    warm : tuple of bool
        Per segment requested rigid (``sigma`` 0): keep it warm, at the robot's
        ``warm_setpoint_c`` below the solidus, instead of cooling it (a thermal plant's heater
        holds that set-point; the request is still "rigid", so it is no heater switch).
        Ignored for a segment requested soft, and by a plant without heaters.
    fallback : Command or None
        What the plant gets instead of this command on a control tick on which the next one is
        not ready (a loop that charges compute in simulated time,
        :func:`~twosr_mpc.loop.simulator.run` with ``realtime``); ``None``: this command holds.
    """

    sigma: tuple[int, int]
    v: np.ndarray
    status: str | None = None
    info: dict = field(default_factory=dict)
    warm: tuple[bool, bool] = (False, False)
    fallback: Command | None = None


@dataclass(frozen=True)
class Timing:
    """How the loop runs a controller's steps, handed to a controller that has a
    ``bind(timing)`` method before each task (:func:`~twosr_mpc.loop.simulator.run`).

    Attributes
    ----------
    command_delay_s : float
        From the estimate a step starts from to when its command reaches the plant (s): 0 with
        free compute, one control period when compute is charged in simulated time (the
        command arrives at the next tick at best). A controller samples its plans at the time
        its command will act.
    worker : Worker
        Where its long computations run (:mod:`twosr_mpc.loop.worker`): done at once with free
        compute, beside the loop, in simulated time, when compute is charged.
    """

    command_delay_s: float = 0.0
    worker: Worker = field(default_factory=InlineWorker)


@runtime_checkable
class Controller(Protocol):
    """A planner that runs in the closed loop, with its own robot (its model of the plant's)."""

    name: str
    robot: Robot

    def reset(self, task: Task) -> None:
        """Prepare for a new task (clears any state of a previous one)."""

    def make_step(self, x: Estimate) -> Command:
        """The command for the next control period, from the latest estimate."""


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
    q : ndarray, shape (5,)
        The TRUE configuration, for the result and its scoring (a controller sees only the
        measurement's).
    last_v, last_omega : ndarray
        The input the robot executed in the last step and the wheels' effective speeds.
    saturated : bool
        Whether the last command was cut down to the motor limits.
    """

    name: str
    robot: Robot
    model: str
    dt_s: float
    q: np.ndarray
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

    @property
    def stiffness(self) -> tuple[str, str]:
        """Each segment's TRUE state (``"rigid"``, ``"soft"``, ``"transitioning"``): for the
        result and its scoring, never seen by controllers."""

    @property
    def heater_switches(self) -> tuple[int, int]:
        """How many times each segment's heater request has changed since the reset."""

    @property
    def skid_m(self) -> np.ndarray:
        """How far each wheel has skidded along its rolling direction since the reset (m)."""

    def telemetry(self) -> dict[str, np.ndarray]:
        """Per-step signals of the truth to record with the result (never seen by controllers)."""


@runtime_checkable
class Estimator(Protocol):
    """Turns the plant's measurements into the state a controller acts on.

    It is built with the controller's robot (the model), never the plant's (the truth)."""

    def reset(self, task: Task, y0: Measurement) -> Estimate:
        """Start a new task from the first measurement; the first estimate."""

    def make_step(self, u: Command, y: Measurement) -> Estimate:
        """The estimate after the command ``u`` was applied and ``y`` measured."""
