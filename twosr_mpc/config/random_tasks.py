"""Seeded random pose-shape tasks drawn from the workspace (the shipped random suites)."""

from __future__ import annotations

import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.config.tasks import Task
from twosr_mpc.errors import InputError

#: The workspace of the paper's experiments, from which random tasks are drawn.
WORKSPACE = {"x_m": (0.22, 0.30), "y_m": (0.19, 0.31), "phi_rad": (-1.0, 1.0),
             "kappa_per_m": (-40.0, 40.0)}


#: The mixes of :func:`random_tasks`.
RANDOM_MIXES = ("kinds", "uniform")


def random_tasks(robot: Robot, n: int, seed: int, prefix: str = "random",
                 mix: str = "kinds") -> list[Task]:
    """A seeded random set of pose-shape tasks.

    Parameters
    ----------
    robot : Robot
        The robot the tasks are validated against.
    n : int
        How many tasks.
    seed : int
        Seed of the generator: ``numpy.random.default_rng(seed)`` for the kinds mix and
        ``default_rng([seed, 1])`` (another stream of the same seed) for the uniform mix, so that
        the two suites of one seed share no task; the tasks are a pure function of ``n``,
        ``seed`` and ``mix``.
    prefix : str
        Task names are ``f"{prefix}-{i:03d}"``, from 1.
    mix : {"kinds", "uniform"}
        How the target curvatures are drawn (below).

    Distribution, mix="kinds": start and target positions uniform in the paper's workspace
    (:data:`WORKSPACE`: x in [0.22, 0.30] m, y in [0.19, 0.31] m, heading in [-1, 1] rad), start
    curvatures uniform in [-40, 40] 1/m; the tasks cycle through four kinds, so a quarter need no
    reshaping (target curvatures = start), a quarter reshape VSS1 only, a quarter VSS2 only and a
    quarter both, each reshaped target curvature uniform in [-40, 40] 1/m and at least 3 1/m from
    its start (so that it really needs reshaping).

    Distribution, mix="uniform": start and target configurations drawn independently and
    uniformly from the paper's workspace (:data:`WORKSPACE`: x in [0.22, 0.30] m, y in
    [0.19, 0.31] m, heading in [-1, 1] rad, both curvatures in [-40, 40] 1/m); a segment then
    keeps its curvature (within the 1 1/m tolerance) only by chance.
    """
    if n < 1:
        raise InputError(f"random_tasks needs n >= 1, got {n}")
    if mix not in RANDOM_MIXES:
        raise InputError(f"random_tasks: unknown mix {mix!r}; choose one of "
                         f"{', '.join(RANDOM_MIXES)}")
    rng = np.random.default_rng(seed if mix == "kinds" else [seed, 1])
    lo = np.array([WORKSPACE[k][0] for k in ("x_m", "y_m", "phi_rad")])
    hi = np.array([WORKSPACE[k][1] for k in ("x_m", "y_m", "phi_rad")])
    klo, khi = WORKSPACE["kappa_per_m"]
    out = []
    for i in range(n):
        start_pose, target_pose = rng.uniform(lo, hi), rng.uniform(lo, hi)
        k0 = rng.uniform(klo, khi, 2)
        if mix == "uniform":
            k1 = rng.uniform(klo, khi, 2)
        else:
            kind = i % 4  # 0 none, 1 VSS1, 2 VSS2, 3 both
            k1 = k0.copy()
            for j, needed in ((0, kind in (1, 3)), (1, kind in (2, 3))):
                if needed:
                    while abs(k1[j] - k0[j]) < 3.0:
                        k1[j] = rng.uniform(klo, khi)
        out.append(Task.from_arrays(f"{prefix}-{i + 1:03d}", np.r_[start_pose, k0],
                                    np.r_[target_pose, k1], robot))
    return out
