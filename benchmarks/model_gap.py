"""How far the paper's log-spiral model is from the exact constant-curvature model.

Two measurements, printed as Markdown (and optionally written as JSON):

1. Case 2 drift: bend one soft segment by 1 rad with the far LU (mode VSS1 soft, LU2 driving,
   and mode VSS2 soft, LU1 driving) from a straight fibre and from pre-bent ones. The LU next to
   the soft segment should stay still; its wheels' displacement is the model's drift. The exact
   model keeps them still by construction (to integration error).
2. Curvature-rate error: the curvature rate per unit LU speed (dkappa/dt / v) of each soft-state
   case over |kappa| <= 100 1/m, paper against exact, as a relative error.

Usage: ``python benchmarks/model_gap.py [--json FILE]``
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from twosr_mpc import load_robot
from twosr_mpc.model.geometry import wheel_positions
from twosr_mpc.model.kinematics import LEVERS, jacobian, simulate

SPEED_M_S = 0.01
BEND_RAD = 1.0


def case2_drift(robot, model: str, sigma, v, q0) -> float:
    """Largest displacement (m) of the still LU's wheels over a 1 rad bend."""
    j = 0 if sigma == (1, 0) else 1  # the segment that bends
    still_wheels = [0, 1] if sigma == (1, 0) else [2, 3]
    # time for 1 rad at the exact model's initial rate is a rough guide: integrate until
    # |delta alpha| reaches 1 rad
    l_seg = robot.geometry.segment_length_m
    target_dk = BEND_RAD / l_seg
    t, q = simulate(q0, sigma, v, 60.0, robot, model, dt_s=0.005)
    dk = np.abs(q[:, 3 + j] - q0[3 + j])
    k_end = int(np.argmax(dk >= target_dk)) if np.any(dk >= target_dk) else len(q) - 1
    p0 = wheel_positions(q0, robot)[still_wheels]
    p1 = wheel_positions(q[k_end], robot)[still_wheels]
    return float(np.max(np.linalg.norm(p1 - p0, axis=1)))


def rate_errors(robot) -> list[dict]:
    kappas = np.linspace(-100.0, 100.0, 201)
    rows = []
    for mode, col in LEVERS:
        j = 3 if mode == (1, 0) else 4  # the row of the bending curvature
        if mode == (1, 1):
            j = 3
        exact, paper = [], []
        for k in kappas:
            q = np.zeros(5)
            if mode == (1, 1):
                q[3] = q[4] = np.clip(k, -75, 75)
            else:
                q[j] = k
            exact.append(jacobian(q, mode, robot, "exact")[j, col])
            paper.append(jacobian(q, mode, robot, "paper")[j, col])
        exact_a, paper_a = np.asarray(exact), np.asarray(paper)
        rel = np.abs(paper_a - exact_a) / np.abs(exact_a)
        rows.append({"mode": list(mode), "input": ["v1", "v2"][col],
                     "exact_at_0": float(exact_a[100]), "paper_at_0": float(paper_a[100]),
                     "rel_err_median": float(np.median(rel)), "rel_err_max": float(np.max(rel))})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="also write the numbers as JSON")
    args = parser.parse_args()
    robot = load_robot()
    drift_rows = []
    for pre in (0.0, 20.0, -20.0):
        for sigma, v, k_index in (((1, 0), [0, SPEED_M_S, 0, 0, 0], 3),
                                  ((0, 1), [SPEED_M_S, 0, 0, 0, 0], 4)):
            q0 = np.zeros(5)
            q0[k_index] = pre
            row = {"sigma": list(sigma), "start_kappa_per_m": pre}
            for model in ("exact", "paper"):
                row[f"{model}_drift_mm"] = 1e3 * case2_drift(robot, model, sigma, v, q0)
            drift_rows.append(row)
    rates = rate_errors(robot)
    print("## Case 2: drift of the still LU's wheels over a 1 rad bend\n")
    print("| mode | start kappa (1/m) | exact (mm) | paper (mm) |")
    print("|---|---|---|---|")
    for r in drift_rows:
        print(f"| {r['sigma']} | {r['start_kappa_per_m']:g} | {r['exact_drift_mm']:.2e} | "
              f"{r['paper_drift_mm']:.1f} |")
    print("\n## Curvature rate per unit LU speed, |kappa| <= 100 1/m (1/m^2)\n")
    print("| mode | input | exact at 0 | paper at 0 | rel. error median | rel. error max |")
    print("|---|---|---|---|---|---|")
    for r in rates:
        print(f"| {r['mode']} | {r['input']} | {r['exact_at_0']:.1f} | {r['paper_at_0']:.1f} | "
              f"{r['rel_err_median']:.0%} | {r['rel_err_max']:.0%} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"case2_drift": drift_rows, "curvature_rate": rates}, fh, indent=1)


if __name__ == "__main__":
    main()
