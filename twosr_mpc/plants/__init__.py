"""Plants: they keep the truth. The ideal kinematic plant and the full thermal plant, the
wheel-allocation QP they drive the wheels through, and the faults that can be injected.

Each plant takes a :class:`~twosr_mpc.loop.interfaces.Command` and returns a
:class:`~twosr_mpc.loop.interfaces.Measurement` one control period later; the period is the
plant's (:attr:`PlantOptions.dt_s`), and controllers receive it from there.
"""

from __future__ import annotations

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError
from twosr_mpc.plants.faults import FAULTS, FaultSpec
from twosr_mpc.plants.ideal import IdealPlant
from twosr_mpc.plants.thermal import MAX_SLIP_SIGMA, PlantOptions, ThermalPlant

__all__ = ["IdealPlant", "ThermalPlant", "PlantOptions", "FaultSpec", "FAULTS", "MAX_SLIP_SIGMA",
           "PLANTS", "make_plant"]

#: The plants by name, as the command line offers them.
PLANTS = ("thermal", "ideal")


def make_plant(robot: Robot, model: str = "exact", plant: str = "thermal",
               options: PlantOptions | None = None) -> IdealPlant | ThermalPlant:
    """A plant by name: ``"thermal"`` (the full plant) or ``"ideal"`` (instant stiffness)."""
    options = options or PlantOptions()
    if plant == "thermal":
        return ThermalPlant(robot, model, options)
    if plant == "ideal":
        return IdealPlant(robot, model, options.dt_s)
    raise InputError(f"unknown plant {plant!r}: choose one of {', '.join(PLANTS)}")
