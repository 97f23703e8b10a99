"""What the two MuJoCo backends share: their edge, where a scene is checked and resolved once into settings."""
from __future__ import annotations

from pathlib import Path


def version_refusal(*, major4: bool, install: str, wrong: str) -> str | None:
    """None if the installed MuJoCo's major version suits the backend (4.x when ``major4``, else 3.x); otherwise
    why not: ``install`` says how to install it, ``wrong`` (formatted with the installed version ``v``) what to use
    instead."""
    from ..mujoco import mujoco_version
    v = mujoco_version()
    if v is None:
        return f"MuJoCo is not installed ({install})"
    if (int(v.split(".")[0]) >= 4) != major4:
        return wrong.format(v=v)
    return None


def edge(backend: str):
    """``check(scene)`` (the refusals before any work, :func:`coilbench.mujoco.settings.check_scene`) and
    ``settings(scene)`` (the scene resolved once into a frozen :class:`coilbench.mujoco.settings.MujocoSettings`)
    of the MuJoCo backend named ``backend``."""
    def check(scene) -> None:
        from ..mujoco.settings import check_scene
        check_scene(scene, backend)

    def settings(scene):
        check(scene)
        from ..mujoco.settings import derive_settings
        return derive_settings(scene)

    check.__doc__ = f"Refusals of backend {backend!r} before any work."
    settings.__doc__ = f"The scene resolved once for backend {backend!r}."
    return check, settings


def save(xml_text: str, path) -> Path:
    """Write generated MJCF text to ``path`` (the CLI's --save-model), atomically."""
    from ..mujoco.build import write_model
    return write_model(xml_text, path)
