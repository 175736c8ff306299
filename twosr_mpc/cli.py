"""The ``twosr-mpc`` command line: a thin layer over the library.

Exit codes: 0 the task was reached (or the simulation ran to its end), 1 it was not (or the
simulation stopped early on a limit), 2 bad input. Bad input is reported as one line on stderr.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from twosr_mpc import __version__
from twosr_mpc.config.params import Robot, load_robot
from twosr_mpc.config.suites import find_case
from twosr_mpc.config.tasks import Task, task_configuration
from twosr_mpc.controllers import GREEDY_PLANNERS, PLANNERS
from twosr_mpc.errors import InputError, TwosrError, require_count, require_number
from twosr_mpc.fileio import write_json
from twosr_mpc.loop.result import RunResult
from twosr_mpc.loop.simulator import DEFAULT_MAX_TIME_S, MAX_TIME_S
from twosr_mpc.model.kinematics import MODELS, integrate
from twosr_mpc.model.modes import as_sigma, mode_name
from twosr_mpc.model.wheels import WHEEL_RULES
from twosr_mpc.plants import PLANTS
from twosr_mpc.plants.faults import FAULTS, FaultSpec
from twosr_mpc.plants.thermal import MAX_SLIP_SIGMA, SENSOR_PROFILES, PlantOptions
from twosr_mpc.simulate import solve

__all__ = ["main", "build_parser"]

EXIT_REACHED, EXIT_NOT_REACHED, EXIT_BAD_INPUT = 0, 1, 2

#: Options whose value is a number or a list of numbers, and so may start with a minus sign.
_NUMERIC_OPTIONS = ("--start", "--target", "--sigma", "--velocity", "--slip", "--seed",
                    "--max-time", "--start-c", "--duration", "--dt", "--seeds", "--jobs")
#: A value, not an option: a negative number (also -inf, -nan) or a comma-separated list.
_NEGATIVE = re.compile(r"^-(?:[\d.]|inf|nan)|^-[^-].*,", re.IGNORECASE)
#: Most parallel worker processes of ``bench -j`` and most runs of one sweep.
MAX_JOBS = 256
#: The bench's planners unless ``--planners`` says otherwise: both greedy baselines and the MPC.
DEFAULT_BENCH_PLANNERS = ",".join((*GREEDY_PLANNERS, "mpc"))
MAX_BENCH_RUNS = 1_000_000


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def parse_numbers(text: str, n: int, what: str) -> np.ndarray:
    """Parse ``"a,b,c"`` into n finite floats, with a one-line error naming the option."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != n:
        raise InputError(f"{what} needs {n} comma-separated numbers, got {len(parts)}: {text!r}")
    values = []
    for i, p in enumerate(parts):
        try:
            x = float(p)
        except ValueError:
            raise InputError(f"{what}: item {i + 1} is not a number: {p!r}") from None
        if not math.isfinite(x):
            raise InputError(f"{what}: item {i + 1} must be finite, got {p!r}")
        values.append(x)
    return np.asarray(values)


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """Let ``--start -0.1,0,...`` (or ``--max-time -inf``) through: argparse would take the value
    for an option and report a missing value instead of the bad number."""
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        arg = argv[i]
        if arg in _NUMERIC_OPTIONS and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{arg}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(arg)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``twosr-mpc``: its subcommands and their options."""
    parser = _Parser(prog="twosr-mpc", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"twosr-mpc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("solve", help="solve a pose-shape task")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--start", metavar="X,Y,PHI,K1,K2",
                       help="start configuration (m, m, rad, 1/m, 1/m)")
    which.add_argument("--case", metavar="NAME", help="a shipped task, e.g. paper-1")
    p.add_argument("--target", metavar="X,Y,PHI,K1,K2", help="target configuration (with --start)")
    p.add_argument("--planner", default="mpc", choices=PLANNERS,
                   help="mpc: the mixed-integer MPC (default); greedy: the paper's Algorithm 1; "
                        "greedy-weighted: its weighted variant")
    p.add_argument("--model", default="exact", choices=MODELS)
    p.add_argument("--robot", metavar="FILE",
                   help="the controller's robot TOML file (default: the prototype)")
    truth = p.add_mutually_exclusive_group()
    truth.add_argument("--true-robot", metavar="FILE",
                       help="the plant's robot TOML file (default: the controller's)")
    truth.add_argument("--variation", type=int, metavar="SEED",
                       help="the plant's robot sampled from the robot file's [variation] table "
                            "with this seed (an integer >= 0)")
    p.add_argument("--wheels", default=WHEEL_RULES[0], choices=WHEEL_RULES,
                   help="soft-mode wheels: rolling with the geometry (default) or the paper's "
                        "eq. 1 (wheels 2 and 4 held; their skid is reported)")
    p.add_argument("--plant", default="thermal", choices=PLANTS,
                   help="thermal: stiffness follows the heaters (default); ideal: instant")
    p.add_argument("--sensors", default=SENSOR_PROFILES[0], choices=SENSOR_PROFILES,
                   help="what measures the configuration: ideal, exact (default); paper, the "
                        "overhead camera of the robot file's [sensors] (thermal plant only)")
    p.add_argument("--slip", type=float, default=0.0, metavar="SIGMA",
                   help=f"relative wheel-slip noise (standard deviation, 0 to {MAX_SLIP_SIGMA:g}, "
                        "default 0)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the slip noise and of the camera's (an integer >= 0, default 0)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND:INDEX[@T]",
                   help=f"inject a fault ({', '.join(FAULTS)}) into segment or wheel INDEX "
                        "from time T s on; repeatable")
    p.add_argument("--max-time", type=float, default=DEFAULT_MAX_TIME_S, metavar="S",
                   help=f"simulated time limit in seconds (default {DEFAULT_MAX_TIME_S:g}, "
                        f"at most {MAX_TIME_S:g})")
    p.add_argument("--max-wall", type=float, default=None, metavar="S",
                   help="wall-clock limit of the run in seconds (default none): ends it with the "
                        "status wall_time")
    p.add_argument("--realtime", action="store_true",
                   help="charge the controller's compute in simulated time: a command reaches "
                        "the plant at the first control tick after its computation ends, the "
                        "last one holding until then (the misses are counted)")
    p.add_argument("--json", metavar="FILE", help="write the full result as JSON")
    p.add_argument("--plot", metavar="FILE", help="write a PNG of the motion")
    p.add_argument("--animate", metavar="FILE",
                   help="write an animation of the run (.gif; .mp4 when ffmpeg is installed)")

    a = sub.add_parser("animate", help="animate a result written by solve --json")
    a.add_argument("result", metavar="RESULT.json", help="a result of twosr-mpc solve --json")
    a.add_argument("--out", required=True, metavar="FILE",
                   help="the animation: .gif, or .mp4 when ffmpeg is installed")
    a.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    a.add_argument("--speed", type=float, default=1.0, metavar="X",
                   help="simulated seconds per second of video (default 1; raised to keep to "
                        "--max-frames)")
    a.add_argument("--max-frames", type=int, default=150, metavar="N",
                   help="at most this many frames (default 150)")
    a.add_argument("--size", default="560x420", metavar="WxH",
                   help="frame size in pixels (default 560x420)")
    a.add_argument("--robot", metavar="FILE",
                   help="robot TOML file the result was computed for (default: the prototype)")

    th = sub.add_parser("thermal", help="melt and solidify times and the heater loops' margins")
    th.add_argument("--start-c", type=float, default=22.0, metavar="C",
                    help="initial temperature of the solid segment (default 22)")
    th.add_argument("--robot", metavar="FILE")
    th.add_argument("--json", metavar="FILE")

    s = sub.add_parser("simulate", help="forward kinematics at constant stiffness and input")
    s.add_argument("--start", required=True, metavar="X,Y,PHI,K1,K2")
    s.add_argument("--sigma", required=True, metavar="S1,S2", help="stiffness, 0 rigid 1 soft")
    s.add_argument("--velocity", required=True, metavar="V1,V2,U0,V0,R0",
                   help="input: LU speeds (m/s) and body twist (m/s, m/s, rad/s)")
    s.add_argument("--duration", required=True, type=float, metavar="S")
    s.add_argument("--dt", type=float, default=0.01, metavar="S", help="RK4 step (default 0.01)")
    s.add_argument("--model", default="exact", choices=MODELS)
    s.add_argument("--robot", metavar="FILE")
    s.add_argument("--json", metavar="FILE", help="write t and q as JSON")

    b = sub.add_parser("bench", help="run planners over task suites and seeds (resumable)")
    b.add_argument("--suite", action="append", default=[], metavar="FILE",
                   help="task-suite TOML file; repeatable (default: the shipped suites)")
    b.add_argument("--planners", default=DEFAULT_BENCH_PLANNERS, metavar="P1,P2",
                   help=f"comma-separated planners ({', '.join(PLANNERS)}; default "
                        f"{DEFAULT_BENCH_PLANNERS})")
    b.add_argument("--model", default="exact", choices=MODELS)
    b.add_argument("--slip", type=float, default=0.0, metavar="SIGMA",
                   help=f"relative wheel-slip noise (standard deviation, 0 to {MAX_SLIP_SIGMA:g}, "
                        "default 0)")
    b.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="run the slip seeds 0 .. N-1 (default 1)")
    b.add_argument("--dask", metavar="ADDRESS",
                   help="run on a dask.distributed scheduler (optional extra: "
                        "pip install 'twosr_mpc[dask]')")
    b.add_argument("-j", "--jobs", type=int, default=1, metavar="N",
                   help="parallel worker processes (default 1: in this process)")
    b.add_argument("--out", default="bench-out", metavar="DIR",
                   help="output directory: runs.jsonl, runs.csv, summary.md (default bench-out)")
    b.add_argument("--robot", metavar="FILE", help="robot TOML file (default: the prototype)")
    b.add_argument("--sensors", default=SENSOR_PROFILES[0], choices=SENSOR_PROFILES,
                   help="what measures the configuration: ideal (default) or paper, the "
                        "camera (its noise seeded with each run's seed)")
    b.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=True,
                   help="charge each control step's compute in simulated time, as solve "
                        "--realtime does (the default); --no-realtime: free compute, each "
                        "command applied at once")
    b.add_argument("--variations", type=int, default=0, metavar="N",
                   help="also run every task on N true robots sampled from the robot file's "
                        "[variation] table (seeds 0 .. N-1; default 0: the robot file's own)")
    b.add_argument("--oracle", action="store_true",
                   help="with --variations: also run each planner given the true robot as its "
                        "model")
    return parser


def _lanes_line(res: RunResult) -> str:
    """The solve summary's line on the worker's jobs and the age of the plans followed."""
    c = res.compute
    lanes = ", ".join(f"{lane} {d['jobs']} jobs (latency p50 {d['latency_p50_s']:.2f} s, max "
                      f"{d['latency_max_s']:.2f} s)" for lane, d in c.lanes.items())
    return (f"  worker: {lanes}; plans followed at age p50 {c.plan_age_p50_s:.2f} s, "
            f"max {c.plan_age_max_s:.2f} s")


def _check_output(path: str | None, suffixes: tuple[str, ...], what: str) -> None:
    if path is None:
        return
    if "\x00" in path:
        raise InputError(f"{what} file {path!r}: a path cannot contain a NUL character")
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise InputError(f"{what} file {path!r} must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{what} file {path!r}: directory {str(parent)!r} does not exist")
    if p.is_dir():
        raise InputError(f"{what} file {path!r} is a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{what} file {path!r}: directory {str(parent)!r} is not writable")


def _check_out_dir(path: str, what: str) -> Path:
    if "\x00" in path:
        raise InputError(f"{what} {path!r}: a path cannot contain a NUL character")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {path!r} is not a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{what} {path!r}: directory {str(parent)!r} does not exist")
    writable = p if p.is_dir() else parent
    if not os.access(writable, os.W_OK | os.X_OK):
        raise InputError(f"{what} {path!r}: directory {str(writable)!r} is not writable")
    return p


def _task_from_args(args: argparse.Namespace, robot: Robot) -> Task:
    if args.case is not None:
        if args.target is not None:
            raise InputError("--target goes with --start, not with --case")
        return find_case(args.case, robot)
    if args.target is None:
        raise InputError("--start needs --target")
    start = task_configuration(parse_numbers(args.start, 5, "--start"), robot, "--start")
    target = task_configuration(parse_numbers(args.target, 5, "--target"), robot, "--target")
    return Task.from_arrays("custom", start, target, robot)


def parse_fault(text: str) -> FaultSpec:
    """Parse ``KIND:INDEX[@T]``, e.g. ``heater_open:0@5``."""
    m = re.fullmatch(r"\s*([a-z_]+)\s*:\s*(\d+)\s*(?:@\s*([^\s]+))?\s*", text)
    if m is None:
        raise InputError(f"--fault must look like KIND:INDEX[@T], got {text!r}")
    at_s = 0.0
    if m.group(3) is not None:
        try:
            at_s = float(m.group(3))
        except ValueError:
            raise InputError(f"--fault time is not a number: {m.group(3)!r}") from None
    return FaultSpec(m.group(1), int(m.group(2)), at_s)


#: Names of the phases of ``mode_sequence`` (1: the segment is not rigid: soft or on its way).
_PHASE_NAMES: dict[tuple[int, ...], str] = {
    (0, 0): "rigid", (0, 1): "VSS2 unlocked", (1, 0): "VSS1 unlocked", (1, 1): "both unlocked",
}


def _summary(res: RunResult) -> str:
    modes = " -> ".join(_PHASE_NAMES[tuple(m)] for m in res.mode_sequence)
    e = res.final_error
    head = (f"{res.task.name}: reached in {res.task_time_s:.2f} s" if res.success
            else f"{res.task.name}: NOT reached ({res.status}) after {res.t[-1]:.2f} s")
    return "\n".join([
        f"{head}  [{res.planner} planner, {res.model} model]",
        f"  modes: {modes}  ({res.stiffness_switches} stiffness switches)",
        f"  final error: position {e.position_m * 1e3:.2f} mm, heading {e.orientation_rad:.4f} rad,"
        f" curvature {e.curvature_per_m:.2f} 1/m",
        f"  heater energy: {res.heater_energy_j:.0f} J; wheel command cut on "
        f"{res.saturated_steps} steps ({res.plant} plant)",
        f"  compute: {float(np.sum(res.compute_s)):.3f} s over {res.compute_s.size} steps"
        + (f" (p95 {np.percentile(res.compute_s, 95) * 1e3:.2f} ms, max "
           f"{np.max(res.compute_s) * 1e3:.0f} ms per step)" if res.compute_s.size else ""),
    ] + ([f"  realtime: {res.deadline_misses} deadline misses, at most "
          f"{res.deadline_miss_run_max} in a row"] if res.realtime else [])
      + ([_lanes_line(res)] if res.compute.lanes else [])
      + (["  planner status: " + ", ".join(f"{k} {v}" for k, v in sorted(
        res.planner_status.items()))] if res.planner_status else []))


def _cmd_solve(args: argparse.Namespace) -> int:
    require_number(args.max_time, "--max-time", maximum=MAX_TIME_S)
    require_count(args.seed, "--seed")
    _check_output(args.json, (".json",), "--json")
    _check_output(args.plot, (".png",), "--plot")
    _check_animation(args.animate, "--animate")
    require_number(args.slip, "--slip", strict=False, maximum=MAX_SLIP_SIGMA)
    if args.sensors != "ideal" and args.plant != "thermal":
        raise InputError(f"--sensors {args.sensors} needs the thermal plant (the {args.plant} "
                         f"plant has no camera)")
    options = PlantOptions(slip_sigma=args.slip, seed=args.seed,
                           faults=tuple(parse_fault(f) for f in args.fault),
                           wheel_rule=args.wheels, sensors=args.sensors)
    robot = load_robot(args.robot)
    if args.variation is not None:
        from twosr_mpc.config.variation import sample_robot

        require_count(args.variation, "--variation")
        true_robot = sample_robot(robot, args.variation)
    else:
        true_robot = load_robot(args.true_robot) if args.true_robot else robot
    task = _task_from_args(args, robot)
    t0 = time.perf_counter()
    if args.max_wall is not None:
        require_number(args.max_wall, "--max-wall")
    res = solve(task, robot, args.planner, args.model, args.max_time, args.plant, options,
                args.max_wall, true_robot=true_robot, realtime=args.realtime)
    res.wall_s = time.perf_counter() - t0
    print(_summary(res))
    if args.json:
        write_json(args.json, res.to_dict())
    if args.plot:
        from twosr_mpc.viz.plotting import plot_result

        plot_result(res, true_robot, args.plot)
    if args.animate:
        from twosr_mpc.viz.animation import animate

        info = animate(res, true_robot, args.animate)
        print(f"  animation: {info.frames} frames, {info.width_px}x{info.height_px} px "
              f"-> {args.animate}")
    return EXIT_REACHED if res.success else EXIT_NOT_REACHED


def _check_animation(path: str | None, what: str) -> None:
    """An animation's output path, checked before anything runs (extension, ffmpeg, dir)."""
    if path is None:
        return
    from twosr_mpc.viz.animation import FORMATS, check_output_path

    _check_output(path, tuple(FORMATS), what)
    check_output_path(path)


def _parse_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise InputError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 560x420, got {text!r}")
    return int(parts[0]), int(parts[1])


def _cmd_animate(args: argparse.Namespace) -> int:
    from twosr_mpc.viz.animation import animate, load_result

    _check_animation(args.out, "--out")
    size = _parse_size(args.size)
    robot = load_robot(args.robot)
    result = load_result(args.result)
    info = animate(result, robot, args.out, fps=args.fps, speed=args.speed,
                   max_frames=args.max_frames, size_px=size)
    print(f"{args.out}: {info.frames} frames, {info.width_px}x{info.height_px} px, "
          f"{info.video_s:.1f} s of video at {info.speed:.3g}x")
    return EXIT_REACHED


def _cmd_thermal(args: argparse.Namespace) -> int:
    from twosr_mpc.analysis.margins import loop_margins
    from twosr_mpc.model.thermal import transition_times

    _check_output(args.json, (".json",), "--json")
    if not math.isfinite(args.start_c):
        raise InputError(f"--start-c must be finite, got {args.start_c}")
    robot = load_robot(args.robot)
    th = robot.thermal
    if not (th.thermistor_min_c < args.start_c < th.melting_point_c):
        raise InputError(f"--start-c must be above {th.thermistor_min_c:g} C (the thermistor's "
                         f"floor) and below the melting point {th.melting_point_c:g} C, "
                         f"got {args.start_c:g}")
    times = transition_times(robot, args.start_c)
    margins = loop_margins(robot)
    print(f"from {args.start_c:g} C: fully molten after {times['melt_s']:.1f} s, "
          f"then fully solid after {times['solidify_s']:.1f} s")
    for name in ("inner", "outer"):
        m = margins[name]
        print(f"  {name} loop: gain margin {m['gain_margin_db']:.1f} dB, "
              f"phase margin {m['phase_margin_deg']:.1f} deg")
    if args.json:
        write_json(args.json, {"start_c": args.start_c, **times, "margins": margins})
    return EXIT_REACHED


def _cmd_simulate(args: argparse.Namespace) -> int:
    _check_output(args.json, (".json",), "--json")
    robot = load_robot(args.robot)
    q0 = task_configuration(parse_numbers(args.start, 5, "--start"), robot, "--start")
    sigma = as_sigma(parse_numbers(args.sigma, 2, "--sigma"), "--sigma")
    v = parse_numbers(args.velocity, 5, "--velocity")
    require_number(args.duration, "--duration", strict=False)
    require_number(args.dt, "--dt")
    traj = integrate(q0, sigma, v, args.duration, robot, args.model, args.dt)
    if not np.all(np.isfinite(traj.q)):
        raise InputError("--velocity is too large: the configuration overflowed within "
                         f"--duration {args.duration:g} s")
    qf = traj.q[-1]
    print(f"simulated {traj.t[-1]:.3f} s in mode {mode_name(sigma)} ({args.model} model): "
          f"{traj.status}")
    print("  final q: x {:.4f} m, y {:.4f} m, phi {:.4f} rad, kappa1 {:.2f} 1/m, "
          "kappa2 {:.2f} 1/m".format(*qf))
    if args.json:
        write_json(args.json, {"status": traj.status, "model": args.model,
                               "sigma": list(sigma), "v": v, "t": traj.t, "q": traj.q})
    return EXIT_REACHED if traj.status == "completed" else EXIT_NOT_REACHED


def _parse_planners(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not any(names):
        raise InputError("--planners needs at least one planner name")
    out: list[str] = []
    for name in names:
        if name not in PLANNERS:
            raise InputError(f"--planners: unknown planner {name!r}: choose from "
                             f"{', '.join(PLANNERS)}")
        if name not in out:
            out.append(name)
    return out


def _bench_tasks(args: argparse.Namespace, robot: Robot) -> list[Task]:
    from twosr_mpc.config.suites import default_suites, load_suite

    suites = [load_suite(f, robot) for f in args.suite] if args.suite else default_suites(robot)
    tasks: dict[str, tuple[Task, str]] = {}
    for suite in suites:
        for task in suite.tasks:
            if task.name in tasks and tasks[task.name][0] != task:
                raise InputError(f"task {task.name!r} is defined differently in suites "
                                 f"{tasks[task.name][1]!r} and {suite.name!r}")
            tasks.setdefault(task.name, (task, suite.name))
    return [t for t, _ in tasks.values()]


def _dask_client(address: str):
    """A dask.distributed client of the scheduler at address (its executor runs the sweep)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--dask needs the optional extra: pip install 'twosr_mpc[dask]'") from None
    try:
        return Client(address, timeout=10)
    except OSError as exc:
        raise InputError(f"--dask: cannot reach a scheduler at {address!r} ({exc})") from None


def _cmd_bench(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from twosr_mpc.analysis.bench import BenchRun, run_bench, stderr_progress, summarise

    planners = _parse_planners(args.planners)
    require_number(args.slip, "--slip", strict=False, maximum=MAX_SLIP_SIGMA)
    if args.seeds < 1:
        raise InputError(f"--seeds must be >= 1, got {args.seeds}")
    if not 1 <= args.jobs <= MAX_JOBS:
        raise InputError(f"-j must be >= 1 and <= {MAX_JOBS}, got {args.jobs}")
    if args.variations < 0:
        raise InputError(f"--variations must be >= 0, got {args.variations}")
    if args.oracle and args.variations == 0:
        raise InputError("--oracle needs --variations N (true robots to give the controller)")
    robot = load_robot(args.robot)
    tasks = _bench_tasks(args, robot)
    client = _dask_client(args.dask) if args.dask is not None else None
    out = _check_out_dir(args.out, "--out")
    robots: list[tuple[int | None, bool]] = [(None, False)] if args.variations == 0 else [
        (v, o) for v in range(args.variations) for o in ((False, True) if args.oracle
                                                          else (False,))]
    n_runs = len(tasks) * args.seeds * len(planners) * len(robots)
    if n_runs > MAX_BENCH_RUNS:
        raise InputError(f"the sweep would have {n_runs} runs, more than {MAX_BENCH_RUNS}")
    runs = [BenchRun(task, planner, seed, args.model, args.slip, variation, oracle, args.sensors,
                     args.realtime)
            for task in tasks for seed in range(args.seeds) for planner in planners
            for variation, oracle in robots]
    if client is not None:
        try:
            rows = run_bench(runs, client.get_executor(), out, args.robot, stderr_progress)
        finally:
            client.close()
    elif args.jobs > 1 and len(runs) > 1:
        with ProcessPoolExecutor(max_workers=min(args.jobs, len(runs))) as pool:
            rows = run_bench(runs, pool, out, args.robot, stderr_progress)
    else:
        rows = run_bench(runs, None, out, args.robot, stderr_progress)
    from twosr_mpc.viz.bench_plots import write_plots

    write_plots(rows, out)
    print(summarise(rows), end="")
    failed = sum(not r["success"] for r in rows)
    print(f"{len(rows)} runs, {failed} failed; wrote {out / 'runs.jsonl'}, runs.csv, summary.md "
          "and the plots")
    return EXIT_REACHED if failed == 0 else EXIT_NOT_REACHED


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``twosr-mpc``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        if args.command == "solve":
            return _cmd_solve(args)
        if args.command == "thermal":
            return _cmd_thermal(args)
        if args.command == "bench":
            return _cmd_bench(args)
        if args.command == "animate":
            return _cmd_animate(args)
        return _cmd_simulate(args)
    except TwosrError as exc:
        print(f"twosr-mpc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"twosr-mpc: error: cannot write output: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
