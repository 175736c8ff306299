"""Finite-difference support shared by the model tests (``test_model_fd``,
``test_properties_model``): the central-difference steps, the tolerances of the package's AD
derivatives against them, the FD of the reference geometry and the filter that keeps
configurations away from the kink of the exact model's lever bound.

The finite differences are taken of :mod:`twosr_mpc.testing.reference` (plain numpy), never of the
package's CasADi code, so that they check it independently.
"""

from __future__ import annotations

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.testing import reference

#: Central-difference steps. Pose coordinates (m, rad): the wheel positions' third derivatives by
#: x, y, phi are at most ~0.2 m, so the truncation error h^2/6 * 0.2 is ~3e-12 at 1e-5 while the
#: round-off eps_machine * 0.2 m / h is ~4e-12: balanced.
FD_STEP_POSE = 1e-5
#: Curvature (1/m): a bend-angle step of 4e-6 rad; third derivatives by kappa are ~l^3 * 0.1 m =
#: 6e-6 m^4, so the truncation error is ~1e-14 and round-off (~1e-13 m^2) dominates.
FD_STEP_KAPPA = 1e-4
#: Curvature step for the paper model: the smoothed |kappa l| has third derivatives ~1/eps^2 =
#: 1e6 rad^-2 at |kappa l| ~ eps, so its step must be small compared with eps / l = 0.025 1/m;
#: 1e-5 1/m keeps the truncation error there at ~1e-10 of dF/dkappa (round-off ~1e-11).
FD_STEP_KAPPA_PAPER = 1e-5

#: Configurations whose exact lever is within this factor of singular_lever_m2 are skipped: the
#: bound max(|lever|, thr) has a kink at |lever| = thr, where two correct implementations (or an FD
#: of one) may legitimately fall on different sides.
LEVER_KINK_FACTOR = 2.0
#: ... and those with |lever| below this (m^2), where the bounded rate flips sign with the lever.
LEVER_SIGN_MARGIN = 1e-9

#: Wheel-position Jacobian, d p / d(x, y, phi) (entries ~1 m per unit): the FD error budget of
#: FD_STEP_POSE is ~1e-11 (measured 1.6e-11); 1e-10 leaves a margin of 6 and catches any wrong
#: term.
GEOM_FD_ATOL_POSE = 1e-10
#: d p / d kappa (entries ~4e-3 m^2): measured FD error ~1e-12 m^2; 1e-11 is 2.5e-9 relative.
GEOM_FD_ATOL_KAPPA = 1e-11

#: Exact J vs the FD reference. The reference's lever e . dp/dkappa (~1e-3 m^2) carries a round-off
#: of ~1e-13 m^2 (eps_machine * 0.1 m^2 / FD_STEP_KAPPA, through a matrix inverse), which the rate
#: 1/lever (entries up to ~900 1/m^2 per m/s) amplifies to ~1e-10 relative, measured 4e-7
#: absolute at most. rtol 1e-8 with atol 1e-9 (for entries near zero) uses a tenth of the budget
#: (over 1200 random q with the limits and kappa = 0 included: at most 0.29 of it).
EXACT_FD_RTOL = 1e-8
EXACT_FD_ATOL = 1e-9
#: Paper J (body-position rows, ~1.5 m/m at most) vs the FD reference: the FD error of dF/dkappa
#: is ~1e-10 relative, times K ~ 1e3 1/m^2 -> measured 2.6e-9 absolute; 3e-8 is a margin of ~12.
PAPER_FD_RTOL = 3e-8
PAPER_FD_ATOL = 3e-8


def fd_wheel_jacobian(q: np.ndarray, robot: Robot, frame: str) -> np.ndarray:
    """d(wheel positions)/dq of the reference geometry by central differences, shape (4, 2, 5)."""
    out = np.empty((4, 2, 5))
    for k in range(5):
        h = FD_STEP_POSE if k < 3 else FD_STEP_KAPPA
        e = np.zeros(5)
        e[k] = h
        plus = reference.wheel_positions(q + e, robot, frame)
        minus = reference.wheel_positions(q - e, robot, frame)
        out[:, :, k] = (plus - minus) / (2.0 * h)
    return out


def mode_levers(q: np.ndarray, mode: tuple[int, int], robot: Robot) -> np.ndarray:
    """The reference's (unbounded) levers of mode's two soft columns (none in the rigid mode)."""
    lev = reference.bend_levers(q, robot)
    return np.array([lev[n] for n, (key, _) in enumerate(reference.LEVER_CASES) if key[0] == mode])


def lever_is_smooth(q: np.ndarray, mode: tuple[int, int], robot: Robot) -> bool:
    """Whether mode's levers at q are away from the kink of the bound and from 0, so that the exact
    J is smooth around q (always true in the rigid mode)."""
    if mode == (0, 0):
        return True
    thr = robot.kinematics.singular_lever_m2
    lev = np.abs(mode_levers(q, mode, robot))
    near_kink = np.any((lev > thr / LEVER_KINK_FACTOR) & (lev < thr * LEVER_KINK_FACTOR))
    return bool(not near_kink and np.all(lev > LEVER_SIGN_MARGIN))
