"""Backend 'mujoco': MuJoCo 4.x, the rod as a 1D ``flexcomp`` with ``<elasticity>`` (discrete elastic rods).

Scenes: 'belt' (injector + surface-velocity belt, see :mod:`coilbench.mujoco.belt`) and 'cantilever'
(:mod:`coilbench.mujoco.cantilever`). Settings are derived from the scene (``[mujoco]`` section,
:mod:`coilbench.schema.mujoco`). ``save_model(scene, path)`` writes the generated MJCF.
"""
from __future__ import annotations

from pathlib import Path

SCENE_KINDS = ("belt", "cantilever")


def available() -> str | None:
    from ..mujoco import mujoco_version
    v = mujoco_version()
    if v is None:
        return "MuJoCo is not installed (pip install 'coilbench[mujoco]')"
    if int(v.split(".")[0]) < 4:
        return (f"backend 'mujoco' needs MuJoCo 4.x (1D flexcomp rods); the installed MuJoCo is {v}: use "
                "--backend mujoco-cable with MuJoCo 3.x")
    return None


def _check_kind(scene) -> None:
    from ..schema import ConfigError
    if scene.kind not in SCENE_KINDS:
        raise ConfigError(f"--backend mujoco: scene kind '{scene.kind}' is not modelled yet (it runs "
                          f"{', '.join(SCENE_KINDS)} scenes)")


def model_xml(scene) -> str:
    """The generated MJCF text of ``scene``."""
    _check_kind(scene)
    from ..mujoco.build import model_xml as _mx
    return _mx(scene)[0]


def save_model(scene, path) -> Path:
    """Write the generated MJCF of ``scene`` to ``path`` (the CLI's --save-model)."""
    from ..mujoco.build import write_model
    return write_model(model_xml(scene), path)


def run(scene, out_dir, *, recorder=None, progress=None):
    _check_kind(scene)
    from ..schema.core import refuse_der_only
    refuse_der_only(scene, "mujoco")
    from ..mujoco import run as r
    if scene.kind == "belt":
        res = r.run_belt(scene, recorder=recorder, progress=progress)
    else:
        res = r.run_cantilever_result(scene, recorder=recorder, progress=progress)
    if out_dir is not None:
        p = save_model(scene, Path(out_dir) / "model.xml")
        res.files["model"] = str(p)
    return res
