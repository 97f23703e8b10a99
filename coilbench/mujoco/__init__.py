"""MuJoCo scene generation, running and state readout for coilbench.

- :mod:`.settings`: the backends' edge: a scene resolved once (``Scene.for_mujoco()``, the ``[mujoco]`` section's
  derived settings) into a frozen :class:`~.settings.MujocoSettings`, which is all the modules below read.
- :mod:`.build`: MJCF generation by templating ``models/*.xml`` (MuJoCo 4.x 1D flexcomp rods).
- :mod:`.rod`: vertex / twist-joint addresses and readout of a flexcomp rod.
- :mod:`.belt`, :mod:`.cantilever`: the scenes; :mod:`.run`: RunResult packaging.
- :mod:`.cable`: MuJoCo 3.x composite cable models (backend 'mujoco-cable').
Nothing here imports mujoco at module level; call :func:`mujoco_version` to check.
"""
from __future__ import annotations


def mujoco_version() -> str | None:
    """The installed MuJoCo version, or None when MuJoCo is not importable."""
    try:
        import mujoco
    except ImportError:
        return None
    return mujoco.__version__


def major_version() -> int | None:
    v = mujoco_version()
    return int(v.split(".")[0]) if v else None
