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
from .settings import derive_settings, physical_time

STILL_SPEED = 1e-7   # [m/s] tip speed below which the rod counts as at rest


def check_load(scene, backend: str = "mujoco") -> None:
    """The MuJoCo cantilevers model cantilever.load = 'gravity' and 'tip-force' (no end moment)."""
    from ..schema import ConfigError
    p = scene.params
    if p.get("cantilever.load", "gravity") == "end-moment":
        raise ConfigError(f"cantilever.load: must be 'gravity' or 'tip-force' [-] for --backend {backend} "
                          "(an end moment is not modelled there), got 'end-moment'")
    if p.get("cantilever.load") == "tip-force" and p["cantilever.tip_force"] == 0:
        raise ConfigError("cantilever.tip_force: must be nonzero for cantilever.load = 'tip-force' [N], got 0.0")


def cantilever_closed_form(scene) -> float:
    """Small-deflection tip sag [m]: q L^4 / (8 EI) under its own weight, P L^3 / (3 EI) under a tip force P
    (gravity off, as in the DER backend)."""
    p = scene.params
    r, E, rho, L = p["rod.radius"], p["rod.young"], p["rod.density"], p["rod.length"]
    EI = E * math.pi * r ** 4 / 4.0
    if p.get("cantilever.load", "gravity") == "tip-force":
        return p["cantilever.tip_force"] * L ** 3 / (3.0 * EI)
    q = rho * math.pi * r ** 2 * (p.get("run.gravity", 9.81) or 0.0)
    return q * L ** 4 / (8.0 * EI)


def build(scene, settings=None):
    import mujoco
    check_load(scene)
    s = settings or derive_settings(scene)
    xml, layout = cantilever_model_xml(scene, s)
    spec = mujoco.MjSpec.from_string(xml)
    m = spec.compile()
    if scene.params.get("cantilever.load") == "tip-force":
        m.opt.gravity[:] = 0.0
    period = physical_time(scene)
    omega1 = 2.0 * math.pi / period
    # Rayleigh bending damping of the flex (time units): critical for the first mode
    m.flex_damping[:] = 2.0 / omega1
    idx = RodIndex(m)
    mv = scene["rod.density"] * math.pi * scene["rod.radius"] ** 2 * layout.dl
    for i in range(idx.n_nodes):
        if idx.vert_dadr[i, 0] >= 0:
            m.dof_damping[idx.vert_dadr[i]] = scene["run.damping"] * mv
    return m, idx, layout, s, xml


def run_cantilever(scene, *, recorder=None, progress=None):
    """Relax to the static sag. Returns a dict with positions, twist, tip metrics, timings."""
    import mujoco
    m, idx, layout, s, xml = build(scene)
    d = mujoco.MjData(m)
    if scene.params.get("cantilever.load") == "tip-force":
        d.xfrc_applied[idx.body[-1], 2] = -scene["cantilever.tip_force"]   # downward for a positive force
    mujoco.mj_forward(m, d)
    period = physical_time(scene)
    n_max = int(math.ceil(scene["run.duration"] / s.timestep))
    still_needed = max(1, int(math.ceil(period / s.timestep)))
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
        "closed_form_small_deflection_m": cantilever_closed_form(scene),
        "max_strain": float(np.max(np.abs(le / layout.dl - 1.0))), "n_nodes": idx.n_nodes, "xml": xml,
        "series": {"t": np.array(series_t), "tip_deflection": np.array(series_tip)}, "settings": s,
    }
