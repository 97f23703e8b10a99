"""Parameter declarations: key, unit, allowed range, default and meaning.

A :class:`Param` is the single source of truth for one dotted key of a scene.
Validation messages are built here so that every error has the same shape::

    rod.radius: must be a finite number in (0, 0.1] [m], got -0.001
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


def exact_number(x) -> str:
    """A number without rounding, in its shortest exact form: 2147483647, 0.5, 1e-09, 1300000 (Python's
    shortest round-trip text, without a trailing '.0')."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    text = repr(x)
    return text[:-2] if text.endswith(".0") else text


class ConfigError(ValueError):
    """Bad scene input. Raised before any work starts; the CLI exits with code 2."""


@dataclass(frozen=True, kw_only=True)
class Param:
    key: str
    default: Any
    unit: str
    doc: str
    type: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    nullable: bool = False

    @property
    def range_text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type is bool:
            return "true or false"
        if self.type is str:
            return "a string"
        lo = "-inf" if self.lo is None else exact_number(self.lo)
        hi = "inf" if self.hi is None else exact_number(self.hi)
        lb = "(" if (self.lo is None or self.lo_open) else "["
        rb = ")" if (self.hi is None or self.hi_open) else "]"
        kind = "an integer" if self.type is int else "a finite number"
        return f"{kind} in {lb}{lo}, {hi}{rb}"

    def fail(self, value: Any, why: str | None = None) -> ConfigError:
        extra = f" ({why})" if why else ""
        return ConfigError(f"{self.key}: must be {self.range_text} [{self.unit}], got {value!r}{extra}")

    def coerce(self, value: Any) -> Any:
        """Return the validated value, or raise ConfigError naming key, unit, range and value."""
        if value is None:
            if self.nullable:
                return None
            raise self.fail(value)
        if self.choices is not None:
            if value not in self.choices:
                raise self.fail(value)
            return value
        if self.type is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
                return value.lower() in ("true", "1", "yes")
            raise self.fail(value)
        if self.type is str:
            return str(value)
        # numbers (from TOML, or strings from --set)
        if isinstance(value, bool):
            raise self.fail(value)
        try:
            num = float(value) if self.type is float else value
            if self.type is int:
                fv = float(value)
                if not math.isfinite(fv) or fv != int(fv):
                    raise self.fail(value)
                num = int(fv)
        except (TypeError, ValueError):
            raise self.fail(value) from None
        if not math.isfinite(float(num)):
            raise self.fail(value)
        if self.lo is not None and (num < self.lo or (self.lo_open and num == self.lo)):
            raise self.fail(value)
        if self.hi is not None and (num > self.hi or (self.hi_open and num == self.hi)):
            raise self.fail(value)
        return num


def P(key, default, unit, doc, **kw) -> Param:
    """Shorthand used by the schema tables."""
    if "type" not in kw:
        if isinstance(default, bool):
            kw["type"] = bool
        elif isinstance(default, int) and not isinstance(default, bool):
            kw["type"] = int
        elif isinstance(default, str):
            kw["type"] = str
    return Param(key=key, default=default, unit=unit, doc=doc, **kw)


def check_table(table: Any, allowed, *, table_name: str, source: str, missing: str | None = None) -> dict:
    """A TOML table whose keys are all in ``allowed``: ConfigError "SOURCE: unknown key 'TABLE.KEY' (allowed: ...)"
    otherwise, or ``missing`` (the message) when it is not a table."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: {missing or f'[{table_name}] must be a table'}")
    for k in table:
        if k not in allowed:
            raise ConfigError(f"{source}: unknown key '{table_name}.{k}' (allowed: {', '.join(allowed)})")
    return table


def check_positive(name: str, value: Any, unit: str) -> float:
    """A finite number > 0, or ConfigError in the standard message shape (for non-scene arguments)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a finite number in (0, inf) [{unit}], got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ConfigError(f"{name}: must be a finite number in (0, inf) [{unit}], got {value!r}")
    return v
