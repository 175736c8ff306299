"""Evaluation rate of the hybrid Jacobian J(q, sigma), for both kinematic models.

Measured, each as calls per second (median over repeats, each repeat timing many calls with
``time.perf_counter``):

* ``casadi public``   -- :func:`twosr_mpc.model.kinematics.jacobian` (input validation included);
* ``casadi raw``      -- the cached CasADi Function ``get_kinematics(robot, model).J`` called
  on arguments already converted to ``casadi.DM`` (output left as DM): the Function alone;
* ``numpy reference`` -- :func:`twosr_mpc.testing.reference.jacobian` (plain numpy, analytic);
* ``casadi batch``    -- :func:`twosr_mpc.model.kinematics.jacobian_batch` over ``--batch`` points,
  reported per configuration.

Ratios are time ratios computed from the medians of the same run: numpy-single / casadi-single
(how much slower the numpy reference is than a single CasADi call, public and raw; below 1 the
numpy reference is faster) and casadi-single / batched-per-config (what batching buys).
Configurations are drawn with a fixed seed and cycle through the four modes.

Usage::

    python benchmarks/jacobian_rate.py [--repeats 7] [--calls 2000] [--batch 10000]
                                       [--json out.json]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.fileio import publish
from twosr_mpc.model import kinematics
from twosr_mpc.model.modes import MODES
from twosr_mpc.testing import reference

SEED = 12345


def _configs(n: int, robot: object, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    kmax = robot.geometry.kappa_max_per_m  # type: ignore[attr-defined]
    qs = np.column_stack([rng.uniform(-1, 1, (n, 2)), rng.uniform(-np.pi, np.pi, n),
                          rng.uniform(-kmax, kmax, (n, 2))])
    sigmas = np.array([MODES[i % len(MODES)] for i in range(n)], dtype=float)
    return qs, sigmas


def _rate(fn: Callable[[], object], calls_per_repeat: int, repeats: int,
          configs_per_call: int = 1) -> tuple[float, list[float]]:
    """Median configurations per second over repeats, and the per-repeat rates."""
    fn()  # warm up (builds and caches Functions, maps)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls_per_repeat):
            fn()
        elapsed = time.perf_counter() - t0
        rates.append(calls_per_repeat * configs_per_call / elapsed)
    return statistics.median(rates), rates


def _cycler(items: list) -> Callable[[], object]:  # type: ignore[type-arg]
    state = {"i": 0}

    def nxt() -> object:
        i = state["i"]
        state["i"] = (i + 1) % len(items)
        return items[i]

    return nxt


def measure(repeats: int, calls: int, batch: int) -> dict:  # type: ignore[type-arg]
    robot = load_robot()
    rng = np.random.default_rng(SEED)
    n_single = 256
    qs, sigmas = _configs(n_single, robot, rng)
    pairs = [(qs[i], (int(sigmas[i, 0]), int(sigmas[i, 1]))) for i in range(n_single)]
    raw_pairs = [(ca.DM(q), ca.DM(s)) for q, s in pairs]
    bqs, bsig = _configs(batch, robot, rng)
    batch_calls = max(3, min(50, int(2e5 // batch)))
    results: dict[str, dict[str, float]] = {}
    for model in kinematics.MODELS:
        kin = kinematics.get_kinematics(robot, model)
        nxt, nxt_raw = _cycler(pairs), _cycler(raw_pairs)

        def public(model: str = model, nxt: Callable[[], object] = nxt) -> object:
            q, s = nxt()  # type: ignore[misc]
            return kinematics.jacobian(q, s, robot, model)

        def raw(kin: kinematics.Kinematics = kin, nxt: Callable[[], object] = nxt_raw) -> object:
            q, s = nxt()  # type: ignore[misc]
            return kin.J(q, s)

        def numpy_ref(model: str = model, nxt: Callable[[], object] = nxt) -> object:
            q, s = nxt()  # type: ignore[misc]
            return reference.jacobian(q, s, robot, model)

        def batched(model: str = model) -> object:
            return kinematics.jacobian_batch(bqs, bsig, robot, model)

        numpy_calls = max(50, calls // 20)  # the reference is slow: fewer calls, same repeats
        r_pub, _ = _rate(public, calls, repeats)
        r_raw, _ = _rate(raw, calls, repeats)
        r_np, _ = _rate(numpy_ref, numpy_calls, repeats)
        r_bat, _ = _rate(batched, batch_calls, repeats, batch)
        results[model] = {
            "casadi_public_per_s": r_pub,
            "casadi_raw_per_s": r_raw,
            "numpy_reference_per_s": r_np,
            "casadi_batch_per_config_per_s": r_bat,
            # time ratios (t_a / t_b = rate_b / rate_a); > 1: the first is slower
            "numpy_single_over_casadi_public": r_pub / r_np,
            "numpy_single_over_casadi_raw": r_raw / r_np,
            "casadi_public_over_batched_per_config": r_bat / r_pub,
            "casadi_raw_over_batched_per_config": r_bat / r_raw,
        }
    return {
        "benchmark": "jacobian_rate",
        "repeats": repeats,
        "calls_per_repeat": calls,
        "batch": batch,
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "numpy": np.__version__,
        "machine": platform.machine(),
        "results": results,
    }


def _fmt_rate(r: float) -> str:
    if r >= 1e6:
        return f"{r / 1e6:.2f} M/s"
    if r >= 1e3:
        return f"{r / 1e3:.1f} k/s"
    return f"{r:.0f} /s"


def markdown(report: dict) -> str:  # type: ignore[type-arg]
    lines = [
        f"J(q, sigma) evaluation rate, median of {report['repeats']} repeats "
        f"(casadi {report['casadi']}, numpy {report['numpy']}, Python {report['python']}); "
        f"batch = {report['batch']} configurations per call. Rates in configurations per "
        "second; ratios are time ratios (> 1: the first is slower).",
        "",
        "| model | casadi public | casadi raw J | numpy reference | casadi batch (per config) "
        "| numpy / casadi public | numpy / casadi raw | casadi public / batched "
        "| casadi raw / batched |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for model, r in report["results"].items():
        lines.append(
            f"| {model} | {_fmt_rate(r['casadi_public_per_s'])} "
            f"| {_fmt_rate(r['casadi_raw_per_s'])} "
            f"| {_fmt_rate(r['numpy_reference_per_s'])} "
            f"| {_fmt_rate(r['casadi_batch_per_config_per_s'])} "
            f"| {r['numpy_single_over_casadi_public']:.2f}x "
            f"| {r['numpy_single_over_casadi_raw']:.2f}x "
            f"| {r['casadi_public_over_batched_per_config']:.1f}x "
            f"| {r['casadi_raw_over_batched_per_config']:.1f}x |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats (median reported)")
    parser.add_argument("--calls", type=int, default=2000,
                        help="single calls per repeat (the numpy reference makes 1/20 of them)")
    parser.add_argument("--batch", type=int, default=10000, help="configurations per batch call")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.calls < 1 or args.batch < 1:
        parser.error("--repeats, --calls and --batch must be >= 1")
    report = measure(args.repeats, args.calls, args.batch)
    publish(markdown(report), report, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
