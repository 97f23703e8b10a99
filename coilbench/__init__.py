"""coilbench: a testbed for thin elastic rods.

Scenes and the CLI (coilbench.scene, coilbench.cli), backends (coilbench.backends),
MuJoCo scene generation, line-scan trace extraction, pattern classification,
rerun recording, sweeps and figures. The reference solvers live in the separate
``solvers`` package, which never imports anything from here.
"""
import os as _os

# numba caching fails at import when the package folder is read-only; give it a writable place.
_os.environ.setdefault("NUMBA_CACHE_DIR", _os.path.join(_os.path.expanduser("~"), ".cache", "coilbench-numba"))

__version__ = "0.1.0"
