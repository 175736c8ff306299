"""Conforming a segment to a cylinder (the paper's Fig. 8(a)), planned by the MPC.

The scenario ``cylinder-vss1-r30`` (``models/scenarios.toml``) bends VSS1 to the curvature
1 / r of a cylinder of radius r = 30 mm standing on the segment's concave side, tangent to the
fibre where the segment meets the middle link, while the robot moves 10 mm towards it. The
cylinder is drawn where the target puts it, and the distance of the final segment's arc from its
surface is measured. Writes into ``out_dir``:

* ``<case>.png``: the run (the robot at several instants, the target, the body's path) with the
  cylinder, and a close-up of the final configuration;
* ``<case>.gif``: an animation of the run with the cylinder.

Run ``python examples/conform_cylinder.py [OUT_DIR]`` (about 20 s); the pictures go to OUT_DIR,
by default ``./out``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

import twosr_mpc
from twosr_mpc.config.suites import find_case
from twosr_mpc.loop.result import RunResult
from twosr_mpc.model.geometry import robot_outline
from twosr_mpc.simulate import solve
from twosr_mpc.viz.animation import animate
from twosr_mpc.viz.plotting import draw_robot, draw_trajectory

MM = 1000.0
CYLINDER_STYLE = {"facecolor": "#d9d9d9", "edgecolor": "#606060", "linewidth": 1.5,
                  "hatch": "//", "zorder": 1.5}
CLOSE_UP_MM = 70.0  # half-width of the close-up window around the cylinder


def cylinder(target: np.ndarray, robot: twosr_mpc.Robot) -> tuple[int, float, np.ndarray]:
    """The segment a target bends (the one with the larger curvature), the radius of the
    cylinder it conforms to and the cylinder's centre in the world (m).

    A segment of curvature kappa > 0 leaves the middle link's end at body (-+l0/2, 0) along the
    body's x axis and curls towards +y, so it lies on the circle of radius 1/kappa centred at
    body (-+l0/2, 1/kappa).
    """
    j = int(np.argmax(np.abs(target[3:])))
    kappa = float(target[3 + j])
    if kappa <= 0.0:
        raise twosr_mpc.InputError("a cylinder scenario bends a segment to a positive curvature")
    radius = 1.0 / kappa
    x_body = (-1.0 if j == 0 else 1.0) * robot.geometry.middle_link_m / 2.0
    c, s = math.cos(target[2]), math.sin(target[2])
    centre = target[:2] + np.array([c * x_body - s * radius, s * x_body + c * radius])
    return j, radius, centre


def main(out_dir: str | Path = "out", case: str = "cylinder-vss1-r30",
         max_frames: int = 100) -> tuple[list[Path], RunResult, float]:
    """Solve a cylinder scenario with the MPC, draw it with the cylinder and animate it.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the pictures (created if missing).
    case : str
        ``"cylinder-vss1-r30"``, ``"cylinder-vss1-r50"``, ``"cylinder-vss2-r30"`` or
        ``"cylinder-vss2-r50"``.
    max_frames : int
        At most this many animation frames.

    Returns
    -------
    paths : list of Path
        The PNG and the GIF written.
    run : RunResult
        The MPC's run.
    gap_m : float
        The largest distance of the final bent segment from the cylinder's surface (m).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = twosr_mpc.load_robot()
    task = find_case(case, robot)
    run = solve(task, robot, "mpc")
    j, radius, centre = cylinder(task.target_q, robot)
    arc = robot_outline(run.q[-1], robot)[f"segment{j + 1}"]
    gap_m = float(np.max(np.abs(np.hypot(*(arc - centre).T) - radius)))

    def draw_cylinder(ax, *_):
        return [ax.add_patch(Circle(tuple(centre * MM), radius * MM, **CYLINDER_STYLE))]

    fig = Figure(figsize=(13.0, 6.5), layout="constrained")
    ax_run, ax_zoom = fig.subplots(1, 2, width_ratios=(1.4, 1.0))
    draw_trajectory(ax_run, run.to_dict(), robot, snapshots=4)
    draw_cylinder(ax_run)
    ax_run.set_title(f"{case}: reached in {run.task_time_s:.1f} s" if run.success
                     else f"{case}: not reached ({run.status})", fontsize=11)
    draw_robot(ax_zoom, run.q[-1], run.sigma[-1], robot, scale=MM)
    draw_cylinder(ax_zoom)
    ax_zoom.set_xlim(centre[0] * MM - CLOSE_UP_MM, centre[0] * MM + CLOSE_UP_MM)
    ax_zoom.set_ylim(centre[1] * MM - CLOSE_UP_MM, centre[1] * MM + CLOSE_UP_MM)
    ax_zoom.set_aspect("equal")
    ax_zoom.grid(True, color="#e6e6e6", linewidth=0.6)
    ax_zoom.set_xlabel("x (mm)")
    ax_zoom.set_title(f"final: VSS{j + 1} on the r = {radius * MM:.0f} mm cylinder, "
                      f"largest gap {gap_m * MM:.2f} mm", fontsize=11)
    figure = out / f"{case}.png"
    fig.savefig(figure, dpi=80)

    info = animate(run, robot, out / f"{case}.gif", max_frames=max_frames,
                   overlay=draw_cylinder)
    return [figure, info.path], run, gap_m


if __name__ == "__main__":
    written, result, gap = main(*sys.argv[1:2])
    print(f"{result.task.name}: {result.status} in {result.t[-1]:.1f} s, "
          f"largest gap to the cylinder {gap * MM:.2f} mm")
    print("wrote", ", ".join(str(p) for p in written))
