"""Faults that can be injected into the thermal plant."""

from __future__ import annotations

from dataclasses import dataclass

from twosr_mpc.errors import InputError, require_number

__all__ = ["FAULTS", "FaultSpec"]


#: Faults that can be injected into :class:`ThermalPlant`.
FAULTS = ("thermistor_open", "thermistor_stuck", "heater_open", "wheel_stall")


@dataclass(frozen=True)
class FaultSpec:
    """A fault injected into :class:`ThermalPlant` from time ``at_s`` on.

    ``kind`` is one of :data:`FAULTS`; ``index`` is the segment (0, 1) for thermal faults and the
    wheel (0-3) for ``"wheel_stall"``.
    """

    kind: str
    index: int
    at_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULTS:
            raise InputError(f"unknown fault {self.kind!r}: choose one of {', '.join(FAULTS)}")
        top = 3 if self.kind == "wheel_stall" else 1
        if isinstance(self.index, bool) or not isinstance(self.index, int) or not (
                0 <= self.index <= top):
            raise InputError(f"fault {self.kind!r} needs an index from 0 to {top}, "
                             f"got {self.index!r}")
        require_number(self.at_s, "fault time", strict=False)
