"""Shared fixtures."""

from __future__ import annotations

import json

import pytest

import twosr_mpc


@pytest.fixture(scope="session")
def robot() -> twosr_mpc.Robot:
    return twosr_mpc.load_robot()


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory, worker_id):
    """``paper_run(name, planner="greedy")``: a planner's closed-loop run of a paper task through
    the thermal plant on the robot file, computed once per test session and shared by every
    test module that compares against it. Under pytest-xdist the workers share it too: the
    first to ask runs it (under a lock per run) and writes its JSON next to the session's
    temporary directory; every worker reads it back (:meth:`RunResult.from_dict`)."""
    from filelock import FileLock

    from twosr_mpc.config.suites import find_case
    from twosr_mpc.fileio import write_json
    from twosr_mpc.loop.result import RunResult
    from twosr_mpc.simulate import solve

    base = tmp_path_factory.getbasetemp()
    shared = base if worker_id == "master" else base.parent
    memo: dict[tuple[str, str], RunResult] = {}

    def get(name: str, planner: str = "greedy") -> RunResult:
        key = (name, planner)
        if key not in memo:
            path = shared / f"paper-run-{name}-{planner}.json"
            with FileLock(str(path) + ".lock"):
                if not path.is_file():
                    robot = twosr_mpc.load_robot()
                    write_json(path, solve(find_case(name, robot), robot, planner).to_dict())
                # every worker, the one that ran it too, sees the same result: its JSON's
                memo[key] = RunResult.from_dict(json.loads(path.read_text("utf-8")))
        return memo[key]

    return get


@pytest.fixture(scope="session")
def greedy_paper(paper_run):
    """A greedy planner's shared run of a paper task (:func:`paper_run`): Algorithm 1 by
    default, or ``"greedy-weighted"``."""
    return paper_run


@pytest.fixture
def cli(capsys):
    """Run ``twosr-mpc`` in-process: ``cli(*args) -> (exit code, stdout, stderr)``."""
    from twosr_mpc.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse usage errors
            code = int(exc.code)
        out, err = capsys.readouterr()
        return code, out, err

    return run
