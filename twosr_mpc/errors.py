"""Exceptions raised by twosr_mpc.

Every error a user can cause derives from :class:`TwosrError` (a ``ValueError``), and its message
is one line that names the problem, so that the command line can print it as it is.
"""

from __future__ import annotations

import math

import numpy as np


class TwosrError(ValueError):
    """Base class of the errors caused by bad input (files, numbers, options)."""


class ConfigError(TwosrError):
    """A robot or task file is missing, unreadable or invalid."""


class InputError(TwosrError):
    """A configuration, stiffness or velocity given to the model is malformed or out of range."""


def _as_finite_float(value: object) -> float | None:
    """``value`` as a float if it is a real number (not a bool) with a finite value, else None."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        return None
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        return None
    return x if math.isfinite(x) else None


def require_number(value: object, name: str, *, minimum: float = 0.0, strict: bool = True,
                   maximum: float = math.inf) -> float:
    """``value`` as a float if it is a finite number above ``minimum`` (or at least it, when not
    ``strict``) and at most ``maximum``; else an :class:`InputError` naming ``name``."""
    x = _as_finite_float(value)
    if x is not None and (x > minimum if strict else x >= minimum) and x <= maximum:
        return x
    bound = f"{'>' if strict else '>='} {minimum:g}"
    if maximum < math.inf:
        bound += f" and <= {maximum:g}"
    raise InputError(f"{name} must be a finite number {bound}, got {short_repr(value)}")


def require_count(value: object, name: str, *, minimum: int = 0) -> int:
    """``value`` as an int if it is an integer (not a bool) of at least ``minimum``; else an
    :class:`InputError` naming ``name``."""
    if (not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer))
            and value >= minimum):
        return int(value)
    raise InputError(f"{name} must be an integer >= {minimum}, got {short_repr(value)}")


#: Longest repr that an error message quotes in full.
_REPR_MAX = 40


def short_repr(value: object) -> str:
    """repr(value), shortened to fit in a one-line message (huge ints, long strings)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= _REPR_MAX else text[:_REPR_MAX - 3] + "..."
