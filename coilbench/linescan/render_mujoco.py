"""Top-view frames of a rod pattern with the MuJoCo renderer, headless (``MUJOCO_GL=egl``).

A self-contained MJCF: a grey plane (the belt) and the deposited centreline as a chain of dark capsules
of the rod's radius lying on it. The belt's motion is imitated by moving a free camera, looking
straight down, along -x by ``belt_speed / fps`` per frame (equivalent for a pattern stuck to a belt
moving along +x: the image shows it moving to the right, belt_direction = +1 for the extractor).
Fast settings: shadows, reflections and skybox off, no shadow map, no multisampling, coarse capsule
tessellation, capsules 5 mm long, and a narrow viewport (the line-scan keeps one column anyway).

The central image column of a top-down perspective camera maps the plane linearly:
``px_per_m = (height / 2) / (distance * tan(fovy / 2))``, which :func:`camera_px_per_m` returns.
"""
from __future__ import annotations

import math
import os
from typing import Iterator

import numpy as np

from coilbench.schema import ConfigError

__all__ = ["pattern_mjcf", "camera_px_per_m", "mujoco_frames", "FAST_FLAGS"]

FAST_FLAGS = ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX")


def pattern_mjcf(trace_xy: np.ndarray, *, rod_radius: float, segment: float = 0.005,
                 max_segments: int = 2000) -> str:
    """MJCF text of a plane with the trace (n, 2) [m] as capsules of radius rod_radius [m] on it.

    segment: capsule length [m] (the chord error on a loop of radius R is segment^2 / (8 R)).
    """
    tr = np.asarray(trace_xy, float)
    if tr.ndim != 2 or tr.shape[1] != 2 or len(tr) < 2:
        raise ConfigError(f"trace_xy: must be an (n, 2) array with n >= 2 [m], got shape {tr.shape}")
    if not (rod_radius > 0):
        raise ConfigError(f"rod_radius: must be a finite number in (0, inf) [m], got {rod_radius!r}")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))])
    n = int(min(max_segments, max(2, math.ceil(s[-1] / segment))))
    si = np.linspace(0, s[-1], n + 1)
    p = np.column_stack([np.interp(si, s, tr[:, 0]), np.interp(si, s, tr[:, 1])])
    z = rod_radius
    caps = "\n".join(
        f'    <geom type="capsule" size="{rod_radius:.6g}" fromto="{a[0]:.6g} {a[1]:.6g} {z:.6g} {b[0]:.6g} {b[1]:.6g} {z:.6g}" '
        f'rgba="0.08 0.08 0.08 1" contype="0" conaffinity="0"/>' for a, b in zip(p[:-1], p[1:]))
    span = float(np.ptp(p[:, 0])) + 1.0
    return f"""<mujoco model="pattern-on-belt">
  <!-- units: m; the belt is the plane z = 0, the rod lies on it -->
  <visual><quality shadowsize="0" offsamples="0" numslices="8" numstacks="2"/><global offwidth="640" offheight="480"/><headlight ambient="0.6 0.6 0.6"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" castshadow="false"/>
    <geom type="plane" size="{span:.6g} {span:.6g} 0.01" rgba="0.78 0.78 0.76 1" contype="0" conaffinity="0"/>
{caps}
  </worldbody>
</mujoco>
"""


def camera_px_per_m(*, height: int, distance: float, fovy_deg: float = 45.0) -> float:
    """Scale [px/m] of the plane z = 0 seen straight down from ``distance`` [m] with vertical fovy."""
    return (height / 2.0) / (distance * math.tan(math.radians(fovy_deg) / 2.0))


def mujoco_frames(xml: str, *, x_start: float, x_end: float, belt_speed: float, fps: float,
                  distance: float = 0.25, width: int = 16, height: int = 240) -> Iterator[np.ndarray]:
    """Frames (height, width, 3) uint8 from a top-down camera moving from x_end down to x_start [m].

    The image's central column sees x = x_end - k * belt_speed / fps at frame k, i.e. the pattern
    passing a fixed camera above a belt moving along +x (the material with the largest x first).
    Image right is +x and image up is +y.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    if not (belt_speed > 0):
        raise ConfigError(f"belt_speed: must be a finite number in (0, inf) [m/s], got {belt_speed!r}")
    if not (fps > 0):
        raise ConfigError(f"fps: must be a finite number in (0, inf) [1/s], got {fps!r}")
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fovy = float(model.vis.global_.fovy)
    r = mujoco.Renderer(model, height=height, width=width)
    try:
        for name in FAST_FLAGS:
            r.scene.flags[getattr(mujoco.mjtRndFlag, name)] = 0
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance = distance
        cam.elevation = -90.0
        cam.azimuth = 90.0     # image right = +x, image up = +y
        n = int(math.floor((x_end - x_start) / (belt_speed / fps))) + 1
        for k in range(n):
            cam.lookat[:] = [x_end - k * belt_speed / fps, 0.0, 0.0]
            r.update_scene(data, camera=cam)
            yield r.render().copy()
    finally:
        r.close()
    _ = fovy
