"""The ``sweep-toy`` synthetic backend without an ``initial_state`` hook (tests the hysteresis fallback)."""
from __future__ import annotations

from . import testing

NAME = "sweep-toy-stateless"
SCENE_KINDS = testing.SCENE_KINDS


def register() -> None:
    from ..backends import BACKENDS
    BACKENDS.setdefault(NAME, (__name__, SCENE_KINDS, "synthetic backend without initial_state (not physics)"))


def available() -> str | None:
    return None


def run(scene, out_dir, *, recorder=None, progress=None):
    return testing.run(scene, out_dir, recorder=recorder, progress=progress)
