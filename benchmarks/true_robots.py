"""The MPC on true robots that are not its model: the targets of sampled robots.

Usage::

    python benchmarks/true_robots.py --robots 20 --uniform 10 -j 2 --out true-robots
    python benchmarks/true_robots.py --robots 4 --uniform 5 --sensors paper -j 2 --out true-camera

Every task of the paper's five and the first ``--uniform`` tasks of the uniform suite runs on
``--robots`` true robots sampled from the robot file's ``[variation]`` table (seeds 0 … N − 1,
:func:`twosr_mpc.config.variation.sample_robot`), with the controller keeping the robot file:
the MPC, both greedy baselines, and the *oracle* (the MPC given the true robot as its model).
With ``--sensors paper`` every run sees the robot through the paper's camera (the
configuration filter's estimate, not the exact configuration), each true robot with its own
camera noise (the run's seed is the robot's index). The sweep is a ``twosr-mpc bench`` sweep
(resumable: ``OUT/runs.jsonl``). It then reports:

* the MPC's success rate and its runs that ended with ``max_time``;
* the MPC's heater switches against the stated bound (at most
  :data:`~twosr_mpc.analysis.true_robots.HEATER_SWITCHES_PER_SEGMENT` per segment: one heating
  cycle, the heater switching once per intended transition);
* the MPC's task time over the oracle's on the same robot and task: the median and the largest;
* the share of pairs on which the MPC was no slower than the faster greedy;

and the same per true robot (:mod:`twosr_mpc.analysis.true_robots` computes them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twosr_mpc.analysis.bench import BenchRun, run_bench_jobs
from twosr_mpc.analysis.true_robots import targets_table
from twosr_mpc.config.params import load_robot
from twosr_mpc.config.suites import default_suites
from twosr_mpc.plants.thermal import SENSOR_PROFILES

#: The planners run on each true robot (and the oracle MPC besides).
PLANNERS = ("greedy", "greedy-weighted", "mpc")


def runs(n_robots: int, n_uniform: int, sensors: str = "ideal") -> list[BenchRun]:
    """The sweep's runs (with the ideal sensors all with seed 0, as the recorded sweeps ran;
    under the camera each true robot with its own camera noise)."""
    robot = load_robot()
    suites = {s.name: s for s in default_suites(robot)}
    tasks = list(suites["paper"].tasks) + list(suites["uniform"].tasks)[:n_uniform]
    out = []
    for v in range(n_robots):
        seed = 0 if sensors == "ideal" else v
        for task in tasks:
            out += [BenchRun(task, p, seed=seed, variation=v, sensors=sensors)
                    for p in PLANNERS]
            out.append(BenchRun(task, "mpc", seed=seed, variation=v, oracle=True,
                                sensors=sensors))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=20, help="true robots (default 20)")
    parser.add_argument("--uniform", type=int, default=10,
                        help="uniform tasks besides the paper's five (default 10)")
    parser.add_argument("--sensors", choices=SENSOR_PROFILES, default="ideal",
                        help="what measures the configuration (default ideal)")
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--out", default="true-robots")
    args = parser.parse_args()
    todo = runs(args.robots, args.uniform, args.sensors)
    out = Path(args.out)
    rows = run_bench_jobs(todo, args.jobs, out, None)
    text = targets_table(rows, load_robot())
    (out / "targets.md").write_text(text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
