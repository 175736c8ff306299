"""One of the paper's pose-shape tasks solved by the MPC and by the paper's greedy planner.

Both planners run through the thermal plant (each segment takes about 100 s to melt and 90 s to
solidify), so the task time is mostly spent waiting for the alloy; the MPC plans the heaters so
that it waits less. Writes into ``out_dir``:

* ``<case>_mpc_vs_greedy.png``: the two runs side by side (the robot at several instants over
  the dashed target, the body's path) with their task times, and below them when each segment
  was not rigid;
* ``<case>_mpc.gif``: an animation of the MPC run.

Run ``python examples/pose_shape_formation.py [OUT_DIR]`` (about 30 s); the pictures go to OUT_DIR,
by default ``./out``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import twosr_mpc
from twosr_mpc.config.suites import find_case
from twosr_mpc.loop.result import RunResult
from twosr_mpc.simulate import solve
from twosr_mpc.viz.animation import DEFAULT_MAX_FRAMES, animate
from twosr_mpc.viz.plotting import MODE_COLORS, draw_trajectory

PLANNERS = ("mpc", "greedy")
SNAPSHOTS = 5
#: Colour of a segment's "not rigid" bar in the timeline: that of the mode with only it soft.
SEGMENT_COLORS = (MODE_COLORS[(1, 0)], MODE_COLORS[(0, 1)])


def _timeline(ax, runs: dict[str, RunResult]) -> None:
    """One row per planner and segment: a bar wherever the segment was not rigid."""
    labels = []
    for row, (planner, res) in enumerate(runs.items()):
        for j in (0, 1):
            y = 3 * row + j
            soft = res.sigma[:, j].astype(bool)
            edges = np.flatnonzero(np.diff(np.r_[0, soft.astype(int), 0]))
            spans = [(res.t[a], res.t[min(b, len(res.t) - 1)] - res.t[a])
                     for a, b in zip(edges[::2], edges[1::2], strict=True)]
            ax.broken_barh(spans, (y - 0.4, 0.8), color=SEGMENT_COLORS[j])
            labels.append((y, f"{planner} VSS{j + 1}"))
        ax.axvline(res.t[-1], ymin=0, ymax=1, color="black", linewidth=0.8, linestyle=":")
    ax.set_yticks([y for y, _ in labels], [text for _, text in labels], fontsize=8)
    ax.set_xlim(0.0, max(res.t[-1] for res in runs.values()))
    ax.set_xlabel("t (s)")
    ax.set_title("when each segment was not rigid (melting, molten or solidifying); "
                 "dotted: task end",
                 fontsize=10)
    ax.invert_yaxis()


def main(out_dir: str | Path = "out", case: str = "paper-3",
         max_frames: int = DEFAULT_MAX_FRAMES) -> tuple[list[Path], dict[str, RunResult]]:
    """Solve ``case`` with the MPC and the greedy planner, draw both, animate the MPC run.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the pictures (created if missing).
    case : str
        A shipped task, e.g. ``"paper-1"`` ... ``"paper-5"``.
    max_frames : int
        Frames of the animation at most.

    Returns
    -------
    paths : list of Path
        The figure and the animation written.
    runs : dict
        The two :class:`~twosr_mpc.loop.result.RunResult` by planner name.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = twosr_mpc.load_robot()
    task = find_case(case, robot)
    runs = {planner: solve(task, robot, planner) for planner in PLANNERS}

    fig = Figure(figsize=(14.0, 9.0), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=(3.0, 1.0))
    axes = [fig.add_subplot(grid[0, i]) for i in range(2)]
    for ax, (planner, res) in zip(axes, runs.items(), strict=True):
        draw_trajectory(ax, res.to_dict(), robot, snapshots=SNAPSHOTS)
        verdict = (f"reached in {res.task_time_s:.1f} s" if res.success
                   else f"not reached ({res.status})")
        ax.set_title(f"{planner}: {verdict}, {res.stiffness_switches} stiffness switches, "
                     f"heater energy {res.heater_energy_j:.0f} J", fontsize=11)
    # the same window on both panels, so the two runs compare at a glance
    for get, set_ in (("get_xlim", "set_xlim"), ("get_ylim", "set_ylim")):
        limits = np.array([getattr(ax, get)() for ax in axes])
        for ax in axes:
            getattr(ax, set_)(limits[:, 0].min(), limits[:, 1].max())
            ax.set_aspect("equal", adjustable="box")
    _timeline(fig.add_subplot(grid[1, :]), runs)
    fig.suptitle(f"{case}: MPC against the paper's greedy planner (thermal plant)", fontsize=13)
    figure = out / f"{case}_mpc_vs_greedy.png"
    fig.savefig(figure, dpi=80)

    info = animate(runs["mpc"], robot, out / f"{case}_mpc.gif", max_frames=max_frames)
    return [figure, info.path], runs


if __name__ == "__main__":
    written, results = main(*sys.argv[1:2])
    for name, res in results.items():
        print(f"{name}: {res.status} in {res.t[-1]:.1f} s")
    print("wrote", ", ".join(str(p) for p in written))
