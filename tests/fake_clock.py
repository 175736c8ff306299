"""A clock for the tests of compute charged in simulated time: it reads ``now``, which the test
(or a fake computation) advances, so the accounting is checked exactly."""

from __future__ import annotations


class FakeClock:
    """Returns ``now``; nothing else moves it."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now
