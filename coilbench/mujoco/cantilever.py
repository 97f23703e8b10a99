"""The cantilever scene in MuJoCo 4.x: a rod clamped along +x sagging under its own weight.

The static sag is reached by dynamic relaxation: Rayleigh bending damping beta = 2 / omega_1 (critical
damping of the first bending mode, the slowest one) plus the scene's ``run.damping`` as slide-joint
damping c * m_vertex. The run stops when the tip speed has stayed below ``STILL_SPEED`` for one period,
or at ``run.duration``.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .build import CANTILEVER_HEIGHT, cantilever_model_xml
from .rod import RodIndex
from .settings import MujocoSettings

STILL_SPEED = 1e-7   # [m/s] tip speed below which the rod counts as at rest


def build(s: MujocoSettings):
    import mujoco
    xml, layout = cantilever_model_xml(s)
    m = mujoco.MjSpec.from_string(xml).compile()
    if s.load == "tip-force":
        m.opt.gravity[:] = 0.0
    omega1 = 2.0 * math.pi / s.physical_time
    # Rayleigh bending damping of the flex (time units): critical for the first mode
    m.flex_damping[:] = 2.0 / omega1
    idx = RodIndex(m)
    mv = s.density * math.pi * s.radius ** 2 * layout.dl
    for i in range(idx.n_nodes):
        if idx.vert_dadr[i, 0] >= 0:
            m.dof_damping[idx.vert_dadr[i]] = s.damping * mv
    return m, idx, layout, xml


def run_cantilever(s: MujocoSettings, *, recorder=None, progress=None):
    """Relax to the static sag. Returns a dict with positions, twist, tip metrics, timings and the MJCF text."""
    import mujoco
    m, idx, layout, xml = build(s)
    d = mujoco.MjData(m)
    if s.load == "tip-force":
        d.xfrc_applied[idx.body[-1], 2] = -s.tip_force   # downward for a positive force
    mujoco.mj_forward(m, d)
    n_max = int(math.ceil(s.duration / s.timestep))
    still_needed = max(1, int(math.ceil(s.physical_time / s.timestep)))
    still = 0
    wall = 0.0
    prev_tip = idx.positions(d)[-1].copy()
    step = 0
    series_t, series_tip = [], []
    for step in range(1, n_max + 1):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        x = idx.positions(d)
        if not np.all(np.isfinite(x)):
            break
        tip = x[-1]
        speed = float(np.linalg.norm(tip - prev_tip)) / s.timestep
        prev_tip = tip.copy()
        still = still + 1 if speed < STILL_SPEED else 0
        if step % max(1, s.record_stride) == 0:
            series_t.append(d.time)
            series_tip.append(CANTILEVER_HEIGHT - tip[2])
        if recorder is not None and recorder.wants(step):
            recorder.rod(step, d.time, x)
            recorder.points(step, d.time, "tip", tip[None, :])
        if progress is not None and step % 200 == 0:
            progress(step / n_max, f"t={d.time:.3f}s tip sag {CANTILEVER_HEIGHT - tip[2]:.4g} m")
        if still >= still_needed:
            break
    x = idx.positions(d)
    le = np.linalg.norm(np.diff(x, axis=0), axis=1)
    return {
        "positions": x, "twist": idx.twist(d), "steps": step, "t": float(d.time), "wall_step_s": wall,
        "settled": still >= still_needed, "finite": bool(np.all(np.isfinite(x))),
        "tip_deflection_m": float(CANTILEVER_HEIGHT - x[-1, 2]), "tip_x_m": float(x[-1, 0]),
        "max_strain": float(np.max(np.abs(le / layout.dl - 1.0))), "n_nodes": idx.n_nodes, "xml": xml,
        "series": {"t": np.array(series_t), "tip_deflection": np.array(series_tip)},
    }
