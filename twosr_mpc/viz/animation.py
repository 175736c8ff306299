"""Animations of a solve result: the 2SR agent drawn to scale, frame by frame, as a GIF or MP4.

This module (with :mod:`twosr_mpc.viz.plotting`) is the only part of the package that imports
matplotlib. Like the plotting module it never imports :mod:`matplotlib.pyplot` and never calls
``matplotlib.use``: frames are drawn on a :class:`~matplotlib.figure.Figure` with an Agg canvas,
so it works without a display and leaves the user's backend alone.

Use
---
::

    from twosr_mpc import load_robot
    from twosr_mpc.viz.animation import animate, load_result
    from twosr_mpc.simulate import solve
    from twosr_mpc.config.suites import find_case

    robot = load_robot()
    result = solve(find_case("paper-1", robot), robot, "mpc")     # a RunResult ...
    info = animate(result, robot, "paper-1.gif")                  # ... or its JSON dict
    info = animate(load_result("out.json"), robot, "out.gif", speed=20.0, max_frames=120)
    print(info.frames, info.width_px, info.height_px, info.speed)

A command line maps onto it one to one: ``RESULT.json`` -> :func:`load_result`, ``--out FILE``
-> ``out_path``, and ``--fps``, ``--speed``, ``--max-frames``, ``--size WxH`` -> the keywords of
:func:`animate`. Both raise :class:`~twosr_mpc.errors.TwosrError` subclasses (one line each) for
bad input, before anything is rendered, and ``OSError`` when the file cannot be written.

What a frame shows
------------------
The robot at the frame's instant, to scale in millimetres: the arcs of both segments coloured by
their state (soft blue, rigid red, as in the paper's Fig. 6, and transitioning purple), the
links, the LU blocks and their wheels, the body frame; the target configuration faded and
dashed; the path of the body frame (all of it faint, the part travelled so far dark); a clock
with the time-lapse factor; and, when the result has them (the thermal plant), each segment's
temperature as a bar against the melting point, with its melt fraction.

Frames are sampled uniformly in simulated time from the first to the last sample (both shown),
``speed`` simulated seconds per second of video; the state shown is the last sample at or before
the frame's instant. When that would take more than ``max_frames`` frames the speed is raised so
that it takes exactly ``max_frames``. A GIF is written through Pillow
(:class:`matplotlib.animation.PillowWriter`), an MP4 through ffmpeg
(:class:`matplotlib.animation.FFMpegWriter`, when ffmpeg is installed). The file is rendered
to a temporary name in its own directory and moved onto ``out_path`` with :func:`os.replace`, so
a failure never leaves half a file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter, writers
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import ConfigError, InputError, require_number
from twosr_mpc.loop.result import SEGMENT_STATES, RunResult, as_result
from twosr_mpc.model.geometry import robot_outline
from twosr_mpc.viz.plotting import DEFAULT_COLORS, draw_robot

__all__ = [
    "AnimationInfo",
    "Overlay",
    "animate",
    "check_output_path",
    "frame_times",
    "load_result",
    "FORMATS",
    "MAX_FPS",
    "MAX_FRAMES",
    "DEFAULT_FPS",
    "DEFAULT_MAX_FRAMES",
    "DEFAULT_SIZE_PX",
    "TRANSITION_COLOR",
]

#: File extensions :func:`animate` writes, and the writer behind each.
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: Frames per second of video.
DEFAULT_FPS = 10.0
#: At most this many frames by default: a 200 s task then makes a GIF of about 1-2 MB.
DEFAULT_MAX_FRAMES = 150
#: Frame size (width, height) in pixels.
DEFAULT_SIZE_PX = (560, 420)
#: Colour of a segment that is neither fully solid nor fully molten.
TRANSITION_COLOR = "#8e44ad"

#: Bounds on the options: GIF frame delays are whole hundredths of a second, so more than 50 fps
#: cannot be shown; Pillow holds every frame in memory until the end, so frames and size are
#: capped.
MAX_FPS = 50.0
MAX_FRAMES = 1000
MIN_SIDE_PX = 160
MAX_SIDE_PX = 1920
MAX_GIF_PIXELS = 250_000_000  # frames x width x height held by Pillow (3 bytes each)

_DPI = 100.0
_PIXEL_GUARD = 0.5  # figure size in inches = (pixels + 0.5) / dpi, so truncation gives pixels
_FRAME_COUNT_TOL = 1e-9  # relative slack when counting the frames a duration needs
_MM = 1000.0
_MARGIN = 0.08  # free space around the robot's sweep, as a share of the larger span
_STATES = SEGMENT_STATES
_STATE_COLORS = {"rigid": DEFAULT_COLORS["rigid"], "soft": DEFAULT_COLORS["soft"],
                 "transitioning": TRANSITION_COLOR}
_TARGET_COLORS = {"soft": "#555555", "rigid": "#555555", "link": "#777777", "lu1": "none",
                  "lu2": "none", "lu_edge": "#555555", "wheel": "#777777", "frame": "#777777"}
_TARGET_ALPHA = 0.45
_PATH_COLOR = "#222222"
_PATH_FAINT = "#c8c8c8"
_BAR_HEADROOM_C = 8.0  # the temperature axis runs from below ambient to above the soft set-point

#: ``overlay(ax, t_s, q)`` draws extra artists (an object, say) on the workspace axes, whose
#: units are millimetres, for the frame at time ``t_s`` with configuration ``q``; the artists it
#: returns are removed before the next frame.
Overlay = Callable[[Axes, float, np.ndarray], Iterable[Artist] | None]


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`animate` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The file written.
    frames : int
        Number of frames.
    width_px, height_px : int
        Frame size in pixels.
    fps : float
        Frames per second of video.
    speed : float
        Time-lapse factor in effect: simulated seconds per second of video (raised from the
        requested one when ``max_frames`` capped the frames).
    duration_s : float
        Simulated time covered, from the first sample to the last.
    """

    path: Path
    frames: int
    width_px: int
    height_px: int
    fps: float
    speed: float
    duration_s: float

    @property
    def video_s(self) -> float:
        """Length of the video in seconds."""
        return self.frames / self.fps


# --------------------------------------------------------------------------------------------
# Reading a result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Run:
    """The parts of a solve result an animation draws."""

    name: str
    planner: str
    success: bool
    status: str
    target: np.ndarray
    t: np.ndarray
    q: np.ndarray
    states: list[tuple[str, str]]
    temperature_c: np.ndarray | None
    melt_fraction: np.ndarray | None


def load_result(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read the JSON written by ``twosr-mpc solve --json``.

    Parameters
    ----------
    path : str or os.PathLike
        The JSON file.

    Returns
    -------
    dict
        The parsed result; :func:`animate` checks its content
        (:func:`twosr_mpc.loop.result.validate`).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not JSON or does not hold a JSON object.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"cannot read result file {str(p)!r}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"result file {str(p)!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"result file {str(p)!r} must hold a JSON object, "
                          f"got {type(data).__name__}")
    return data


def _read(result: Mapping[str, Any] | RunResult) -> _Run:
    """Validate a solve result (a RunResult or its JSON, by
    :func:`twosr_mpc.loop.result.as_result`) and take what a frame draws."""
    try:
        res = as_result(result)
    except InputError as exc:
        raise InputError(f"cannot animate result: {exc}") from None
    return _Run(
        name=res.task.name, planner=res.planner, success=res.success, status=res.status,
        target=res.task.target_q, t=res.t, q=res.q, states=list(res.stiffness),
        temperature_c=res.telemetry.get("temperature_c"),
        melt_fraction=res.telemetry.get("melt_fraction"),
    )


# --------------------------------------------------------------------------------------------
# Options
# --------------------------------------------------------------------------------------------


def frame_times(t_start_s: float, t_end_s: float, *, fps: float = DEFAULT_FPS,
                speed: float = 1.0, max_frames: int = DEFAULT_MAX_FRAMES
                ) -> tuple[np.ndarray, float]:
    """The instants of the frames of a time-lapse, uniform from ``t_start_s`` to ``t_end_s``.

    Parameters
    ----------
    t_start_s, t_end_s : float
        The simulated time span (s), ``t_end_s >= t_start_s``; both ends get a frame.
    fps : float, optional
        Frames per second of video.
    speed : float, optional
        Simulated seconds per second of video.
    max_frames : int, optional
        At most this many frames; the speed is raised when more would be needed.

    Returns
    -------
    times : ndarray, shape (frames,)
        The frames' instants: ``ceil(span fps / speed) + 1`` of them, or ``max_frames`` if fewer,
        and one when the span is zero.
    speed : float
        The speed in effect: ``span fps / (frames - 1)`` (the requested one for one frame).

    Raises
    ------
    InputError
        If an option is out of range or the span is negative or not finite.
    """
    fps, speed, max_frames = _check_timing(fps, speed, max_frames)
    span = float(t_end_s) - float(t_start_s)
    if not (math.isfinite(span) and span >= 0.0):
        raise InputError(f"the time span must be finite and non-negative, got {span!r}")
    if span == 0.0:
        return np.array([float(t_start_s)]), speed
    needed = math.ceil(span * fps / speed * (1.0 - _FRAME_COUNT_TOL)) + 1
    count = max(2, min(max_frames, needed))
    return np.linspace(float(t_start_s), float(t_end_s), count), span * fps / (count - 1)


def _check_timing(fps: float, speed: float, max_frames: int) -> tuple[float, float, int]:
    fps = require_number(fps, "fps")
    if fps > MAX_FPS:
        raise InputError(f"fps must be at most {MAX_FPS:g} (GIF delays are in 1/100 s), "
                         f"got {fps:g}")
    speed = require_number(speed, "speed")
    if (isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer))
            or not 1 <= max_frames <= MAX_FRAMES):
        raise InputError(f"max_frames must be an integer from 1 to {MAX_FRAMES}, "
                         f"got {max_frames!r}")
    return fps, speed, int(max_frames)


def _check_size(size_px: Any, suffix: str) -> tuple[int, int]:
    ok = (isinstance(size_px, (tuple, list)) and len(size_px) == 2
          and all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in size_px))
    if not ok or not all(MIN_SIDE_PX <= s <= MAX_SIDE_PX for s in size_px):
        raise InputError(f"size_px must be two integers (width, height) from {MIN_SIDE_PX} to "
                         f"{MAX_SIDE_PX} pixels, got {size_px!r}")
    width, height = int(size_px[0]), int(size_px[1])
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise InputError(f"an MP4 needs an even width and height, got {width}x{height}")
    return width, height


def check_output_path(out_path: str | os.PathLike[str]) -> tuple[Path, str]:
    """The path and its (lower-case) format suffix, or an InputError if :func:`animate` could
    not write it (unknown extension, MP4 without ffmpeg, a directory)."""
    path = Path(out_path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"cannot write {str(path)!r}: the animation must end in "
                         f"{' or '.join(FORMATS)}")
    if FORMATS[suffix] == "ffmpeg" and not writers.is_available("ffmpeg"):
        raise InputError("ffmpeg not found: write a .gif or install ffmpeg")
    if path.is_dir():
        raise InputError(f"cannot write {str(path)!r}: it is a directory")
    return path, suffix


# --------------------------------------------------------------------------------------------
# Drawing
# --------------------------------------------------------------------------------------------


def _limits_mm(run: _Run, robot: Robot, indices: np.ndarray) -> tuple[float, ...]:
    """x and y limits (mm) that hold the robot at every frame and the target."""
    points = [np.concatenate([np.reshape(v, (-1, 2)) for v in robot_outline(q, robot).values()])
              for q in [*run.q[np.unique(indices)], run.target]]
    allp = np.concatenate(points + [run.q[:, :2]]) * _MM
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = _MARGIN * float(np.max(hi - lo))
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def _segment_colors(states: tuple[str, str]) -> dict[str, str]:
    # draw_robot colours segment j with colors["soft"] when sigma_j = 1, else colors["rigid"];
    # drawing with sigma (1, 0) therefore gives VSS1 the "soft" colour and VSS2 the "rigid" one,
    # which lets each segment take any of the three state colours.
    return {"soft": _STATE_COLORS[states[0]], "rigid": _STATE_COLORS[states[1]]}


class _Frames:
    """The figure and the artists that change from frame to frame."""

    def __init__(self, run: _Run, robot: Robot, size: tuple[int, int], indices: np.ndarray,
                 speed: float, title: str | None) -> None:
        self.run, self.robot, self.speed = run, robot, speed
        width, height = size
        self.fig = Figure(figsize=((width + _PIXEL_GUARD) / _DPI, (height + _PIXEL_GUARD) / _DPI),
                          dpi=_DPI)
        FigureCanvasAgg(self.fig)
        thermal = run.temperature_c is not None
        self.ax = self.fig.add_axes((0.11, 0.17, 0.63 if thermal else 0.86, 0.72))
        self._setup_workspace(indices)
        self.bars = self._setup_bars() if thermal else None
        self._legend()
        if title is None:
            verdict = "reached" if run.success else "NOT reached"
            title = f"{run.name}: {run.planner} planner, {verdict}"
            if run.success is False and run.status:
                title += f" ({run.status})"
        self.fig.text(0.5, 0.965, title, ha="center", va="top", fontsize=11)
        self.robot_artists: list[Artist] = []
        self.extra_artists: list[Artist] = []

    def _setup_workspace(self, indices: np.ndarray) -> None:
        ax, run = self.ax, self.run
        x0, x1, y0, y1 = _limits_mm(run, self.robot, indices)
        # widen the shorter span so that a millimetre is as long across as up in this axes box
        box = ax.get_position()
        box_ratio = (box.height * self.fig.bbox.height) / (box.width * self.fig.bbox.width)
        half_w, half_h = (x1 - x0) / 2.0, (y1 - y0) / 2.0
        half_w, half_h = max(half_w, half_h / box_ratio), max(half_h, half_w * box_ratio)
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        ax.set_xlim(cx - half_w, cx + half_w)
        ax.set_ylim(cy - half_h, cy + half_h)
        ax.set_aspect("equal", adjustable="box")
        ax.set_autoscale_on(False)
        ax.set_xlabel("x (mm)", fontsize=9)
        ax.set_ylabel("y (mm)", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(True, color="#ececec", linewidth=0.6, zorder=0)
        ax.set_axisbelow(True)
        draw_robot(ax, run.target, (0, 0), self.robot, alpha=_TARGET_ALPHA,
                   colors=_TARGET_COLORS, linestyle="--", scale=_MM, zorder=1.0)
        path = run.q[:, :2] * _MM
        ax.plot(path[:, 0], path[:, 1], color=_PATH_FAINT, linewidth=1.0, zorder=1.5)
        (self.path,) = ax.plot([], [], color=_PATH_COLOR, linewidth=1.4, zorder=6.0)
        ax.plot(*path[0], marker="o", markersize=5, markerfacecolor="white",
                markeredgecolor="black", linestyle="none", zorder=6.1)
        ax.plot(*(run.target[:2] * _MM), marker="x", markersize=7, markeredgewidth=1.5,
                color="#555555", linestyle="none", zorder=6.1)
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top",
                             fontsize=10, family="monospace", zorder=8.0,
                             bbox={"boxstyle": "round,pad=0.25", "facecolor": "white",
                                   "edgecolor": "#bbbbbb", "alpha": 0.85})

    def _setup_bars(self) -> tuple[Any, list[Any], Any]:
        th = self.robot.thermal
        ax = self.fig.add_axes((0.83, 0.17, 0.15, 0.72))
        low = min(th.ambient_c, th.rigid_setpoint_c) - _BAR_HEADROOM_C
        high = th.soft_setpoint_c + _BAR_HEADROOM_C
        bars = ax.bar([0, 1], [0.0, 0.0], bottom=low, width=0.6, color=_STATE_COLORS["rigid"],
                      zorder=2)
        ax.axhline(th.melting_point_c, color="black", linestyle=":", linewidth=1.0, zorder=3)
        ax.text(1.45, th.melting_point_c, "melt", fontsize=7, va="bottom", ha="right")
        ax.set_xlim(-0.5, 1.5)
        ax.set_ylim(low, high)
        ax.set_xticks([0, 1])
        ax.set_ylabel("temperature (°C)", fontsize=9)
        if self.run.melt_fraction is not None:
            ax.set_xlabel("molten share", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(True, axis="y", color="#ececec", linewidth=0.6, zorder=0)
        ax.set_axisbelow(True)
        labels = [ax.text(i, high, "", ha="center", va="top", fontsize=8, zorder=4)
                  for i in (0, 1)]
        return bars, labels, ax

    def _legend(self) -> None:
        handles = [Line2D([], [], color=_STATE_COLORS[s], linewidth=4, label=s)
                   for s in _STATES]
        handles += [
            Line2D([], [], color="#555555", linestyle="--", linewidth=1.5, alpha=_TARGET_ALPHA,
                   label="target"),
            Line2D([], [], color=_PATH_COLOR, linewidth=1.4, label="body path"),
        ]
        self.fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
                        frameon=False, handlelength=1.6, columnspacing=1.2)

    def draw(self, t_s: float, k: int, overlay: Overlay | None) -> None:
        """Show sample k at the frame instant t_s."""
        run = self.run
        for artist in self.robot_artists + self.extra_artists:
            artist.remove()
        states = run.states[k]
        self.robot_artists = draw_robot(self.ax, run.q[k], (1, 0), self.robot, scale=_MM,
                                        colors=_segment_colors(states), zorder=3.0)
        self.path.set_data(run.q[: k + 1, 0] * _MM, run.q[: k + 1, 1] * _MM)
        self.clock.set_text(f"t = {t_s:6.1f} s  ×{self.speed:.3g}")
        self.extra_artists = list(overlay(self.ax, t_s, run.q[k].copy()) or ()) if overlay else []
        if self.bars is not None and run.temperature_c is not None:
            bars, labels, ax = self.bars
            temps = run.temperature_c[k]
            melt = run.melt_fraction[k] if run.melt_fraction is not None else None
            names = []
            for j in (0, 1):
                bars[j].set_height(temps[j] - bars[j].get_y())
                bars[j].set_color(_STATE_COLORS[states[j]])
                labels[j].set_text(f"{temps[j]:.0f}°C")
                names.append(f"VSS{j + 1}" + (f"\n{100 * melt[j]:.0f}%" if melt is not None
                                               else ""))
            ax.set_xticklabels(names)


# --------------------------------------------------------------------------------------------
# The animation
# --------------------------------------------------------------------------------------------


def animate(
    result: Mapping[str, Any] | RunResult,
    robot: Robot,
    out_path: str | os.PathLike[str],
    *,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    max_frames: int = DEFAULT_MAX_FRAMES,
    size_px: tuple[int, int] = DEFAULT_SIZE_PX,
    title: str | None = None,
    overlay: Overlay | None = None,
) -> AnimationInfo:
    """Write an animation of a solve result: the robot to scale, frame by frame.

    Parameters
    ----------
    result : mapping or RunResult
        A :class:`~twosr_mpc.loop.result.RunResult` or its JSON (``twosr-mpc solve --json``, read
        with :func:`load_result`), checked by :func:`twosr_mpc.loop.result.validate`. Drawn:
        ``task.target`` and from the ``trajectory`` ``t`` (n,), ``q`` (n, 5) and ``stiffness``
        (n pairs of ``"rigid"``, ``"soft"``, ``"transitioning"``); when the plant recorded them
        ``temperature_c`` and ``melt_fraction`` (n, 2); and ``task.name``, ``planner``,
        ``success``, ``status`` for the title.
    robot : Robot
        The robot the result was computed for (its geometry and thermal set-points are drawn).
    out_path : str or os.PathLike
        File to write: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, which must be installed). Its
        directory must exist. An existing file is replaced only by a complete animation.
    fps : float, optional
        Frames per second of video, at most :data:`MAX_FPS`.
    speed : float, optional
        Time-lapse factor: simulated seconds per second of video (1 is real time). Raised when
        needed to keep to ``max_frames``.
    max_frames : int, optional
        At most this many frames (from 1 to :data:`MAX_FRAMES`).
    size_px : (int, int), optional
        Frame width and height in pixels (even for an MP4).
    title : str, optional
        Title above the frames; by default the task's name, the planner and the outcome.
    overlay : callable, optional
        ``overlay(ax, t_s, q) -> artists``, called for every frame to draw more on the workspace
        axes (in millimetres), e.g. an object the robot handles; the artists it returns are
        removed before the next frame.

    Returns
    -------
    AnimationInfo
        The path, the number of frames, the pixel size, the fps and the speed in effect.

    Raises
    ------
    InputError
        If the extension is not ``.gif`` or ``.mp4``, an MP4 is asked for without ffmpeg, an
        option is out of range, or the result lacks a part or has a malformed one (the message
        names it). Nothing is rendered or written then.
    OSError
        If the file cannot be written (e.g. its directory does not exist); no file is left.
    """
    path, suffix = check_output_path(out_path)
    width, height = _check_size(size_px, suffix)
    _check_timing(fps, speed, max_frames)  # the options first, then the result
    run = _read(result)
    times, speed_used = frame_times(run.t[0], run.t[-1], fps=fps, speed=speed,
                                    max_frames=max_frames)
    if FORMATS[suffix] == "pillow" and times.size * width * height > MAX_GIF_PIXELS:
        raise InputError(f"{times.size} frames of {width}x{height} pixels are too many for a "
                         "GIF: lower max_frames or size_px")
    # the last sample at or before each frame's instant (the final frame shows the last sample)
    indices = np.clip(np.searchsorted(run.t, times, side="right") - 1, 0, run.t.size - 1)
    indices[-1] = run.t.size - 1
    frames = _Frames(run, robot, (width, height), indices, speed_used, title)
    # the writers take a float rate (their stubs say int): a GIF's delay is 1000 / fps ms
    writer = (PillowWriter(fps=fps) if FORMATS[suffix] == "pillow"  # type: ignore[arg-type]
              else FFMpegWriter(fps=fps))  # type: ignore[arg-type]
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}",
                                    dir=directory)
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_name, 0o666 & ~umask)  # mkstemp's file is private; make it an ordinary one
        writer.setup(frames.fig, tmp_name, _DPI)
        try:
            for t_s, k in zip(times.tolist(), indices.tolist(), strict=True):
                frames.draw(t_s, k, overlay)
                writer.grab_frame()
        except BaseException:
            if not isinstance(writer, PillowWriter):
                with contextlib.suppress(Exception):
                    writer.finish()  # ends the ffmpeg process; its partial file goes below
            raise
        writer.finish()
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return AnimationInfo(path=path, frames=int(times.size), width_px=width, height_px=height,
                         fps=float(fps), speed=float(speed_used),
                         duration_s=float(run.t[-1] - run.t[0]))
