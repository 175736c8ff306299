"""Gripping a 40 mm cube between the two LUs and carrying it (the paper's Fig. 8(b)).

``cube-grasp`` (``models/scenarios.toml``) bends both segments from straight to 37.91 1/m with
the body still, so that the LUs swing up on either side and close on the cube; then the rigid
robot, its shape locked, drives 10 cm along +y holding it: the carry starts where the grasp
ended and goes to the target of ``cube-carry``. Both are planned by the MPC through the thermal
plant. The cube is drawn centred between the two LU blocks once they have closed on it, and
moves with the body while it is carried. Writes into ``out_dir``:

* ``cube.png``: the grasp and the carry, with the cube and the gap left between the LUs;
* ``cube_grasp.gif`` and ``cube_carry.gif``: animations of the two runs with the cube (the carry,
  a second long, in slow motion).

Run ``python examples/grasp_and_carry_cube.py [OUT_DIR]`` (about 30 s); the pictures go to OUT_DIR,
by default ``./out``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

import twosr_mpc
from twosr_mpc.config.suites import find_case
from twosr_mpc.config.tasks import Task
from twosr_mpc.loop.result import RunResult
from twosr_mpc.model.geometry import robot_outline
from twosr_mpc.simulate import solve
from twosr_mpc.viz.animation import animate
from twosr_mpc.viz.plotting import draw_trajectory

MM = 1000.0
CUBE_SIDE_M = 0.040
CUBE_STYLE = {"facecolor": "#f4d03f", "edgecolor": "#7d6608", "linewidth": 1.5, "alpha": 0.85,
              "zorder": 2.5}
CARRY_SPEED = 0.2  # the carry takes about a second: show it five times slower than real time


def _rotation(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def grip(q: np.ndarray, robot: twosr_mpc.Robot) -> tuple[np.ndarray, float]:
    """Where a cube held at configuration q sits, in the body frame, and the LUs' grip gap.

    Returns
    -------
    centre_body : ndarray, shape (2,)
        The centre of the two LU blocks' corners, in the body frame (m): the cube's centre.
    gap_m : float
        The smallest distance between the two LU blocks (m), which the cube's side must match.
    """
    outline = robot_outline(q, robot)
    blocks = [outline["lu1"][:-1], outline["lu2"][:-1]]  # the closed squares' four corners
    centre = np.concatenate(blocks).mean(axis=0)
    centre_body = _rotation(q[2]).T @ (centre - q[:2])

    def point_to_square(p: np.ndarray, square: np.ndarray) -> float:
        ends = np.roll(square, -1, axis=0)
        edge = ends - square
        u = np.clip(np.einsum("ij,ij->i", p - square, edge) / np.einsum("ij,ij->i", edge, edge),
                    0.0, 1.0)
        return float(np.min(np.hypot(*(square + u[:, None] * edge - p).T)))

    gap = min(point_to_square(p, blocks[1 - i]) for i in (0, 1) for p in blocks[i])
    return centre_body, gap


def cube_corners(q: np.ndarray, centre_body: np.ndarray) -> np.ndarray:
    """The cube's corners in the world (m) for a body at q holding it at centre_body."""
    half = CUBE_SIDE_M / 2.0
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return q[:2] + (square + centre_body) @ _rotation(q[2]).T


def main(out_dir: str | Path = "out", max_frames: int = 80
         ) -> tuple[list[Path], dict[str, RunResult], float]:
    """Grasp the cube, carry it, draw both and animate them.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the pictures (created if missing).
    max_frames : int
        Frames of each animation at most.

    Returns
    -------
    paths : list of Path
        The figure and the two animations written.
    runs : dict
        The MPC's runs, ``"grasp"`` and ``"carry"``.
    gap_m : float
        The grip gap between the LU blocks at the end of the grasp (m).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = twosr_mpc.load_robot()
    grasp = solve(find_case("cube-grasp", robot), robot, "mpc")
    carry_task = Task.from_arrays("cube-carry", grasp.q[-1],
                                  find_case("cube-carry", robot).target_q, robot)
    carry = solve(carry_task, robot, "mpc")
    runs = {"grasp": grasp, "carry": carry}
    held_at, gap_m = grip(grasp.q[-1], robot)

    def cube_while_grasping(ax, *_):
        # the cube stands still where the closed LUs will hold it
        return [ax.add_patch(Polygon(cube_corners(grasp.q[-1], held_at) * MM, **CUBE_STYLE))]

    def cube_while_carrying(ax, _t, q):
        return [ax.add_patch(Polygon(cube_corners(q, held_at) * MM, **CUBE_STYLE))]

    fig = Figure(figsize=(13.0, 7.0), layout="constrained")
    ax_grasp, ax_carry = fig.subplots(1, 2)
    for ax, (name, run) in zip((ax_grasp, ax_carry), runs.items(), strict=True):
        draw_trajectory(ax, run.to_dict(), robot, snapshots=3)
        verdict = (f"reached in {run.task_time_s:.1f} s" if run.success
                   else f"not reached ({run.status})")
        ax.set_title(f"{name}: {verdict}", fontsize=11)
    cube_while_grasping(ax_grasp)
    ax_grasp.set_title(ax_grasp.get_title() + f"; gap between the LUs {gap_m * MM:.1f} mm for a "
                       f"{CUBE_SIDE_M * MM:.0f} mm cube", fontsize=11)
    for q in (carry.q[0], carry.q[-1]):
        cube_while_carrying(ax_carry, 0.0, q)
    figure = out / "cube.png"
    fig.savefig(figure, dpi=80)

    grasp_gif = animate(grasp, robot, out / "cube_grasp.gif", max_frames=max_frames,
                        overlay=cube_while_grasping)
    carry_gif = animate(carry, robot, out / "cube_carry.gif", max_frames=max_frames,
                        speed=CARRY_SPEED, overlay=cube_while_carrying)
    return [figure, grasp_gif.path, carry_gif.path], runs, gap_m


if __name__ == "__main__":
    written, results, gap = main(*sys.argv[1:2])
    for label, res in results.items():
        print(f"{label}: {res.status} in {res.t[-1]:.2f} s")
    print(f"grip gap {gap * MM:.2f} mm for a {CUBE_SIDE_M * MM:.0f} mm cube")
    print("wrote", ", ".join(str(p) for p in written))
