"""Backend 'mujoco-cable': MuJoCo 3.x ``<composite type="cable">`` with the ``mujoco.elasticity.cable`` plugin.

Scenes: 'belt' and 'cantilever' (see :mod:`coilbench.mujoco.cable` for the model, the derived time step
and damping, and the limits). MuJoCo 4 removed composite cables: with MuJoCo 4 installed, ``available()``
says so and points to ``--backend mujoco``. The tests of this backend run in a second environment with
mujoco==3.17.0 (``.venv-cable``; ``python3 tools/quickstart.py test`` creates it).
"""
from __future__ import annotations

from pathlib import Path

from ._mujoco import edge, save, version_refusal

SCENE_KINDS = ("belt", "cantilever")


def available() -> str | None:
    return version_refusal(major4=False, install="pip install mujoco==3.17.0",
                           wrong="backend 'mujoco-cable' needs MuJoCo 3.x (composite cable + cable plugin, removed in "
                                 "4.0); the installed MuJoCo is {v}: use --backend mujoco, or the second environment "
                                 ".venv-cable (mujoco==3.17.0)")


_check, settings = edge("mujoco-cable")


def check(scene) -> None:
    """Refusals of backend 'mujoco-cable' before any work: the MuJoCo backends' (:func:`edge`) and the cable's own
    settings (:func:`coilbench.mujoco.cable.cable_settings`)."""
    from ..mujoco.cable import cable_settings
    cable_settings(settings(scene))


def model_xml(scene) -> str:
    from ..mujoco.cable import cable_model_xml
    return cable_model_xml(settings(scene))[0]


def save_model(scene, path) -> Path:
    """Write the generated MJCF of ``scene`` to ``path`` (the CLI's --save-model)."""
    return save(model_xml(scene), path)


def run(scene, out_dir, *, recorder=None, progress=None):
    from ..mujoco.cable import run_cable
    res = run_cable(settings(scene), recorder=recorder, progress=progress)
    from ..mujoco.build import keep_run_model
    keep_run_model(res, out_dir)
    return res
