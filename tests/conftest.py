"""Shared fixtures."""

from __future__ import annotations

import functools

import pytest

import twosr_mpc


@pytest.fixture(scope="session")
def robot() -> twosr_mpc.Robot:
    return twosr_mpc.load_robot()


@functools.cache
def greedy_paper_result(name: str, planner: str = "greedy"):
    """A greedy planner's closed-loop run of a paper task through the thermal plant (Algorithm 1
    by default, or ``"greedy-weighted"``), computed once per session (several test modules
    compare against it)."""
    from twosr_mpc.config.suites import find_case
    from twosr_mpc.simulate import solve

    robot = twosr_mpc.load_robot()
    return solve(find_case(name, robot), robot, planner)


@pytest.fixture(scope="session")
def greedy_paper():
    return greedy_paper_result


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
