"""Input errors of the whip solver.

Every message has the coilbench shape ``"name: must be RANGE [unit], got VALUE"`` so that the
coilbench front end can pass it through unchanged.
"""
from __future__ import annotations

from functools import partial
from typing import Any

from .._checks import check_number as _check_number


class WhipInputError(ValueError):
    """Bad input to :mod:`solvers.whip`, raised before any work starts."""


def fail(name: str, must: str, unit: str, value: Any, why: str | None = None) -> WhipInputError:
    extra = f" ({why})" if why else ""
    if type(value).__module__ == "numpy" and hasattr(value, "item"):
        value = value.item()
    return WhipInputError(f"{name}: must be {must} [{unit}], got {value!r}{extra}")


check_number = partial(_check_number, error=WhipInputError)
