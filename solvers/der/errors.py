"""Errors of the DER solver (no dependency on coilbench)."""
from __future__ import annotations

import math


class DERParameterError(ValueError):
    """Bad input to solvers.der. The message names the parameter, its unit, the range and the value."""


def check_number(name: str, value, unit: str, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` or raise DERParameterError "name: must be a finite number in [lo, hi] [unit], got v"."""
    lo_txt = "-inf" if lo is None else f"{lo:g}"
    hi_txt = "inf" if hi is None else f"{hi:g}"
    lb = "(" if (lo is None or lo_open) else "["
    rb = ")" if (hi is None or hi_open) else "]"
    msg = f"{name}: must be a finite number in {lb}{lo_txt}, {hi_txt}{rb} [{unit}], got {value!r}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DERParameterError(msg) from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise DERParameterError(msg)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise DERParameterError(msg)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise DERParameterError(msg)
    return v
