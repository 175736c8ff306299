"""The full thermal plant: thermal segments, wheel allocation under motor limits, slip, faults.

It takes a :class:`~twosr_mpc.loop.interfaces.Command` (requested stiffness and input v) and
returns a :class:`~twosr_mpc.loop.interfaces.Measurement` one control period later (the ideal
plant, :class:`~twosr_mpc.plants.ideal.IdealPlant`, does the same with instant stiffness).

:class:`ThermalPlant`
    Stiffness is thermal: the requested stiffness sets each segment's heater set-point, and
    each segment is rigid, soft or transitioning as its alloy's melt fraction says. A segment
    bends only when fully molten and only while the other is fully solid (Cases 1 and 2) or
    fully molten too (Case 3); the robot drives rigidly only while every segment is fully
    solid; nothing moves while any segment is part-molten
    (:func:`~twosr_mpc.model.modes.motion_mode`). The commanded v goes through the
    wheel-allocation QP (motor speed and acceleration limits), the wheels may slip (seeded noise),
    and the motion follows from the wheel speeds through V+ and J.

What it reports (:class:`~twosr_mpc.loop.interfaces.Measurement`) is what the robot's sensors
give: the configuration, each thermistor's channel through the board's ADC with noise
(:mod:`twosr_mpc.model.sensors`), the heater currents the board senses and the encoders' wheel
speeds. The melt fractions and the stiffness stay inside, for the result
(:attr:`ThermalPlant.stiffness`, :meth:`ThermalPlant.telemetry`).

Faults end the task with a named status (``Measurement.fault``), detected as the board would, from
its own readings: ``"thermistor_fault"`` (a reading at or beyond its range), ``"heater_fault"``
(heating requested but the temperature does not rise), ``"transition_timeout"`` (a transition
makes no thermal progress: the reading is in one band, settled rigid below the solidus, settled
soft above the liquidus (each by ``settled_band_c``) or mushy between, other than the requested
state's, for longer than the limit; the timer starts when the request and the band first
disagree and restarts only when the reading enters another band, so toggling the heater never
restarts it),
``"lu_collision"`` (a bend would curl an LU block into the other block, into the other half's
segment or links, or the two segments across each other
(:func:`~twosr_mpc.model.collision.self_collision`): the motion is stopped where they touch, in
both plants). The faults that can be injected are in :mod:`twosr_mpc.plants.faults`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.errors import InputError, require_count, require_number
from twosr_mpc.loop.interfaces import Command, Measurement
from twosr_mpc.model.camera import Camera, CameraFrame
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import RIGID, motion_mode
from twosr_mpc.model.sensors import EncoderBank, adc_counts
from twosr_mpc.model.thermal import FibreThermal, request_setpoints, transition_times
from twosr_mpc.model.thermal_nodes import NodalFibreThermal, nodal_transition_times
from twosr_mpc.model.wheels import WHEEL_RULES, check_wheel_rule, wheel_functions
from twosr_mpc.plants.allocation import WheelAllocator
from twosr_mpc.plants.faults import FaultSpec
from twosr_mpc.plants.skid import SkidMeter
from twosr_mpc.plants.stepping import check_dt, collides, move_step

__all__ = ["ThermalPlant", "PlantOptions", "MAX_SLIP_SIGMA", "SEGMENT_MODELS",
           "SENSOR_PROFILES"]

#: What measures the configuration: ``"ideal"`` (exact) or ``"paper"`` (the overhead camera
#: and its three markers, as the paper tracked the robot).
SENSOR_PROFILES = ("ideal", "paper")

#: The thermal models of the plant's segments: ``"nodal"`` (each segment in axial sections, the
#: ends losing heat into the links: :mod:`twosr_mpc.model.thermal_nodes`, the default) or
#: ``"lumped"`` (the controllers' own model, :mod:`twosr_mpc.model.thermal`).
SEGMENT_MODELS = ("nodal", "lumped")


#: A reading this close below the melting point counts as the melting plateau, where a heating
#: segment's temperature stays flat while the alloy melts (so no heater fault is declared).
_PLATEAU_BAND_C = 1.5

#: Largest relative wheel-slip noise (standard deviation): at 1 a wheel already runs backwards on
#: 16 % of the steps; beyond it the "slip" is no longer a perturbation of the commanded motion.
MAX_SLIP_SIGMA = 1.0


@dataclass(frozen=True)
class PlantOptions:
    """Settings of :class:`ThermalPlant`.

    Attributes
    ----------
    dt_s : float
        Control period (s).
    slip_sigma : float
        Wheel slip: each wheel's effective speed is ``omega (1 + slip_sigma n)``, n ~ N(0, 1)
        drawn each step from a generator seeded with ``seed``; from 0 to :data:`MAX_SLIP_SIGMA`.
    seed : int
        Seed of the slip noise, an integer >= 0.
    transition_timeout_factor : float
        A segment's reading may stay in one band other than the requested state's for this many
        times the nominal melting plus solidifying time (from the thermal model: 380 s for the
        prototype at the default 2) before the task stops with ``"transition_timeout"``.
    settled_band_c : float
        A reading this far above the liquidus counts as settled soft, this far below the solidus
        as settled rigid (for the transition timer).
    heater_check_s, heater_min_rise_c : float
        Heating requested for ``heater_check_s`` with a reading that rose less than
        ``heater_min_rise_c``, the segment not soft and the reading below the melting plateau,
        stops the task with ``"heater_fault"``.
    faults : tuple of FaultSpec
        Injected faults.
    segments : {"nodal", "lumped"}
        The segments' thermal model (:data:`SEGMENT_MODELS`): the true robot's uneven segment,
        or the controllers' lumped one (for studies of the model alone).
    wheel_rule : {"rolling", "eq1"}
        How the wheels turn in soft modes (:data:`~twosr_mpc.model.wheels.WHEEL_RULES`): every
        wheel rolls with its contact point (the default: no wheel skids), or the paper's eq. 1
        (wheels 2 and 4 held, so they skid: :attr:`ThermalPlant.skid_m` reports how far).
    sensors : {"ideal", "paper"}
        What the configuration is measured by (:data:`SENSOR_PROFILES`): ``"ideal"``, the exact
        configuration in every measurement; ``"paper"``, the overhead camera of the robot
        file's ``[sensors]`` (:class:`~twosr_mpc.model.camera.Camera`), whose noise and drops
        are drawn from a generator seeded with ``seed`` (its own stream: the slip's is the
        same whichever the sensors).
    """

    dt_s: float = CONTROL_PERIOD_S
    slip_sigma: float = 0.0
    seed: int = 0
    transition_timeout_factor: float = 2.0
    settled_band_c: float = 0.5
    heater_check_s: float = 30.0
    heater_min_rise_c: float = 1.0
    faults: tuple[FaultSpec, ...] = ()
    segments: str = "nodal"
    wheel_rule: str = WHEEL_RULES[0]
    sensors: str = "ideal"

    def __post_init__(self) -> None:
        check_wheel_rule(self.wheel_rule)
        if self.sensors not in SENSOR_PROFILES:
            raise InputError(f"plant sensors must be one of {', '.join(SENSOR_PROFILES)}, got "
                             f"{self.sensors!r}")
        if self.segments not in SEGMENT_MODELS:
            raise InputError(f"plant segments must be one of {', '.join(SEGMENT_MODELS)}, got "
                             f"{self.segments!r}")
        check_dt(self.dt_s)
        require_number(self.slip_sigma, "slip_sigma", strict=False, maximum=MAX_SLIP_SIGMA)
        require_count(self.seed, "seed")
        for name in ("transition_timeout_factor", "heater_check_s", "heater_min_rise_c",
                     "settled_band_c"):
            require_number(getattr(self, name), name)


def _achieved_input(vmat: np.ndarray, omega: np.ndarray, stalled: np.ndarray) -> np.ndarray:
    """The input the wheels' speeds give: least squares over the wheels, a ``stalled`` wheel held
    (its rolling speed exactly zero: the locked motor holds its contact point along its heading,
    the other wheels are fitted within that). The plant holds a stalled wheel in the soft modes,
    where an LU's driving wheel is the bend's only push; in the rigid mode the four wheels
    over-determine the body's three velocities and a stalled one skids (least squares over all
    four)."""
    if not stalled.any():
        return np.linalg.pinv(vmat) @ omega
    null = scipy.linalg.null_space(vmat[stalled])
    if null.size == 0:
        return np.zeros(vmat.shape[1])
    free = ~stalled
    return null @ (np.linalg.pinv(vmat[free] @ null) @ omega[free])


class ThermalPlant:
    """The full plant: thermal segments, wheel allocation under motor limits, slip, faults.

    Parameters
    ----------
    robot : Robot
    model : {"exact", "paper"}
        Kinematic model that moves the robot.
    options : PlantOptions, optional
    """

    name = "thermal"

    def __init__(self, robot: Robot, model: str = "exact",
                 options: PlantOptions | None = None) -> None:
        self.robot = robot
        self.model = model
        self.options = options or PlantOptions()
        self.dt_s = self.options.dt_s
        self._kin = get_kinematics(robot, model)
        self._V = wheel_functions(robot, self.options.wheel_rule)
        self._skid = SkidMeter(robot, model)
        self._allocator = WheelAllocator(robot)
        self._encoders = EncoderBank(robot)
        times = (nodal_transition_times if self.options.segments == "nodal" else
                 transition_times)(robot, robot.thermal.ambient_c)
        self._timeout_s = self.options.transition_timeout_factor * (
            float(times["melt_s"]) + float(times["solidify_s"]))
        self.reset(np.zeros(5))

    def reset(self, q0: np.ndarray, sigma0: tuple[int, int] = RIGID) -> Measurement:
        """Start a new task at time 0 with fresh segments at ambient temperature, the slip
        generator reseeded and the faults of the options pending again; the first reading.

        Parameters
        ----------
        q0 : array_like, shape (5,)
            Initial configuration ``[x_m, y_m, phi_rad, kappa1_per_m, kappa2_per_m]``.
        sigma0 : tuple of int
            Initial stiffness mode; the thermal plant starts rigid only (anything else raises
            :class:`~twosr_mpc.InputError`).
        """
        if tuple(sigma0) != RIGID:
            raise InputError("the thermal plant starts with both segments rigid")
        self.t_s = 0.0
        self.q = np.asarray(q0, dtype=float).copy()
        self.thermal: FibreThermal | NodalFibreThermal = (
            NodalFibreThermal(self.robot) if self.options.segments == "nodal"
            else FibreThermal(self.robot))
        self._rng = np.random.default_rng(self.options.seed)
        self._sensor_rng = np.random.default_rng([self.options.seed, 1])
        self._camera = (Camera(self.robot, np.random.default_rng([self.options.seed, 2]))
                        if self.options.sensors == "paper" else None)
        self._frames: tuple[CameraFrame, ...] = ()
        if self._camera is not None:
            self._camera.reset(0.0, self.q)
            self._frames = tuple(self._camera.step(0.0, self.q))
        self._encoders.reset()
        self._skid.reset()
        self._wheel_reading = np.zeros(4)
        self._pending_faults = sorted(self.options.faults, key=lambda f: f.at_s)
        self._stalled = np.zeros(4, dtype=bool)
        self._requested = ["rigid", "rigid"]
        self._request_since = [0.0, 0.0]
        self._band = ["rigid", "rigid"]
        self._unsettled_since: list[float | None] = [None, None]
        self._switches = [0, 0]
        self._heat_start_c = [float(c) for c in self.thermal.measured_c]
        self.last_v = np.zeros(5)
        self.last_omega = np.zeros(4)  # the wheels' effective speeds (after slip and stalls)
        self._omega_motor = np.zeros(4)  # the speeds the motors were commanded
        self.saturated = False
        self.fault: str | None = None
        return self.measure()

    @property
    def heater_energy_j(self) -> float:
        """Electrical energy spent in both heaters so far (J)."""
        return float(np.sum(self.thermal.heater_energy_j))

    @property
    def stiffness(self) -> tuple[str, str]:
        """Each segment's true state, from its alloy's melt fraction (never reported to a
        controller)."""
        return self.thermal.stiffness

    @property
    def heater_switches(self) -> tuple[int, int]:
        """How many times each segment's heater request has changed since the reset."""
        return (self._switches[0], self._switches[1])

    @property
    def skid_m(self) -> np.ndarray:
        """How far each wheel's contact point has slid along its rolling direction since the
        reset (m), shape (4,): zero with the rolling wheel rule and the exact model, but for
        slip and stalled wheels."""
        return self._skid.distance_m

    def telemetry(self) -> dict[str, np.ndarray]:
        """Per-step thermal signals to record: true and measured temperatures, melt fractions
        (the mean and the least and most molten part of each segment), heater currents (each
        shape (2,))."""
        th = self.thermal
        if isinstance(th, NodalFibreThermal):
            sections = th.section_melt_fraction
            mean, low, high = sections.mean(axis=1), sections.min(axis=1), sections.max(axis=1)
        else:
            mean = low = high = th.melt_fraction
        return {
            "temperature_c": np.array(th.temperature_c, dtype=float),
            "measured_c": np.array(th.measured_c, dtype=float),
            "melt_fraction": np.array(mean, dtype=float),
            "melt_min": np.array(low, dtype=float),
            "melt_max": np.array(high, dtype=float),
            "heater_current_a": np.array(th.heater_current_a, dtype=float),
            "setpoint_c": np.array(th.setpoint_c, dtype=float),
        }

    def measure(self) -> Measurement:
        """The current reading: time, the configuration (exact under the ideal sensors) or the
        camera frames that arrived in the last period, the thermistors' ADC counts (with the
        robot file's noise), the heater currents, the encoders' wheel speeds and any fault."""
        noise_v = self.robot.thermal.thermistor_noise_v
        noise = noise_v * self._sensor_rng.standard_normal(2) if noise_v > 0 else None
        counts = adc_counts(self.robot, self.thermal.measured_c, noise)
        q = self.q.copy() if self._camera is None else None
        return Measurement(self.t_s, q, counts,
                           np.array(self.thermal.heater_current_a, dtype=float),
                           self._wheel_reading.copy(), self.fault, frames=self._frames)

    def _inject_due_faults(self) -> None:
        while self._pending_faults and self._pending_faults[0].at_s <= self.t_s + 1e-12:
            f = self._pending_faults.pop(0)
            if f.kind == "wheel_stall":
                self._stalled[f.index] = True
            else:
                self.thermal.inject(f.index, f.kind)

    def _move(self, u: Command) -> None:
        mode, cols = motion_mode(self.thermal.stiffness)
        v_cmd = np.zeros(5)
        cmd = np.asarray(u.v, dtype=float)
        if np.all(np.isfinite(cmd)):
            v_cmd[cols] = cmd[cols]
        self.saturated = False
        if not cols:
            self.last_v, self.last_omega, self._omega_motor = np.zeros(5), np.zeros(4), np.zeros(4)
            self._wheel_reading = self._encoders.step(self.last_omega, self.dt_s)
            return
        if not v_cmd.any() and not self._omega_motor.any():
            self._rest()
        else:
            self._drive(mode, cols, v_cmd)

    def _drive(self, mode: tuple[int, int], cols: list[int], v_cmd: np.ndarray) -> None:
        """A period in which the wheels turn (or are asked to): the allocation, slip, a stalled
        wheel, the motion and its self-collision check."""
        vmat = np.asarray(self._V(self.q, mode))
        mask = np.zeros(5)
        mask[cols] = 1.0
        vmat = vmat * mask  # inputs the state does not allow drive no wheel
        alloc = self._allocator.allocate(vmat, v_cmd, self._omega_motor, self.dt_s)
        self.saturated = bool(alloc.saturated)
        self._omega_motor = np.asarray(alloc.omega, dtype=float)
        omega_eff = self._omega_motor.copy()
        if self.options.slip_sigma > 0:
            omega_eff *= 1.0 + self.options.slip_sigma * self._rng.standard_normal(4)
        omega_eff[self._stalled] = 0.0
        v_act = np.zeros(5)
        held = self._stalled if mode != RIGID else np.zeros(4, dtype=bool)
        v_act[cols] = _achieved_input(vmat[:, cols], omega_eff, held)
        if np.any(v_act):
            self._skid.update(self.q, mode, v_act, omega_eff, self.dt_s)
        q_next = move_step(self._kin, self.robot, self.q, mode, v_act, self.dt_s)
        if collides(self.robot, self.q, q_next):
            self.fault = "lu_collision"
        elif np.all(np.isfinite(q_next)):
            self.q = q_next
        self.last_v, self.last_omega = v_act, omega_eff
        self._wheel_reading = self._encoders.step(omega_eff, self.dt_s)

    def _rest(self) -> None:
        """A period with the wheels at rest and asked to stay so (most of a task: the segments
        heat or cool). Nothing moves; it is what the general step gives then, without its
        CasADi calls (the slip noise is still drawn, so the random stream is the same)."""
        self._allocator.rest()
        omega = np.zeros(4)
        if self.options.slip_sigma > 0:
            self._rng.standard_normal(4)
        self.last_v, self.last_omega = np.zeros(5), omega
        self._wheel_reading = self._encoders.step(omega, self.dt_s)

    def _band_of(self, measured_c: float) -> str:
        """The band a reading is in: ``"soft"`` above the liquidus, ``"rigid"`` below the
        solidus, each by ``settled_band_c``; ``"mushy"`` in between."""
        th, band = self.robot.thermal, self.options.settled_band_c
        if measured_c >= th.melting_point_c + band:
            return "soft"
        if measured_c <= th.solidus_c - band:
            return "rigid"
        return "mushy"

    def _monitor(self, requested: list[str]) -> None:
        opt = self.options
        if any(self.thermal.sensor_fault):
            self.fault = "thermistor_fault"
            return
        for j in (0, 1):
            if requested[j] != self._requested[j]:
                self._requested[j] = requested[j]
                self._request_since[j] = self.t_s
                self._heat_start_c[j] = float(self.thermal.measured_c[j])
                self._switches[j] += 1
            measured = float(self.thermal.measured_c[j])
            settled = self._band_of(measured)
            elapsed = self.t_s - self._request_since[j]
            below_melting = measured < self.robot.thermal.melting_point_c - _PLATEAU_BAND_C
            if (requested[j] == "soft" and settled != "soft" and elapsed >= opt.heater_check_s
                    and below_melting):  # on the melting plateau the reading rightly stays flat
                if measured - self._heat_start_c[j] < opt.heater_min_rise_c:
                    self.fault = "heater_fault"
                    return
            if settled == requested[j]:
                self._unsettled_since[j] = None
            elif self._unsettled_since[j] is None or settled != self._band[j]:
                self._unsettled_since[j] = self.t_s - self.dt_s  # progress: a new band
            self._band[j] = settled
            since = self._unsettled_since[j]
            if since is not None and self.t_s - since > self._timeout_s:
                self.fault = "transition_timeout"
                return

    def make_step(self, u: Command) -> Measurement:
        """Apply ``u`` for one control period of ``dt_s``.

        Injects the faults now due, drives the wheels with the inputs the segments' current
        state allows (allocated under the motor limits, then slip and stalled wheels), steps
        both segments' heaters towards the requested stiffness and checks for heater,
        thermistor and transition-timeout faults.

        Parameters
        ----------
        u : Command
            The requested stiffness of each segment and the input ``[v1, v2, u0, v0, r0]``.

        Returns
        -------
        Measurement
            The reading at the end of the step.
        """
        self._inject_due_faults()
        self._move(u)
        requested = ["soft" if int(s) else "rigid" for s in u.sigma]
        self.thermal.step(request_setpoints(self.robot, u.sigma, u.warm), self.dt_s)
        self.t_s += self.dt_s
        if self._camera is not None:
            self._frames = tuple(self._camera.step(self.t_s, self.q))
        self._monitor(requested)
        return self.measure()

