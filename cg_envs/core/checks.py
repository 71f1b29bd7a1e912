"""The value checks every config and API of the package uses: one definition each, one message format.

Each raises ``ValueError`` naming the value and what is allowed, so that a bad input fails at the door with a
sentence a user can act on (``cg-agent`` prints it as its one-line error).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def check_int(name: str, value: Any, low: int = 1) -> int:
    """``value`` as a Python int, or ``ValueError`` unless it is an integer (not a bool) >= ``low``.

    Args:
        name: the value's (dotted) name, for the message.
        value: the value; Python and numpy integers are accepted.
        low: the smallest allowed value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_real(name: str, value: Any, low: float, high: float | None = None, *, low_open: bool = False,
               optional: bool = False) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite real number in the range (``None`` allowed if ``optional``).

    Args:
        name: the value's (dotted) name, for the message.
        value: the value to check (Python or numpy numbers; not bool).
        low: lower bound (inclusive, or exclusive with ``low_open``).
        high: inclusive upper bound, or None for none.
        low_open: exclude ``low`` itself.
        optional: ``None`` is a valid value (a disabled option).
    """
    if optional and value is None:
        return
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and (value > low if low_open else value >= low) and (high is None or value <= high)
    if not ok:
        bound = f"> {low}" if low_open else f">= {low}"
        if high is not None:
            bound = f"in {'(' if low_open else '['}{low}, {high}]"
        extra = ' or "none"' if optional else ""
        raise ValueError(f"{name} must be a finite number {bound}{extra}, got {value!r}")


def check_seed(seed: object) -> None:
    """Raise ``ValueError`` unless ``seed`` is None or an integer >= 0 (the seeds every core accepts)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
