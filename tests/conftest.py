"""Collect each MuJoCo test file only in the environment whose MuJoCo major version it targets.

The main environment has MuJoCo 4.x (backend 'mujoco'); `.venv-cable` has MuJoCo 3.17 (backend
'mujoco-cable', tests marked 'cable'). Files for the other major are not collected at all, rather than
reported as skipped. tools/quickstart.py treats "no cable test collected" in `.venv-cable` as a failure.
"""
import importlib.metadata as _md
import os as _os
import sys as _sys

try:
    _MAJOR = int(_md.version("mujoco").split(".")[0])
except _md.PackageNotFoundError:  # pragma: no cover - mujoco is a required extra of the test setup
    _MAJOR = None

_MUJOCO4_ONLY = ["test_mujoco_belt.py", "test_mujoco_cantilever.py", "test_mujoco_perversion.py"]
_MUJOCO3_ONLY = ["test_mujoco_cable.py"]

collect_ignore = []
if _MAJOR is None or _MAJOR < 4:
    collect_ignore += _MUJOCO4_ONLY
if _MAJOR is None or _MAJOR >= 4:
    collect_ignore += _MUJOCO3_ONLY

# The recording tests need rerun-sdk, which only the main environment installs.
try:
    _md.version("rerun-sdk")
except _md.PackageNotFoundError:
    import glob as _glob
    collect_ignore += [_os.path.basename(f) for f in _glob.glob(_os.path.join(_os.path.dirname(__file__),
                                                                           "test_record_*.py"))]

# The synthetic sweep backends (sweep_toy.py, sweep_toy_stateless.py) live beside the tests. They are registered
# through the registry's plugin variable, which subprocesses (CLI runs, Dask workers) inherit together with this
# folder on PYTHONPATH.
_here = _os.path.dirname(_os.path.abspath(__file__))
_os.environ["PYTHONPATH"] = _os.pathsep.join(p for p in (_here, _os.environ.get("PYTHONPATH")) if p)
_os.environ.setdefault("COILBENCH_BACKENDS", "sweep-toy=sweep_toy,sweep-toy-stateless=sweep_toy_stateless")
if _here not in _sys.path:
    _sys.path.insert(0, _here)
