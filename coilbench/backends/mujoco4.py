"""Backend 'mujoco': MuJoCo 4.x, the rod as a 1D ``flexcomp`` with ``<elasticity>`` (discrete elastic rods).

Scenes: 'belt' (injector + surface-velocity belt, see :mod:`coilbench.mujoco.belt`) and 'cantilever'
(:mod:`coilbench.mujoco.cantilever`). :func:`settings` resolves the scene once into a frozen
:class:`coilbench.mujoco.settings.MujocoSettings` (``[mujoco]`` section, :mod:`coilbench.schema.mujoco`), which is
all the modules below read. ``save_model(scene, path)`` writes the generated MJCF; a run writes the model it ran
as ``model.xml``.
"""
from __future__ import annotations

from pathlib import Path

from ._mujoco import edge, save, version_refusal

SCENE_KINDS = ("belt", "cantilever")


def available() -> str | None:
    return version_refusal(major4=True, install="pip install 'coilbench[mujoco]'",
                           wrong="backend 'mujoco' needs MuJoCo 4.x (1D flexcomp rods); the installed MuJoCo is {v}: "
                                 "use --backend mujoco-cable with MuJoCo 3.x")


check, settings = edge("mujoco")


def model_xml(scene) -> str:
    """The generated MJCF text of ``scene``."""
    from ..mujoco.build import model_xml as _mx
    return _mx(settings(scene))[0]


def save_model(scene, path) -> Path:
    """Write the generated MJCF of ``scene`` to ``path`` (the CLI's --save-model)."""
    return save(model_xml(scene), path)


def run(scene, out_dir, *, recorder=None, progress=None):
    from ..mujoco import run as r
    s = settings(scene)
    if s.kind == "belt":
        res = r.run_belt(s, recorder=recorder, progress=progress)
    else:
        res = r.run_cantilever_result(s, recorder=recorder, progress=progress)
    from ..mujoco.build import keep_run_model
    keep_run_model(res, out_dir)
    return res
