"""twosr_mpc: kinematics, planners and closed-loop simulation of the 2SR soft-rigid mobile agent.

The configuration is ``q = [x_m, y_m, phi_rad, kappa1_per_m, kappa2_per_m]``, the stiffness
``sigma = [s1, s2]`` (0 rigid, 1 soft) and the input ``v = [v1, v2, u0, v0, r0]``.

The package is laid out as the closed loop (``docs/architecture.md``): :mod:`~twosr_mpc.config`
(robot parameters, tasks, suites), :mod:`~twosr_mpc.model` (CasADi model, no solvers),
:mod:`~twosr_mpc.plants` (they keep the truth), :mod:`~twosr_mpc.estimators`,
:mod:`~twosr_mpc.controllers` (greedy, MPC), :mod:`~twosr_mpc.loop` (interfaces, simulator,
result), :mod:`~twosr_mpc.analysis`, :mod:`~twosr_mpc.viz` and :mod:`~twosr_mpc.cli`.

The model's modules are also reachable from the top, as before the layout had rooms:
``from twosr_mpc import geometry, wheels, kinematics, thermal`` (each imported on first use).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from twosr_mpc.config.params import Robot, load_robot
from twosr_mpc.errors import ConfigError, InputError, TwosrError

__all__ = ["load_robot", "Robot", "TwosrError", "ConfigError", "InputError", "__version__"]
__version__ = "0.1.0"

#: Short names of the model's modules, imported on first use (they load CasADi).
_MODEL_MODULES = {name: f"twosr_mpc.model.{name}"
                  for name in ("geometry", "wheels", "kinematics", "thermal", "modes", "spiral",
                               "collision")}


def __getattr__(name: str) -> ModuleType:
    if name in _MODEL_MODULES:
        module = importlib.import_module(_MODEL_MODULES[name])
        globals()[name] = module
        return module
    raise AttributeError(f"module 'twosr_mpc' has no attribute {name!r}")
