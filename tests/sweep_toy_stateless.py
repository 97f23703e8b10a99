"""The ``sweep-toy`` synthetic backend without an ``initial_state`` hook (tests the hysteresis fallback)."""
from __future__ import annotations

import sweep_toy as testing

NAME = "sweep-toy-stateless"
SYNTHETIC = True
DESCRIPTION = "synthetic backend without initial_state (not physics)"
SCENE_KINDS = testing.SCENE_KINDS


def available() -> str | None:
    return None


def run(scene, out_dir, *, recorder=None, progress=None):
    return testing.run(scene, out_dir, recorder=recorder, progress=progress)
