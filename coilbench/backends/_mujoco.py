"""What the two MuJoCo backends share: their edge, where a scene is checked and resolved once into settings."""
from __future__ import annotations

from pathlib import Path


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
