"""The Python API: run a scene, cross-check backends, load scenes, list the backends.

    import coilbench
    scene = coilbench.load_scene("belt-meander", {"run.duration": 20.0})
    run = coilbench.run(scene, backend="der")          # or coilbench.run("belt-meander", set={...})
    run.status, run.metrics["pattern"], run.trace      # trace: (n, 2) [m] in the belt frame
    cc = coilbench.crosscheck("belt-meander", backends=["der", "mujoco"])
    cc.passed, cc.files["report_md"]

Every function raises :class:`coilbench.ConfigError` for bad input, before any work.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Mapping

from .schema import ConfigError

__all__ = ["run", "crosscheck", "load_scene", "list_backends", "ConfigError"]


def _scene(scene, set: Mapping[str, Any] | None):
    from .scene import Scene, load_scene
    if isinstance(scene, Scene):
        return scene.with_overrides(dict(set)) if set else scene
    if isinstance(scene, (str, Path)):
        return load_scene(str(scene), dict(set) if set else None)
    raise ConfigError(f"scene: must be a preset name, a .toml path or a coilbench Scene, got {type(scene).__name__}")


def _out(out, prefix: str) -> Path:
    if out is None:
        return Path(tempfile.mkdtemp(prefix=f"coilbench-{prefix}-"))
    return Path(out)


def load_scene(name_or_path: str, overrides: Mapping[str, Any] | None = None):
    """A validated, frozen scene from a preset name or a ``.toml`` path, with ``overrides`` (dotted key -> SI
    value, e.g. ``{"belt.speed": 0.015}``). ``.params`` holds every key; ``.derived()`` the dimensionless groups
    (L_gb [m], H_bar, epsilon, kappa_n_bar)."""
    from .scene import load_scene as _load
    return _load(name_or_path, dict(overrides) if overrides else None)


def run(scene, *, backend: str | None = None, set: Mapping[str, Any] | None = None, out=None, record=None,
        quiet: bool = True):
    """Run one scene on one backend and return the :class:`coilbench.runner.Run`.

    scene: a preset name, a ``.toml`` path or a Scene from :func:`load_scene`.
    backend: a name from :func:`list_backends` (default: the scene's own).
    set: overrides, dotted key -> SI value (``{"numerics.dl": 5e-3}``).
    out: output folder; None writes into a new temporary folder (``coilbench-run-*`` in the system's temporary
    directory), which is kept: its path is ``result.out_dir``.
    record: path of a rerun ``.rrd`` recording to write, or None.
    quiet: no progress output (the default in the API).

    The result has ``.status`` ("ok", "diverged" or "failed"), ``.message``, ``.metrics`` (dict),
    ``.positions`` (n_nodes, 3) [m], ``.twist`` (n_edges,) [rad], ``.trace`` (n, 2) [m] (belt scenes),
    ``.series`` (name -> array), ``.summary`` (the content of summary.json) and ``.out_dir``."""
    from .runner import run_scene
    sc = _scene(scene, set)
    return run_scene(sc, backend, _out(out, "run"), record=record, quiet=quiet)


def crosscheck(scene, *, backends, set: Mapping[str, Any] | None = None, out=None, quiet: bool = True):
    """Run ``scene`` on each of ``backends`` (a list of names, or "der,mujoco"; the first is the reference) and
    compare them. Returns a :class:`coilbench.compare.CrossCheck` with ``.comparisons`` (name, unit, values,
    rel_diff, tolerance, passed), ``.runs``, ``.passed`` and ``.files`` (``report_md``, ``report_json``,
    figures). out: the report folder; None writes into a new temporary folder (kept)."""
    from .compare import backend_list, crosscheck as _crosscheck
    sc = _scene(scene, set)
    names = backend_list(backends, sc.kind, "backends")
    return _crosscheck(sc, names, _out(out, "crosscheck"), quiet=quiet)


def list_backends() -> dict[str, dict]:
    """The backend registry: name -> {"scene_kinds": (...), "description": str, "available": None or why not}."""
    from .backends import BACKENDS, availability
    return {name: {"scene_kinds": kinds, "description": doc, "available": availability(name)}
            for name, (_, kinds, doc) in BACKENDS.items()}
