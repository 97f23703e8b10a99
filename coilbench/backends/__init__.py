"""Backend registry.

A backend is a module with::

    SCENE_KINDS: tuple[str, ...]                 # scene kinds it can run
    def available() -> str | None                # None if usable here, else why not
    def run(scene, out_dir, *, recorder=None, progress=None) -> coilbench.result.RunResult

Modules are imported lazily so that, e.g., the DER runs without MuJoCo installed.

Further backends (plugins) are registered through the environment variable ``COILBENCH_BACKENDS``:
``name=module[,name=module...]``, each module importable and defining ``SCENE_KINDS`` and ``run``, optionally
``DESCRIPTION``, ``available()`` and ``SYNTHETIC = True`` (made-up results: figures drawn from its runs say so).
"""
from __future__ import annotations

import importlib

from ..schema import ConfigError

# name -> (module, scene kinds, one-line description)
BACKENDS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "der": ("coilbench.backends.der", ("cantilever", "belt", "helix"),
            "discrete elastic rods reference solver (solvers.der)"),
    "mujoco": ("coilbench.backends.mujoco4", ("cantilever", "belt"),
               "MuJoCo 4.x 1D flexcomp rod with <elasticity>"),
    "mujoco-cable": ("coilbench.backends.mujoco_cable", ("belt", "cantilever"),
                     "MuJoCo 3.x composite cable with the mujoco.elasticity.cable plugin"),
    "whip": ("coilbench.backends.whip", ("whip",), "energy-conserving planar whip solver (solvers.whip)"),
    "perversion": ("coilbench.backends.perversion", ("perversion",),
                   "static Kirchhoff BVP / continuation solver (solvers.perversion)"),
}


def _plugins() -> None:
    import os
    spec = os.environ.get("COILBENCH_BACKENDS", "").strip()
    for item in filter(None, (s.strip() for s in spec.split(","))):
        name, sep, module = item.partition("=")
        if not sep or not name.strip() or not module.strip():
            raise ConfigError(f"COILBENCH_BACKENDS: each entry must be name=module, got {item!r}")
        if name.strip() in BACKENDS:
            continue
        try:
            mod = importlib.import_module(module.strip())
        except ImportError as exc:
            raise ConfigError(f"COILBENCH_BACKENDS: cannot import {module.strip()!r} for backend {name.strip()!r} "
                              f"({exc})") from None
        BACKENDS[name.strip()] = (module.strip(), tuple(mod.SCENE_KINDS), getattr(mod, "DESCRIPTION", module.strip()))


_plugins()


def is_synthetic(name: str) -> bool:
    """True for a registered backend whose results are made up (a test backend): ``SYNTHETIC = True``."""
    if name not in BACKENDS:
        return False
    try:
        return bool(getattr(importlib.import_module(BACKENDS[name][0]), "SYNTHETIC", False))
    except ImportError:
        return False


def check_backend(name: str, scene_kind: str, option: str = "--backend") -> None:
    """Raise ConfigError if backend ``name`` cannot run a scene of ``scene_kind``. option: where the name was given
    (``--backend``, or e.g. ``sweep.backend`` in a sweep spec), quoted in the message."""
    if name not in BACKENDS:
        import difflib
        near = difflib.get_close_matches(name, list(BACKENDS), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"{option}: unknown backend '{name}'{hint} (backends: {', '.join(BACKENDS)})")
    kinds = BACKENDS[name][1]
    if scene_kind not in kinds:
        can = [b for b, (_, k, _) in BACKENDS.items() if scene_kind in k]
        raise ConfigError(f"{option} {name} cannot run a scene of kind '{scene_kind}': it runs "
                          f"{', '.join(kinds)} scenes; backends for '{scene_kind}': {', '.join(can) or 'none'}")


def availability(name: str) -> str | None:
    """None if backend ``name`` can run here, else the reason (a missing package, a wrong MuJoCo version)."""
    try:
        mod = importlib.import_module(BACKENDS[name][0])
    except ModuleNotFoundError as exc:
        return str(exc)
    return mod.available() if hasattr(mod, "available") else None


def load_backend(name: str, scene_kind: str, option: str = "--backend"):
    check_backend(name, scene_kind, option)
    try:
        mod = importlib.import_module(BACKENDS[name][0])
    except ModuleNotFoundError as exc:
        raise ConfigError(f"{option} {name} is not available here: {exc}") from None
    why = mod.available() if hasattr(mod, "available") else None
    if why:
        raise ConfigError(f"{option} {name} is not available here: {why}")
    return mod
