"""Errors of the DER solver (no dependency on coilbench)."""
from __future__ import annotations

from functools import partial

from .._checks import check_number as _check_number


class DERParameterError(ValueError):
    """Bad input to solvers.der. The message names the parameter, its unit, the range and the value."""


check_number = partial(_check_number, error=DERParameterError)
"""check_number(name, value, unit, lo=None, hi=None, *, lo_open=False, hi_open=False): float(value), or
DERParameterError "name: must be a finite number in [lo, hi] [unit], got v"."""
