"""Static pictures of the 2SR agent and of a planned or simulated trajectory.

This module (with the animation module) is the only part of the package that imports
matplotlib. It never imports :mod:`matplotlib.pyplot` and never calls ``matplotlib.use``: figures
are built as :class:`matplotlib.figure.Figure` objects attached to an Agg canvas, so importing
``twosr_mpc.viz.plotting`` leaves the user's backend alone and works without a display.

* :func:`draw_robot` draws the robot to scale on any matplotlib axes, in metres by default.
* :func:`plot_result` turns the result of ``twosr-mpc solve --json`` into a PNG: snapshots of the
  robot along the trajectory beside the time histories of q (and of the segment temperatures when
  the trajectory has them). The file is written atomically.

Colours follow the paper's Fig. 6: a soft segment is blue, a rigid one red.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Polygon

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError, TwosrError
from twosr_mpc.fileio import write_atomic
from twosr_mpc.loop.result import RunResult, as_result
from twosr_mpc.model.geometry import robot_outline
from twosr_mpc.model.modes import as_q, as_sigma, mode_name

__all__ = ["DEFAULT_COLORS", "MODE_COLORS", "draw_robot", "draw_trajectory", "plot_result"]

#: Colours of the robot's parts; any of them can be overridden through ``colors=``.
DEFAULT_COLORS: dict[str, str] = {
    "soft": "#1f5fbf",  # blue: a soft (molten) segment, as in the paper's Fig. 6
    "rigid": "#d62728",  # red: a rigid segment
    "link": "#8c8c8c",  # grey: the middle and end links (plastic tubes)
    "lu1": "#f2c879",  # LU1 block face
    "lu2": "#9fd4a3",  # LU2 block face
    "lu_edge": "#404040",
    "wheel": "#000000",
    "frame": "#000000",  # body-frame origin and heading arrow
}

#: Background shading of the stiffness-mode phases in the time plots (rigid is not shaded).
MODE_COLORS: dict[tuple[int, int], str] = {
    (1, 0): "#9ecae1",  # VSS1 soft
    (0, 1): "#c7b3e5",  # VSS2 soft
    (1, 1): "#fdd49e",  # both soft
}

_TARGET_COLORS = {
    "soft": "#555555",
    "rigid": "#555555",
    "link": "#555555",
    "lu1": "none",
    "lu2": "none",
    "lu_edge": "#333333",
    "wheel": "#555555",
    "frame": "#555555",
}

_SEGMENT_LW = 4.0
_LINK_LW = 3.0
_WHEEL_LW = 3.5


# --------------------------------------------------------------------------------------------
# The robot
# --------------------------------------------------------------------------------------------


def draw_robot(
    ax: Axes,
    q: Sequence[float] | np.ndarray,
    sigma: Sequence[int] | np.ndarray,
    robot: Robot,
    *,
    alpha: float = 1.0,
    label: str | None = None,
    colors: Mapping[str, str] | None = None,
    linestyle: str = "-",
    scale: float = 1.0,
    zorder: float = 2.0,
) -> list[Artist]:
    """Draw the robot at configuration q to scale.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw. The axes should have an equal aspect ratio for the picture to be to scale.
    q : array_like, shape (5,)
        Configuration ``[x, y, phi, kappa1, kappa2]`` (m, m, rad, 1/m, 1/m).
    sigma : array_like, shape (2,)
        Stiffness ``(s1, s2)`` of VSS1 and VSS2, each 0 (rigid, drawn red) or 1 (soft, blue).
    robot : Robot
        The robot's parameters (its geometry is used).
    alpha : float, optional
        Opacity in [0, 1] of every part; a small value draws a faded ghost (e.g. the target).
    label : str, optional
        Legend label, given to the LU1 block; every other artist is kept out of the legend.
    colors : mapping, optional
        Overrides of :data:`DEFAULT_COLORS` (keys ``soft``, ``rigid``, ``link``, ``lu1``, ``lu2``,
        ``lu_edge``, ``wheel``, ``frame``).
    linestyle : str, optional
        Line style of the segments, the links and the block outlines (e.g. ``"--"``).
    scale : float, optional
        Factor from metres to the axes' units: 1 draws in metres, 1000 in millimetres.
    zorder : float, optional
        Base drawing order; the parts are stacked just above it.

    Returns
    -------
    list of matplotlib.artist.Artist
        The artists added to ``ax``: two segment arcs, three links, two LU blocks, four wheels,
        the body-frame origin marker and its heading arrow.

    Raises
    ------
    InputError
        If q is not five finite numbers or sigma not two values of 0 or 1.
    ValueError
        If alpha is outside [0, 1], scale is not positive or a colour key is unknown.
    """
    qa = as_q(q)
    sig = as_sigma(sigma)
    if not 0.0 <= float(alpha) <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale must be a positive number, got {scale}")
    col = dict(DEFAULT_COLORS)
    if colors is not None:
        unknown = sorted(set(colors) - set(DEFAULT_COLORS))
        if unknown:
            raise ValueError(
                f"unknown colour key {unknown[0]!r}; known keys: {', '.join(DEFAULT_COLORS)}"
            )
        col.update(colors)

    outline = {k: np.asarray(v) * scale for k, v in robot_outline(qa, robot).items()}
    artists: list[Artist] = []
    common: dict[str, Any] = {"alpha": alpha, "label": "_nolegend_"}

    # LU blocks (filled squares) first, so the links and wheels lie on top of them.
    for j in (1, 2):
        patch = Polygon(
            outline[f"lu{j}"][:-1],
            closed=True,
            facecolor=col[f"lu{j}"],
            edgecolor=col["lu_edge"],
            linewidth=1.0,
            linestyle=linestyle,
            zorder=zorder,
            **common,
        )
        if j == 1 and label is not None:
            patch.set_label(label)
        ax.add_patch(patch)
        artists.append(patch)

    for name in ("middle_link", "end_link1", "end_link2"):
        pts = outline[name]
        (line,) = ax.plot(
            pts[:, 0], pts[:, 1], color=col["link"], linewidth=_LINK_LW, linestyle=linestyle,
            solid_capstyle="butt", zorder=zorder + 0.1, **common,
        )
        artists.append(line)

    for j in (1, 2):
        pts = outline[f"segment{j}"]
        color = col["soft"] if sig[j - 1] == 1 else col["rigid"]
        (line,) = ax.plot(
            pts[:, 0], pts[:, 1], color=color, linewidth=_SEGMENT_LW, linestyle=linestyle,
            solid_capstyle="butt", zorder=zorder + 0.2, **common,
        )
        artists.append(line)

    for wheel in outline["wheels"]:
        (line,) = ax.plot(
            wheel[:, 0], wheel[:, 1], color=col["wheel"], linewidth=_WHEEL_LW,
            solid_capstyle="butt", zorder=zorder + 0.3, **common,
        )
        artists.append(line)

    # Body frame {b0}: a dot at the origin and an arrow along its x axis (the heading phi).
    x0, y0 = qa[0] * scale, qa[1] * scale
    (dot,) = ax.plot(
        [x0], [y0], marker="o", markersize=4.0, color=col["frame"], linestyle="none",
        zorder=zorder + 0.4, **common,
    )
    artists.append(dot)
    length = 0.75 * robot.geometry.middle_link_m * scale
    tip = (x0 + length * math.cos(qa[2]), y0 + length * math.sin(qa[2]))
    arrow = FancyArrowPatch(
        (x0, y0), tip, arrowstyle="-|>", mutation_scale=10.0, linewidth=1.2,
        color=col["frame"], alpha=alpha, zorder=zorder + 0.4, shrinkA=0.0, shrinkB=0.0,
        label="_nolegend_",
    )
    ax.add_artist(arrow)  # add_artist: the arrow lies inside the robot, limits need no update
    artists.append(arrow)
    return artists


# --------------------------------------------------------------------------------------------
# Reading a result
# --------------------------------------------------------------------------------------------


def _read_result(result: Any) -> dict[str, Any]:
    """The parts of a solve result (a RunResult or its JSON, checked by
    :func:`twosr_mpc.loop.result.as_result`) that the plot uses, as arrays."""
    try:
        res = as_result(result)
    except InputError as exc:
        raise InputError(f"cannot plot result: {exc}") from None
    return {
        "name": res.task.name,
        "planner": res.planner,
        "model": res.model,
        "status": res.status,
        "success": res.success,
        "start": res.task.start_q,
        "target": res.task.target_q,
        "t": res.t,
        "q": res.q,
        "sigma": res.sigma,
        "temperature_c": res.telemetry.get("temperature_c"),
    }


def _phases(t: np.ndarray, sigma: np.ndarray) -> list[tuple[float, float, tuple[int, int]]]:
    """Runs of equal stiffness as (t_begin, t_end, mode); sample k's mode holds until t[k+1]."""
    out = []
    begin = 0
    n = len(t)
    for k in range(1, n + 1):
        if k == n or not np.array_equal(sigma[k], sigma[begin]):
            end_t = t[k] if k < n else t[-1]
            mode = (int(sigma[begin, 0]), int(sigma[begin, 1]))
            out.append((float(t[begin]), float(end_t), mode))
            begin = k
    return out


def _snapshot_indices(t: np.ndarray, count: int) -> list[int]:
    """Sample indices nearest to ``count`` instants evenly spaced over [t0, t_end]."""
    if count == 1:
        return [len(t) - 1]
    instants = np.linspace(t[0], t[-1], count)
    idx = []
    for s in instants:
        k = int(np.clip(np.searchsorted(t, s), 0, len(t) - 1))
        if k > 0 and abs(t[k - 1] - s) <= abs(t[k] - s):
            k -= 1
        idx.append(k)
    idx[-1] = len(t) - 1  # the final configuration is always shown
    return sorted(set(idx))


# --------------------------------------------------------------------------------------------
# The figure
# --------------------------------------------------------------------------------------------


def _draw_workspace(ax: Axes, data: dict[str, Any], robot: Robot, snapshots: int) -> None:
    mm = 1000.0
    t, q, sigma = data["t"], data["q"], data["sigma"]
    idx = _snapshot_indices(t, snapshots)
    alphas = np.linspace(0.25, 1.0, len(idx)) if len(idx) > 1 else np.ones(1)
    for rank, (k, a) in enumerate(zip(idx, alphas, strict=True)):
        draw_robot(ax, q[k], sigma[k], robot, alpha=float(a), scale=mm, zorder=2.0 + rank)
    top = 3.0 + len(idx)
    # The target on top of the snapshots as a see-through dashed outline, so that it stays
    # visible when the final configuration reaches it.
    draw_robot(
        ax, data["target"], (0, 0), robot, alpha=0.45, colors=_TARGET_COLORS, linestyle="--",
        scale=mm, zorder=top,
    )
    top += 1.0
    # Time labels at the body origin; snapshots whose origins (nearly) coincide share one label.
    duration = float(t[-1] - t[0])
    digits = 0 if duration >= 20.0 else (1 if duration >= 2.0 else 2)
    groups: list[list[int]] = []
    for k in idx:
        if groups and np.hypot(*(q[k, :2] - q[groups[-1][0], :2])) * mm < 4.0:
            groups[-1].append(k)
        else:
            groups.append([k])
    for group in groups:
        k = group[0]
        text = ", ".join(f"{t[j]:.{digits}f}" for j in group) + " s"
        ax.annotate(
            text, (q[k, 0] * mm, q[k, 1] * mm), xytext=(6, -12), textcoords="offset points",
            fontsize=8, zorder=top + 0.2,
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none",
                  "alpha": 0.75},
        )
    ax.plot(q[:, 0] * mm, q[:, 1] * mm, color="#222222", linewidth=1.2, zorder=top)
    ax.plot(q[0, 0] * mm, q[0, 1] * mm, marker="o", markersize=7, markerfacecolor="white",
            markeredgecolor="black", linestyle="none", zorder=top + 0.1)
    ax.plot(q[-1, 0] * mm, q[-1, 1] * mm, marker="s", markersize=6, color="black",
            linestyle="none", zorder=top + 0.1)
    ax.plot(data["target"][0] * mm, data["target"][1] * mm, marker="x", markersize=9,
            markeredgewidth=2, color="#555555", linestyle="none", zorder=top + 0.1)

    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.06)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(True, color="#e6e6e6", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    handles = [
        Line2D([], [], color=DEFAULT_COLORS["soft"], linewidth=_SEGMENT_LW, label="soft segment"),
        Line2D([], [], color=DEFAULT_COLORS["rigid"], linewidth=_SEGMENT_LW,
               label="rigid segment"),
        Patch(facecolor=DEFAULT_COLORS["lu1"], edgecolor=DEFAULT_COLORS["lu_edge"], label="LU1"),
        Patch(facecolor=DEFAULT_COLORS["lu2"], edgecolor=DEFAULT_COLORS["lu_edge"], label="LU2"),
        Patch(facecolor="none", edgecolor="#333333", linestyle="--", alpha=0.6,
              label="target (rigid)"),
        Line2D([], [], color="#222222", linewidth=1.2, label="body-origin path"),
        Line2D([], [], marker="o", markersize=7, markerfacecolor="white", markeredgecolor="black",
               linestyle="none", label="start"),
        Line2D([], [], marker="s", markersize=6, color="black", linestyle="none", label="end"),
        Line2D([], [], marker="x", markersize=9, markeredgewidth=2, color="#555555",
               linestyle="none", label="target origin"),
    ]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=5,
              fontsize=9, frameon=False, handlelength=2.2)
    ax.set_title(
        f"robot at {len(idx)} instants, labelled with their times (fainter = earlier); "
        "target dashed", fontsize=10
    )


def draw_trajectory(
    ax: Axes, result: Mapping[str, Any] | RunResult, robot: Robot, *, snapshots: int = 6
) -> None:
    """Draw a solve result on ``ax`` in millimetres, as the left panel of :func:`plot_result`.

    The robot at ``snapshots`` instants (fainter = earlier, labelled with their times), the
    dashed target, the path of the body origin, a legend below the axes and a title (set another
    with ``ax.set_title``). ``result`` and ``snapshots`` are as for :func:`plot_result`, which
    raises the same errors.
    """
    if isinstance(snapshots, bool) or not isinstance(snapshots, (int, np.integer)) or snapshots < 1:
        raise TwosrError(f"snapshots must be a positive integer, got {snapshots!r}")
    _draw_workspace(ax, _read_result(result), robot, int(snapshots))


def _shade_phases(ax: Axes, phases: list[tuple[float, float, tuple[int, int]]]) -> None:
    for t0, t1, mode in phases:
        if mode in MODE_COLORS and t1 > t0:
            ax.axvspan(t0, t1, color=MODE_COLORS[mode], alpha=0.55, linewidth=0, zorder=0)


def _draw_histories(axes: list[Axes], data: dict[str, Any], robot: Robot) -> None:
    t, q, target = data["t"], data["q"], data["target"]
    phases = _phases(t, data["sigma"])
    rows = [
        (0, 1000.0, "x (mm)", "#1f77b4"),
        (1, 1000.0, "y (mm)", "#ff7f0e"),
        (2, 1.0, "φ (rad)", "#2ca02c"),
        (3, 1.0, "κ1 (1/m)", "#9467bd"),
        (4, 1.0, "κ2 (1/m)", "#8c564b"),
    ]
    for ax, (i, factor, ylabel, color) in zip(axes, rows, strict=False):
        _shade_phases(ax, phases)
        ax.plot(t, q[:, i] * factor, color=color, linewidth=1.5, zorder=3)
        ax.axhline(target[i] * factor, color=color, linestyle="--", linewidth=1.0, zorder=2)
        ax.set_ylabel(ylabel, fontsize=9)
    temps = data["temperature_c"]
    if temps is not None:
        ax = axes[5]
        _shade_phases(ax, phases)
        ax.plot(t, temps[:, 0], color=rows[3][3], linewidth=1.5, label="T1 (VSS1)",
                zorder=3)
        ax.plot(t, temps[:, 1], color=rows[4][3], linewidth=1.5, label="T2 (VSS2)",
                zorder=3)
        ax.axhline(robot.thermal.melting_point_c, color="black", linestyle=":", linewidth=1.0,
                   label="melting point", zorder=2)
        ax.set_ylabel("T (°C)", fontsize=9)
        ax.legend(fontsize=7, loc="best", ncol=3, framealpha=0.9)
    for ax in axes:
        ax.tick_params(labelsize=8)
        ax.grid(True, color="#e6e6e6", linewidth=0.6)
        ax.set_axisbelow(True)
        if t[-1] > t[0]:
            ax.set_xlim(t[0], t[-1])
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("t (s)")
    present = sorted({m for _, _, m in phases if m in MODE_COLORS})
    handles: list[Artist] = [Patch(color=MODE_COLORS[m], alpha=0.55, label=mode_name(m))
                             for m in present]
    handles.append(Line2D([], [], color="#555555", linestyle="--", linewidth=1.0,
                          label="target"))
    axes[0].legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.02),
                   ncol=len(handles), fontsize=8, frameon=False, borderaxespad=0.0,
                   handlelength=1.8)


def _title(data: dict[str, Any]) -> str:
    verdict = "succeeded" if data["success"] else "FAILED"
    status = f" ({data['status']})" if data["status"] else ""
    duration = data["t"][-1] - data["t"][0]
    return (
        f"task {data['name']}: planner {data['planner']}, {data['model']} model — "
        f"{verdict}{status}, {duration:.1f} s"
    )


def _build_figure(data: dict[str, Any], robot: Robot, snapshots: int) -> Figure:
    nrows = 6 if data["temperature_c"] is not None else 5
    fig = Figure(figsize=(15.0, 8.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(nrows, 2, width_ratios=(1.45, 1.0))
    ax_ws = fig.add_subplot(grid[:, 0])
    first = fig.add_subplot(grid[0, 1])
    axes = [first] + [fig.add_subplot(grid[i, 1], sharex=first) for i in range(1, nrows)]
    _draw_workspace(ax_ws, data, robot, snapshots)
    _draw_histories(axes, data, robot)
    color = "black" if data["success"] else "#b00000"
    fig.suptitle(_title(data), fontsize=13, color=color)
    return fig


def plot_result(
    result: Mapping[str, Any] | RunResult, robot: Robot, path: str | os.PathLike[str], *,
    snapshots: int = 6,
) -> None:
    """Write a PNG picture of a solve result.

    Left, the robot drawn to scale (in mm) at ``snapshots`` instants evenly spaced in time, the
    earlier ones fainter, over the faded, dashed target configuration, with the path of the body
    origin and its start and end. Right, the time histories of x, y (mm), phi (rad), kappa1 and
    kappa2 (1/m) with the targets as dashed lines and the soft phases shaded by mode, and, when
    the trajectory has ``temperature_c``, the two segment temperatures against the melting point.
    The title names the task, the planner and the model, and says whether the task succeeded.

    Parameters
    ----------
    result : mapping or RunResult
        A :class:`~twosr_mpc.loop.result.RunResult` or its JSON (``twosr-mpc solve --json``),
        checked by :func:`twosr_mpc.loop.result.validate`. Drawn: ``task`` (``name``,
        ``start``, ``target``), ``planner``, ``model``, ``success``, ``status`` and from the
        ``trajectory`` ``t``, ``q``, ``sigma`` and, when the plant recorded it,
        ``temperature_c``. Sample k's stiffness is taken to hold until sample k+1.
    robot : Robot
        The robot the result was computed for.
    path : str or os.PathLike
        The PNG file to write. It is rendered to a temporary file in the same directory and
        moved onto ``path`` with :func:`os.replace`, so ``path`` is either left as it was or
        replaced by a complete picture.
    snapshots : int, optional
        How many robot snapshots to draw (at least 1; the last is the final configuration).

    Raises
    ------
    TwosrError
        (a ``ValueError``; an :class:`~twosr_mpc.errors.InputError` naming the problem) if the
        result is not a valid result, or if ``snapshots`` is not a positive integer; nothing is
        written then.
    OSError
        If the file cannot be written (e.g. the directory does not exist); no file is left.
    """
    if isinstance(snapshots, bool) or not isinstance(snapshots, (int, np.integer)) or snapshots < 1:
        raise TwosrError(f"snapshots must be a positive integer, got {snapshots!r}")
    data = _read_result(result)
    fig = _build_figure(data, robot, int(snapshots))

    write_atomic(path, lambda fh: fig.savefig(fh, format="png"), binary=True)
