"""The robot's estimator: the configuration as the camera gives it, the alloy's phase from the
thermistors.

:class:`SensorEstimator` hands the measured configuration on (exact in this simulator; the
camera's noise and latency are a later filter's) and runs the adaptive thermal filter
(:class:`~twosr_mpc.estimators.thermal.ThermalEKF`) on the thermistor counts and the sensed
heater currents. Its predictor is the filter's adapted model, so the delays a planner predicts
converge to the robot's own.

Each segment's stiffness, with its margins:

* **rigid** only when the filter is confident the alloy is fully solid (its upper bound
  ``H + z sigma_H`` at the solid end). On the robot the thermistor sits in the middle of the
  segment, which solidifies last, so this is safe.
* **soft** only when the filter has been confident the alloy is fully molten for ``dwell_s``
  seconds. The middle also melts first: the ends, which lose heat into the links, follow some
  seconds later (5.3 s on the prototype's nodal calibration), which a lumped model cannot see.
  The dwell starts at :attr:`SensorOptions.soft_dwell_s`, the robot's figure, and is learnt: a
  bend that was asked for and did not move the measured curvatures (the camera sees nothing
  bend) shows that a segment is not yet molten, so that segment counts as transitioning for
  :attr:`SensorOptions.retry_s` and is then tried again, and the dwell of both segments' next
  melts grows to the time that had passed, plus the retry (the segments are built alike). The
  retries are bounded in time, not in number: a bend that still moves nothing
  :attr:`SensorOptions.max_dwell_s` after the filter was first confident is not the alloy's
  doing (a stalled wheel, say, which the loop's watchdog then ends), and the segment stays soft.
  The bound is in time because how long the segment's ends lag its thermistor is a property of
  the robot (its room, its alloy), not of how often the bend is tried.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twosr_mpc.config.params import CONTROL_PERIOD_S, Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.errors import InputError, require_number
from twosr_mpc.estimators.configuration import ConfigurationEKF, ConfigurationEKFOptions
from twosr_mpc.estimators.thermal import ThermalBelief, ThermalEKF, ThermalEKFOptions
from twosr_mpc.loop.interfaces import Command, Estimate, Measurement, mode_of
from twosr_mpc.model.kinematics import get_kinematics
from twosr_mpc.model.modes import RIGID, RIGID_COLUMNS, SOFT_COLUMNS

__all__ = ["SensorEstimator", "SensorOptions", "bend_mode"]


@dataclass(frozen=True)
class SensorOptions:
    """Settings of :class:`SensorEstimator`.

    Attributes
    ----------
    soft_dwell_s : float
        How long the filter must have been confident that a segment is molten before it counts
        as soft (s): the time the whole segment lags its thermistor, measured on the robot
        (the prototype's nodal calibration: the ends melt 5.3 s after the thermistor's part;
        the filter itself says molten ~1 s after its model).
    retry_s : float
        After a bend asked of a segment moved nothing, it counts as transitioning for this long
        before it is tried again (s).
    max_dwell_s : float
        A bend that moves nothing this long after the filter was first confident that the
        segment is molten is no longer taken for an alloy not yet molten: the segment stays
        soft and the commanded motion that gets nowhere is the closed loop's to judge (its
        progress watchdog ends the task with ``"stalled"``, e.g. for a stalled wheel); the
        learnt dwell never grows beyond it either (s).
    probe_min_per_m : float
        A step's bend counts as asked for when the model predicts at least this change of a
        curvature (1/m) from the command.
    probe_ratio : float
        ... and as not moving when the measured change is below this fraction of the predicted.
    thermal : ThermalEKFOptions
        The filter's settings.
    configuration : ConfigurationEKFOptions
        The configuration filter's settings, under the camera.
    prior_sigma : tuple of 5 floats
        Under the camera, the configuration filter starts from the task's start with these
        standard deviations (m, m, rad, 1/m, 1/m), until the first frame arrives. ASSUMPTION:
        how well the start is known before the camera has seen the robot.
    """

    soft_dwell_s: float = 4.5
    retry_s: float = 1.0
    max_dwell_s: float = 60.0
    probe_min_per_m: float = 0.005
    probe_ratio: float = 0.1
    thermal: ThermalEKFOptions = ThermalEKFOptions()
    configuration: ConfigurationEKFOptions = ConfigurationEKFOptions()
    prior_sigma: tuple[float, float, float, float, float] = (0.005, 0.005, 0.05, 2.0, 2.0)

    def __post_init__(self) -> None:
        for name in ("soft_dwell_s", "retry_s", "max_dwell_s"):
            require_number(getattr(self, name), f"sensor option {name}", strict=False)
        require_number(self.probe_min_per_m, "sensor option probe_min_per_m")
        require_number(self.probe_ratio, "sensor option probe_ratio", maximum=1.0)


def bend_mode(melt_fraction: np.ndarray, sigma: tuple[int, int]) -> tuple[int, int]:
    """The mode a bend moves the robot in: each segment soft when it is more likely molten than
    solid (its estimated melt fraction above one half). The wheels turn only while no segment
    is part-molten, so each is one or the other. When neither looks molten, the command's
    stiffness ``sigma`` (something must be soft for the wheels of a bend to turn).

    Neither the LU speeds the bend uses (a one-soft mode uses both: the other unit's speed is a
    Case-2 motion about the rigid segment), nor the command's stiffness, nor the estimator's
    labels decide. A planner may heat the next segment while it bends this one (the MPC does),
    and that segment is still solid: taken soft, the filter moved the body with the bend,
    0.08 rad and 2.5 1/m off within half a second on paper-5. The estimator calls a segment
    transitioning for a while after a bend that moved nothing, though it may be molten: taken
    solid, a bend the alloy let go within that while left the estimate 7 1/m off. And a bend
    whose other LU moves is no sign that the other segment is soft: taken so, greedy's paper-5
    went 16 1/m off and stalled.
    """
    soft = (int(float(melt_fraction[0]) > 0.5), int(float(melt_fraction[1]) > 0.5))
    return soft if any(soft) else (int(sigma[0]), int(sigma[1]))


class SensorEstimator:
    """Configuration passed on, thermal state by the adaptive EKF, stiffness with margins.

    Parameters
    ----------
    robot : Robot
        The controller's robot (the filter's model), never the plant's.
    model : {"exact", "paper"}
        The kinematic model the bend check predicts with.
    options : SensorOptions, optional
    """

    name = "sensor"

    def __init__(self, robot: Robot, model: str = "exact",
                 options: SensorOptions | None = None) -> None:
        self.robot = robot
        self.options = options or SensorOptions()
        self.filter = ThermalEKF(robot, self.options.thermal)
        self.filter.prepare(CONTROL_PERIOD_S)  # built now, not in the first control step
        self.model = model
        #: the configuration filter, under the camera (built at the first reading without q)
        self.configuration: ConfigurationEKF | None = None
        self._soft_resolution = 0.0
        self._kin = get_kinematics(robot, model)
        self._reset_state(0.0)
        self.beliefs: list[ThermalBelief] = []

    def _reset_state(self, t_s: float) -> None:
        self._t_s = t_s
        self._dwell = [self.options.soft_dwell_s] * 2
        self._molten_since: list[float | None] = [None, None]
        self._retry_at = [t_s, t_s]
        self._last: Estimate | None = None
        self._moving_mode: tuple[int, int] | None = None
        self._odometry_dq = np.zeros(5)
        self.failed_bends = [0, 0]

    @property
    def dwell_s(self) -> tuple[float, float]:
        """Each segment's present dwell (s)."""
        return (self._dwell[0], self._dwell[1])

    def _stiffness(self, t_s: float, belief: ThermalBelief) -> tuple[str, str]:
        out = []
        for j in (0, 1):
            state = belief.stiffness[j]
            if state != "soft":
                self._molten_since[j] = None
                out.append(state)
                continue
            since = self._molten_since[j]
            if since is None:
                since = self._molten_since[j] = t_s
            ready = t_s - since >= self._dwell[j] - 1e-9 and t_s >= self._retry_at[j] - 1e-9
            out.append("soft" if ready else "transitioning")
        return (out[0], out[1])

    def _soft_wait(self, t_s: float, stiffness: tuple[str, str]) -> tuple[float, float]:
        out = []
        for j in (0, 1):
            since = self._molten_since[j]
            if stiffness[j] == "soft":
                out.append(0.0)
            elif since is None:
                out.append(self._dwell[j])
            else:
                out.append(max(0.0, self._dwell[j] - (t_s - since), self._retry_at[j] - t_s))
        return (out[0], out[1])

    def _configuration(self, y: Measurement) -> tuple[np.ndarray, np.ndarray | None]:
        """The configuration and its covariance: measured (None), or the filter's."""
        if self.configuration is None:
            if y.q is None:
                raise InputError("the measurement carries neither a configuration nor a "
                                 "camera filter to estimate it")
            return y.q, None
        return self.configuration.mean, self.configuration.covariance

    def _estimate(self, y: Measurement, belief: ThermalBelief) -> Estimate:
        stiffness = self._stiffness(y.t_s, belief)
        q, cov = self._configuration(y)
        x = Estimate(y.t_s, q, stiffness,
                     melt_fraction=belief.melt_fraction, melt_sigma=belief.melt_sigma,
                     temperature_c=belief.temperature_c, predictor=self.filter.predictor,
                     soft_wait_s=self._soft_wait(y.t_s, stiffness), fault=y.fault,
                     q_covariance=cov,
                     soft_curvature_sigma=self._soft_resolution)
        self._last = x
        return x

    def _track(self, u: Command, y: Measurement) -> None:
        """Under the camera: predict the configuration over the step from the encoders, then
        apply the frames that arrived. The wheels turn only in a mode the alloy allows, so while
        they turn the robot moves in the mode of the command that turns them (the last command
        with an input, while the motors spin down): rigid for a body twist (a planner may drive
        while it heats a segment), and for a bend the mode :func:`bend_mode` gives. At rest the
        mode does not matter to the motion."""
        ekf, last = self.configuration, self._last
        if ekf is None or last is None:
            return
        if y.wheel_speed_rad_s is None:
            raise InputError("the camera's configuration filter needs the wheel encoders")
        v = np.asarray(u.v, dtype=float)
        if np.any(v[list(RIGID_COLUMNS)]):  # a body twist drives the rigid robot only
            self._moving_mode = RIGID
        elif np.any(v[list(SOFT_COLUMNS)]):  # a bend: in the mode the melt fractions give
            melt = (last.melt_fraction if last.melt_fraction is not None else
                    np.array([float(s == "soft") for s in last.stiffness]))
            self._moving_mode = bend_mode(melt, (int(u.sigma[0]), int(u.sigma[1])))
        turning = bool(np.any(np.asarray(y.wheel_speed_rad_s, dtype=float)))
        mode = self._moving_mode if turning else mode_of(last.stiffness)
        soft = (last.stiffness[0] == "soft", last.stiffness[1] == "soft")
        before = ekf.mean
        ekf.predict(mode, y.wheel_speed_rad_s, y.t_s - ekf.t_s, soft)
        self._odometry_dq = ekf.mean - before  # what the wheels moved, before any frame
        for frame in y.frames:
            ekf.correct(frame)

    def _check_bend(self, u: Command, y: Measurement) -> None:
        """A bend asked of soft segments that did not move the measured curvatures (under the
        camera, the curvatures as the wheels moved them): those segments are not molten yet
        (tried again ``retry_s`` later; both segments' dwell of the
        next melt grows to what this one needed)."""
        last = self._last
        if last is None:
            return
        mode = mode_of(last.stiffness)
        if mode is None or mode == (0, 0):
            return
        v = np.zeros(5)
        v[list(SOFT_COLUMNS)] = np.asarray(u.v, dtype=float)[list(SOFT_COLUMNS)]
        if not np.any(v) or not np.all(np.isfinite(v)):
            return
        dt = y.t_s - last.t_s
        predicted = (self._kin.jacobian(np.asarray(last.q, dtype=float), mode) @ v)[3:] * dt
        if self.configuration is None:  # the exact configuration: what moved
            measured = np.asarray(y.q, dtype=float)[3:] - np.asarray(last.q, dtype=float)[3:]
        else:  # the camera: what the wheels moved (a frame's noise is no bend)
            measured = self._odometry_dq[3:]
        o = self.options
        for j in (0, 1):
            since = self._molten_since[j]
            if (last.stiffness[j] != "soft" or abs(predicted[j]) < o.probe_min_per_m
                    or since is None or y.t_s - since > o.max_dwell_s + 1e-9):
                continue
            if abs(measured[j]) < o.probe_ratio * abs(predicted[j]):
                self.failed_bends[j] += 1
                self._retry_at[j] = y.t_s + o.retry_s
                learnt = min(y.t_s - since + o.retry_s, o.max_dwell_s)
                self._dwell = [max(d, learnt) for d in self._dwell]

    def reset(self, task: Task, y0: Measurement) -> Estimate:
        """Start a new task from the first reading (taken at room temperature).

        Raises
        ------
        InputError
            When the measurement carries no thermistor reading.
        """
        if y0.thermistor_counts is None:
            raise InputError("the sensor estimator needs thermistor readings")
        self._reset_state(y0.t_s)
        self.configuration = None
        self._soft_resolution = 0.0
        if y0.q is None:  # the camera: the filter starts from the task's start
            self.configuration = ConfigurationEKF(self.robot, self.model,
                                                  self.options.configuration)
            self.configuration.reset(y0.t_s, task.start_q, self.options.prior_sigma)
            self._soft_resolution = self.configuration.soft_curvature_resolution()
            for frame in y0.frames:
                self.configuration.correct(frame)
        belief = self.filter.reset(y0.thermistor_counts)
        self.beliefs = [belief]
        return self._estimate(y0, belief)

    def make_step(self, u: Command, y: Measurement) -> Estimate:
        """Advance the filter over the elapsed time with the sensed heater currents, take the
        reading, and check that a bend asked for moved the curvatures."""
        if y.thermistor_counts is None or y.heater_current_a is None:
            raise InputError("the sensor estimator needs thermistor readings and heater currents")
        dt = y.t_s - self._t_s
        self._t_s = y.t_s
        belief = self.filter.update(dt, y.heater_current_a, y.thermistor_counts)
        self.beliefs.append(belief)
        self._track(u, y)
        self._check_bend(u, y)
        return self._estimate(y, belief)
