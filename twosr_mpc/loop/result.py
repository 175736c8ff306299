"""The result of one closed-loop task, and its JSON schema."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twosr_mpc.config.tasks import Task, TaskError

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """Everything one closed-loop task produced.

    Arrays are sampled at the control period; sample k holds the state at ``t[k]`` and the input
    applied from ``t[k]`` to ``t[k+1]`` (zero on the last sample). ``sigma[k]`` is 1 for a segment
    that is not rigid (soft or transitioning) and ``stiffness[k]`` names the state.
    """

    task: Task
    planner: str
    model: str
    plant: str
    robot_name: str
    status: str
    success: bool
    task_time_s: float
    t: np.ndarray
    q: np.ndarray
    stiffness: list[tuple[str, str]]
    v: np.ndarray
    wheel_speed_rad_s: np.ndarray
    compute_s: np.ndarray
    telemetry: dict[str, np.ndarray] = field(default_factory=dict)
    saturated_steps: int = 0
    heater_energy_j: float = 0.0
    planner_status: dict[str, int] = field(default_factory=dict)
    final_error: TaskError = field(default_factory=lambda: TaskError(math.nan, math.nan, math.nan))

    @property
    def sigma(self) -> np.ndarray:
        """(n, 2) ints: 1 where a segment is not rigid."""
        return np.array([[int(s != "rigid") for s in pair] for pair in self.stiffness],
                        dtype=int).reshape(-1, 2)

    @property
    def mode_sequence(self) -> list[list[int]]:
        """The stiffness phases in order (1 = not rigid), consecutive repeats merged."""
        phases: list[list[int]] = []
        for s in self.sigma.tolist():
            if not phases or phases[-1] != s:
                phases.append([int(s[0]), int(s[1])])
        return phases

    @property
    def stiffness_switches(self) -> int:
        """How many times a segment left or regained the rigid state."""
        sig = self.sigma
        return int(np.sum(np.abs(np.diff(sig, axis=0)))) if len(sig) > 1 else 0

    def to_dict(self) -> dict:
        """A JSON-ready dict (the ``solve --json`` output)."""
        c = self.compute_s

        def pct(p: float) -> float:
            return float(np.percentile(c, p)) if c.size else 0.0

        traj = {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "sigma": self.sigma.tolist(),
            "stiffness": [list(s) for s in self.stiffness],
            "v": self.v.tolist(),
            "wheel_speed_rad_s": self.wheel_speed_rad_s.tolist(),
        }
        traj.update({k: v.tolist() for k, v in self.telemetry.items()})
        return {
            "success": self.success,
            "status": self.status,
            "planner": self.planner,
            "model": self.model,
            "plant": self.plant,
            "robot": self.robot_name,
            "task": {"name": self.task.name, "start": list(self.task.start),
                     "target": list(self.task.target)},
            "task_time_s": self.task_time_s,
            "stiffness_switches": self.stiffness_switches,
            "mode_sequence": self.mode_sequence,
            "final_error": self.final_error.as_dict(),
            "heater_energy_j": self.heater_energy_j,
            "saturated_steps": self.saturated_steps,
            "planner_status": dict(self.planner_status),
            "compute": {
                "total_s": float(np.sum(c)) if c.size else 0.0,
                "steps": int(c.size),
                "per_step_p50_s": pct(50),
                "per_step_p95_s": pct(95),
                "max_s": float(np.max(c)) if c.size else 0.0,
            },
            "trajectory": traj,
        }
