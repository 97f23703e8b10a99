"""The one input check of the solvers (der, whip, perversion): a finite number inside an interval.

Each solver binds its own error class (and, for the perversion solver, an open lower bound by default) with
``functools.partial``; the message has the coilbench shape ``"name: must be RANGE [unit], got VALUE"``.
"""
from __future__ import annotations

import math
from typing import Any


def check_number(name: str, value: Any, unit: str, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, why: str | None = None,
                 error: type[Exception] = ValueError) -> float:
    """Return ``float(value)`` if it is a finite number (not a bool) in the interval from lo to hi (None: no
    bound; lo_open / hi_open exclude the bound), else raise ``error`` with the message
    ``"name: must be a finite number in [lo, hi] [unit], got value"`` (and `` (why)`` when given)."""
    lb = "(" if (lo is None or lo_open) else "["
    rb = ")" if (hi is None or hi_open) else "]"
    shown = value.item() if type(value).__module__ == "numpy" and hasattr(value, "item") else value
    extra = f" ({why})" if why else ""
    msg = (f"{name}: must be a finite number in {lb}{'-inf' if lo is None else f'{lo:g}'}, "
           f"{'inf' if hi is None else f'{hi:g}'}{rb} [{unit}], got {shown!r}{extra}")
    if isinstance(value, bool):
        raise error(msg)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(msg) from None
    if not math.isfinite(v):
        raise error(msg)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise error(msg)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise error(msg)
    return v
