"""Estimators: from the robot's measurements to the estimate a controller acts on.

Each implements :class:`~twosr_mpc.loop.interfaces.Estimator` and is built with the
controller's robot, never the plant's. :func:`default_estimator` picks the one that fits a
plant's sensors.
"""

from twosr_mpc.config.params import Robot
from twosr_mpc.estimators.commanded import CommandedStiffness
from twosr_mpc.estimators.open_loop import OpenLoopThermal
from twosr_mpc.estimators.sensor import SensorEstimator, SensorOptions
from twosr_mpc.estimators.thermal import ThermalBelief, ThermalEKF, ThermalEKFOptions
from twosr_mpc.loop.interfaces import Estimator, Measurement

__all__ = ["CommandedStiffness", "OpenLoopThermal", "SensorEstimator", "SensorOptions",
           "ThermalEKF", "ThermalEKFOptions", "ThermalBelief", "default_estimator"]


def default_estimator(robot: Robot, y0: Measurement) -> Estimator:
    """The estimator for a plant's sensors, from its first measurement: the sensor estimator
    (the adaptive thermal filter) when it reads thermistors, else the commanded stiffness (a
    plant whose stiffness follows the command at once)."""
    if y0.thermistor_counts is None:
        return CommandedStiffness()
    return SensorEstimator(robot)
