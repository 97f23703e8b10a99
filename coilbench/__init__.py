"""coilbench: a testbed for thin elastic rods.

The Python API (:mod:`coilbench.api`): ``run``, ``crosscheck``, ``load_scene``, ``list_backends``. A run goes
scene -> backend settings -> backend -> RunResult -> analysis -> outputs (:mod:`coilbench.runner`). Also:
MuJoCo scene generation, line-scan trace extraction, pattern classification, rerun recording, sweeps, figures
and the CLI. The reference solvers live in the separate ``solvers`` package, which never imports from here.
"""
import os as _os

# numba caching fails at import when the package folder is read-only; give it a writable place.
_os.environ.setdefault("NUMBA_CACHE_DIR", _os.path.join(_os.path.expanduser("~"), ".cache", "coilbench-numba"))

__version__ = "0.1.0"


def __getattr__(name):  # the API is imported on first use, so that ``import coilbench`` stays light
    if name in ("run", "crosscheck", "load_scene", "list_backends", "ConfigError"):
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'coilbench' has no attribute {name!r}")


__all__ = ["run", "crosscheck", "load_scene", "list_backends", "ConfigError", "__version__"]
