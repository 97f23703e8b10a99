"""Scene schema: every canonical dotted key, with unit, range and default.

Sections are grouped per scene kind. A scene of kind K may use exactly the keys
of the sections in ``KIND_SECTIONS[K]``.
"""
from __future__ import annotations

import difflib

from .base import ConfigError, Param, P, exact_number  # noqa: F401
from . import core

_TABLES: dict[str, list[Param]] = {
    "rod": core.ROD, "deploy": core.DEPLOY, "belt": core.BELT, "run": core.RUN,
    "numerics": core.NUMERICS, "cantilever": core.CANTILEVER,
}

# Optional sections contributed by other modules (whip, perversion, mujoco).
for _mod in ("whip", "perversion", "mujoco", "helix"):
    try:
        _m = __import__(f"{__name__}.{_mod}", fromlist=["PARAMS"])
    except ImportError:
        continue
    for _sec, _params in _m.SECTIONS.items():
        _TABLES[_sec] = list(_params)

KIND_SECTIONS: dict[str, tuple[str, ...]] = {
    "cantilever": ("rod", "run", "numerics", "cantilever", "mujoco"),
    "belt": ("rod", "deploy", "belt", "run", "numerics", "mujoco"),
    "whip": ("whip", "run"),
    "perversion": ("perversion", "rod", "run", "numerics", "mujoco"),
    "helix": ("helix",),
}

PARAMS: dict[str, Param] = {p.key: p for tab in _TABLES.values() for p in tab}


def keys_for_kind(kind: str) -> dict[str, Param]:
    secs = KIND_SECTIONS[kind]
    return {k: p for k, p in PARAMS.items() if k.split(".", 1)[0] in secs}


def unknown_key_error(key: str, kind: str) -> ConfigError:
    valid = keys_for_kind(kind)
    near = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.5)
    hint = f"; did you mean '{near[0]}'?" if near else ""
    if key in PARAMS:
        return ConfigError(f"unknown key '{key}' for a scene of kind '{kind}' (it belongs to another scene kind"
                           f"{hint if near else ''}); valid sections: {', '.join(KIND_SECTIONS[kind])}")
    return ConfigError(f"unknown key '{key}' for a scene of kind '{kind}'{hint}")


def value_text(v) -> str:
    """A parameter value as the listings print it (TOML spelling; None: unset)."""
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return repr(v)
    return exact_number(v)


def describe_keys(kind: str, width: int = 100) -> list[str]:
    """Every key of a scene kind, one entry each: key, unit, allowed range, default, then its meaning."""
    import textwrap
    if kind not in KIND_SECTIONS:
        near = difflib.get_close_matches(str(kind), list(KIND_SECTIONS), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"--keys: must be a scene kind ({', '.join(KIND_SECTIONS)}), got {kind!r}{hint}")
    lines = []
    for key, p in keys_for_kind(kind).items():
        rng = p.range_text + (" or unset" if p.nullable else "")
        lines.append(f"{key}  [{p.unit}]  {rng}; default {value_text(p.default)}")
        lines += textwrap.wrap(p.doc, width=width, initial_indent="    ", subsequent_indent="    ")
    return lines
