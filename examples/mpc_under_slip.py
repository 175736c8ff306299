"""The MPC under wheel slip: several seeds of slip noise, and the target reached every time.

With ``slip`` = 0.1 each wheel's effective speed is its commanded speed times 1 + 0.1 N(0, 1),
drawn afresh every control step from a generator seeded with the run's seed (what
``twosr-mpc solve --slip 0.1 --seed 1`` does). The MPC re-plans from the measured configuration,
so it absorbs the slip. Writes into ``out_dir``:

* ``<case>_slip.png``: the body's path of every seed over the start and the target, the final
  configurations, and per seed the task time and the final errors.

Run ``python examples/mpc_under_slip.py [OUT_DIR]`` (about 20 s); the picture goes to OUT_DIR,
by default ``./out``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

import twosr_mpc
from twosr_mpc.config.suites import find_case
from twosr_mpc.loop.result import RunResult
from twosr_mpc.plants.thermal import PlantOptions
from twosr_mpc.simulate import solve
from twosr_mpc.viz.plotting import draw_robot

MM = 1000.0
SLIP = 0.1
SEEDS = (0, 1, 2)
SEED_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
TARGET_STYLE = {"soft": "#555555", "rigid": "#555555", "link": "#777777", "lu1": "none",
                "lu2": "none", "lu_edge": "#555555", "wheel": "#777777", "frame": "#555555"}


def main(out_dir: str | Path = "out", case: str = "paper-1", seeds: Sequence[int] = SEEDS,
         slip: float = SLIP, plant: str = "thermal") -> tuple[list[Path], dict[int, RunResult]]:
    """Solve ``case`` with the MPC under wheel slip, once per seed, and draw the runs.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the picture (created if missing).
    case : str
        A shipped task, e.g. ``"paper-1"``.
    seeds : sequence of int
        Seeds of the slip noise, one run each.
    slip : float
        Relative wheel-slip noise (standard deviation).
    plant : str
        ``"thermal"`` (stiffness follows the heaters) or ``"ideal"`` (instant, much faster).

    Returns
    -------
    paths : list of Path
        The figure written.
    runs : dict
        The :class:`~twosr_mpc.loop.result.RunResult` of every seed.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = twosr_mpc.load_robot()
    task = find_case(case, robot)
    runs = {seed: solve(task, robot, "mpc", plant=plant,
                        plant_options=PlantOptions(slip_sigma=slip, seed=seed))
            for seed in seeds}

    fig = Figure(figsize=(13.0, 6.0), layout="constrained")
    ax_path, ax_table = fig.subplots(1, 2, width_ratios=(1.5, 1.0))
    draw_robot(ax_path, task.start_q, (0, 0), robot, alpha=0.25, scale=MM, label="start")
    draw_robot(ax_path, task.target_q, (0, 0), robot, alpha=0.6, colors=TARGET_STYLE,
               linestyle="--", scale=MM, zorder=6.0, label="target")
    rows = []
    for i, (seed, run) in enumerate(runs.items()):
        color = SEED_COLORS[i % len(SEED_COLORS)]
        draw_robot(ax_path, run.q[-1], run.sigma[-1], robot, alpha=0.5, scale=MM, zorder=3.0)
        ax_path.plot(run.q[:, 0] * MM, run.q[:, 1] * MM, color=color, linewidth=1.5,
                     zorder=7.0, label=f"seed {seed}")
        e = run.final_error
        rows.append([str(seed), run.status, f"{run.t[-1]:.1f}", f"{e.position_m * MM:.2f}",
                     f"{e.orientation_rad:.4f}", f"{e.curvature_per_m:.2f}"])
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set_xlabel("x (mm)")
    ax_path.set_ylabel("y (mm)")
    ax_path.grid(True, color="#e6e6e6", linewidth=0.6)
    ax_path.legend(fontsize=9, loc="best")
    ax_path.set_title(f"{case}, MPC, wheel slip {slip:g} ({plant} plant): body paths and "
                      "final configurations", fontsize=11)
    ax_table.axis("off")
    table = ax_table.table(
        cellText=rows, loc="center",
        colLabels=["seed", "status", "time\n(s)", "position\n(mm)", "heading\n(rad)",
                   "curvature\n(1/m)"])
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.auto_set_column_width(range(len(rows[0])))
    table.scale(1.0, 2.4)
    ax_table.set_title("per seed: status, task time and final errors", fontsize=11)
    figure = out / f"{case}_slip.png"
    fig.savefig(figure, dpi=80)
    return [figure], runs


if __name__ == "__main__":
    written, results = main(*sys.argv[1:2])
    for s, res in results.items():
        print(f"seed {s}: {res.status} in {res.t[-1]:.1f} s")
    print("wrote", ", ".join(str(p) for p in written))
