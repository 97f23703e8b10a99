"""Input errors of the whip solver.

Every message has the coilbench shape ``"name: must be RANGE [unit], got VALUE"`` so that the
coilbench front end can pass it through unchanged.
"""
from __future__ import annotations

import math
from typing import Any


class WhipInputError(ValueError):
    """Bad input to :mod:`solvers.whip`, raised before any work starts."""


def fail(name: str, must: str, unit: str, value: Any, why: str | None = None) -> WhipInputError:
    extra = f" ({why})" if why else ""
    if type(value).__module__ == "numpy" and hasattr(value, "item"):
        value = value.item()
    return WhipInputError(f"{name}: must be {must} [{unit}], got {value!r}{extra}")


def check_number(name: str, value: Any, unit: str, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False, why: str | None = None) -> float:
    """Return ``float(value)`` if it is finite and inside the interval, else raise WhipInputError."""
    lb = "(" if (lo is None or lo_open) else "["
    rb = ")" if (hi is None or hi_open) else "]"
    must = f"a finite number in {lb}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}{rb}"
    if isinstance(value, bool):
        raise fail(name, must, unit, value, why)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise fail(name, must, unit, value, why) from None
    if not math.isfinite(v):
        raise fail(name, must, unit, value, why)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise fail(name, must, unit, value, why)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise fail(name, must, unit, value, why)
    return v
