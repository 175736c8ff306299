"""Redo the thermal model's controller design and calibration, and print the values.

The ``[thermal]`` section of the robot file holds the results (they are not computed at import
time); this script reproduces them from the other parameters:

1. Design of the cascaded PI at the soft hold point (metal at the soft set-point, molten), with
   python-control (``twosr_mpc.analysis.margins.loop_margins``):

   * inner loop: integral time = driver_time_constant_s (the PI zero cancels the driver lag), and
     Kp so that the closed loop has the time constant ``INNER_TAU_S``;
   * outer loop: integral time ``OUTER_TI_S``, Kp so that the phase margin is ``OUTER_PM_DEG``,
     back-calculation tracking time ``OUTER_TI_S / 2``.

2. Calibration of the two least-known physical parameters, ``coil_resistance_ohm`` (the part of
   the paper's 4.9 V / 0.9 A circuit resistance inside the segment) and
   ``metal_ambient_conductance_w_k`` (the heat loss), so that the simulated melt from 22 °C and
   solidification from 65 °C take the paper's ``melt_time_s`` and ``solidify_time_s``
   (scipy.optimize.least_squares on ``twosr_mpc.model.thermal.transition_times``).

Design and calibration depend on each other a little (the operating point moves with the
parameters), so the two are repeated until the values settle. The file's gains are these,
rounded.

Usage: ``python benchmarks/calibrate_thermal.py [--robot FILE]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
from scipy.optimize import brentq, least_squares

from twosr_mpc import Robot, load_robot
from twosr_mpc.analysis.margins import loop_margins
from twosr_mpc.model.thermal import _operating_point, segment_constants, transition_times

INNER_TAU_S = 0.02
OUTER_TI_S = 10.0
OUTER_PM_DEG = 60.0
START_C = 22.0
ROUNDS = 3


def with_thermal(robot: Robot, **values: float) -> Robot:
    """A copy of ``robot`` with some ``[thermal]`` values replaced."""
    return dataclasses.replace(robot, thermal=dataclasses.replace(robot.thermal, **values))


def design_gains(robot: Robot) -> Robot:
    """The PI gains of the design rules above, at the soft hold point."""
    th = robot.thermal
    op = _operating_point(robot, th.soft_setpoint_c)
    kp_i = op["circuit_resistance_ohm"] * th.driver_time_constant_s / INNER_TAU_S
    robot = with_thermal(robot, inner_kp_v_per_a=kp_i,
                         inner_ki_v_per_a_s=kp_i / th.driver_time_constant_s)

    def pm_error(log_kp: float) -> float:
        kp = math.exp(log_kp)
        trial = with_thermal(robot, outer_kp_a_per_k=kp, outer_ki_a_per_k_s=kp / OUTER_TI_S)
        return loop_margins(trial)["outer"]["phase_margin_deg"] - OUTER_PM_DEG

    # the phase margin peaks at a moderate gain; take the faster of the two gains that give
    # OUTER_PM_DEG, between the peak and the first larger gain below the target
    grid = np.linspace(math.log(1e-3), math.log(10.0), 41)
    errors = [pm_error(g) for g in grid]
    peak = int(np.argmax(errors))
    if errors[peak] < 0.0:
        raise SystemExit(f"no outer gain reaches a {OUTER_PM_DEG:g} deg phase margin")
    above = next(i for i in range(peak, len(grid)) if errors[i] < 0.0)
    kp_o = math.exp(brentq(pm_error, grid[peak], grid[above], xtol=1e-6))
    return with_thermal(robot, outer_kp_a_per_k=kp_o, outer_ki_a_per_k_s=kp_o / OUTER_TI_S,
                        outer_tracking_time_s=OUTER_TI_S / 2.0)


def calibrate(robot: Robot) -> Robot:
    """Fit coil_resistance_ohm and metal_ambient_conductance_w_k to the paper's two times."""
    th = robot.thermal

    def residual(x):
        trial = with_thermal(robot, coil_resistance_ohm=float(x[0]),
                             metal_ambient_conductance_w_k=float(x[1]))
        t = transition_times(trial, START_C)
        return [t["melt_s"] / th.melt_time_s - 1.0, t["solidify_s"] / th.solidify_time_s - 1.0]

    x0 = [th.coil_resistance_ohm, th.metal_ambient_conductance_w_k]
    upper = [th.circuit_resistance_ohm, th.coil_metal_conductance_w_k]
    lower = [0.1, 1e-4]
    x0 = [min(max(v, 1.01 * lo), 0.99 * hi) for v, lo, hi in zip(x0, lower, upper, strict=True)]
    fit = least_squares(residual, x0, bounds=(lower, upper), x_scale=[1.0, 0.01],
                        xtol=1e-10, ftol=1e-10)
    return with_thermal(robot, coil_resistance_ohm=float(fit.x[0]),
                        metal_ambient_conductance_w_k=float(fit.x[1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", help="robot TOML file (default: the prototype)")
    args = parser.parse_args()
    robot = load_robot(args.robot)
    for _ in range(ROUNDS):
        robot = calibrate(design_gains(robot))
    th = robot.thermal
    k = segment_constants(robot)
    times = transition_times(robot, START_C)
    margins = loop_margins(robot)
    rigid = loop_margins(robot, th.rigid_setpoint_c)
    print("[thermal] values (CALIBRATED / designed):")
    for key in ("coil_resistance_ohm", "metal_ambient_conductance_w_k", "inner_kp_v_per_a",
                "inner_ki_v_per_a_s", "outer_kp_a_per_k", "outer_ki_a_per_k_s",
                "outer_tracking_time_s"):
        print(f"  {key} = {getattr(th, key):.6g}")
    print(f"lead resistance {k.lead_resistance_ohm:.3f} ohm; coil wire "
          f"~{k.coil_wire_length_m:.2f} m of 0.1 mm copper")
    print(f"metal {k.metal_mass_kg * 1e3:.2f} g, sensible {k.metal_heat_capacity_j_k:.3f} J/K "
          f"(with the tube), latent {k.latent_heat_j:.1f} J; rod {k.rod_heat_capacity_j_k:.3f} J/K")
    print(f"from {START_C:g} C: molten after {times['melt_s']:.2f} s "
          f"(paper {th.melt_time_s:g}); solid after {times['solidify_s']:.2f} s "
          f"(paper {th.solidify_time_s:g})")
    for name, m in (("inner", margins["inner"]), ("outer", margins["outer"]),
                    ("outer at the rigid set-point", rigid["outer"])):
        print(f"{name}: GM {m['gain_margin_db']:.1f} dB, PM {m['phase_margin_deg']:.1f} deg, "
              f"crossover {m['gain_crossover_rad_s']:.3g} rad/s, rise {m['rise_time_s']:.3g} s, "
              f"overshoot {m['overshoot_pct']:.1f} %")


if __name__ == "__main__":
    main()
