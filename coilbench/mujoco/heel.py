"""The belt scene's heel as a static problem in MuJoCo 4.x, for convergence studies.

A rod clamped at the nozzle (0, 0, H) with its tangent straight down rests on the belt plane (not moving), its
lower part lying along +x: the belt scene's suspended rod without the feeding, the moving belt and the start-up.
With a frictionless plane (condim 1) the static state is unique and is the boundary-value problem
:func:`solvers.closed_forms.heel_on_floor`; with friction it depends on the path to it. The model is the belt
generator's (:mod:`coilbench.mujoco.build`: rod, edge constraints, contact solref/solimp from the resolved
settings, on the rod and the belt), with the first edge pinned (``<pin id="0 1"/>``: vertex 0 at H + dl, vertex 1 at H).

It starts from the heel's guess (straight down, a quarter circle of radius 2 L_gb meeting the plane, then
straight along +x at z = r0) and relaxes dynamically with a viscous force -c m v on every vertex.

Observables (lengths in m): ``rho`` the horizontal distance from the nozzle axis at which the centreline, walked
down from the nozzle, first crosses the heights z = f L_gb (:func:`coilbench.compare.crossing_distance`, as in
tools/belt_matched_accuracy.py), ``penetration`` r0 minus the median height of the lying vertices.
"""
from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET

import numpy as np

from .build import CONTACT_SOLIMP, RodLayout, _belt_template, _fmt, _rod_common, _tostring, contact_solref
from .rod import RodIndex
from .settings import MujocoSettings

GUESS_RADIUS_LGB = 2.0      # quarter circle of the start pose [L_gb]


def heel_guess(s_arc: np.ndarray, *, height: float, radius: float, lgb: float) -> np.ndarray:
    """Points (k, 3) [m] of the start pose at arclength ``s_arc`` [m] from the nozzle (0, 0, height) down:
    vertical, a quarter circle of radius 2 L_gb, then straight along +x at z = radius."""
    s = np.asarray(s_arc, dtype=float)
    ra = GUESS_RADIUS_LGB * lgb
    s1 = height - radius - ra
    out = np.zeros((s.size, 3))
    a = s < s1
    out[a, 2] = height - s[a]
    b = (s >= s1) & (s < s1 + 0.5 * math.pi * ra)
    phi = (s[b] - s1) / ra
    out[b, 0] = ra * (1 - np.cos(phi))
    out[b, 2] = radius + ra * (1 - np.sin(phi))
    c = ~(a | b)
    out[c, 0] = ra + (s[c] - s1 - 0.5 * math.pi * ra)
    out[c, 2] = radius
    return out


def floor_heel_xml(s: MujocoSettings, *, lying: float, condim: int = 1, solimp: str = CONTACT_SOLIMP,
                   margin: float = 0.0, belt_defaults: bool = False) -> tuple[str, RodLayout]:
    """MJCF text and layout of the static heel: ``s`` a resolved belt scene (its H, rod, dl, time step, edge and
    contact settings), ``lying`` [m] the rod beyond the nozzle height's worth (total free length H + lying).
    condim 1: frictionless; otherwise the belt's friction. solimp: the contact's (both geoms); margin [m]: the rod's.

    belt_defaults: leave the belt geom's solref and solimp at MuJoCo's defaults (0.02 1; 0.9 0.95 0.001), as the
    generator did before it gave the belt the rod contact's: MuJoCo then averages the two geoms' (option solmix
    'average'), the contact's time constant is (contact_timeconst + 0.02) / 2 and its impedance about 0.945, and a
    lying rod sinks 0.09 mm at dt = 2.9 ms (26 times g tc^2 (1 - d) / d = 3.3 micron of the settings alone),
    0.06 mm however small the time step. For comparison only."""
    dl, H = s.dl, s.height
    n_free = int(math.ceil((H + lying) / dl))
    rest = np.zeros((n_free + 2, 3))
    rest[:, 2] = H + dl - dl * np.arange(n_free + 2)
    start = rest.copy()
    start[1:] = heel_guess(dl * np.arange(n_free + 1), height=H, radius=s.radius, lgb=s.lgb)
    layout = RodLayout(rest_points=rest, start_points=start, dl=dl, i_nozzle=1)
    root, wb, belt, fric = _belt_template(s)
    belt.set("surfacevel", "0 0 0 0 0 0")
    for tag, name in (("body", "feeder"), ("site", "nozzle")):
        el = wb.find(f"{tag}[@name='{name}']")
        if el is not None:
            wb.remove(el)
    fc = wb.find("flexcomp")
    _rod_common(fc, s, layout)
    c = fc.find("contact")
    c.set("condim", str(condim))
    c.set("friction", fric)
    c.set("solref", contact_solref(s))
    c.set("solimp", solimp)
    c.set("margin", _fmt(margin))
    if belt_defaults:
        belt.attrib.pop("solref")
        belt.attrib.pop("solimp")
    else:
        belt.set("solimp", solimp)
    if condim == 1:
        belt.set("condim", "1")
    ET.SubElement(fc, "pin", id="0 1")
    return _tostring(root), layout


def relax_floor_heel(s: MujocoSettings, *, lying: float, t_relax: float, damping: float, condim: int = 1,
                     solimp: str = CONTACT_SOLIMP, margin: float = 0.0, integrator: str = "discrete",
                     belt_defaults: bool = False) -> dict:
    """Relax the static heel for ``t_relax`` [s] at the viscous rate ``damping`` [1/s] with ``integrator``
    ('discrete', 'Euler' or 'RK4'; the other keywords: :func:`floor_heel_xml`); returns positions (n, 3) [m], the observables, the largest speed left
    [m/s], the largest edge strain, steps and CPU [s]; finite False (and no observables) if MuJoCo reported a
    bad state (it resets the simulation then)."""
    import mujoco
    from ..compare import HEEL_HEIGHTS, crossing_distance
    xml, layout = floor_heel_xml(s, lying=lying, condim=condim, solimp=solimp, margin=margin,
                                 belt_defaults=belt_defaults)
    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.integrator = {"discrete": mujoco.mjtIntegrator.mjINT_DISCRETE, "Euler": mujoco.mjtIntegrator.mjINT_EULER,
                        "RK4": mujoco.mjtIntegrator.mjINT_RK4}[integrator]
    idx = RodIndex(m)
    ok = idx.vert_dadr[:, 0] >= 0
    m.dof_damping[idx.vert_dadr[ok].ravel()] = damping * np.repeat(m.body_mass[idx.body[ok]], 3)
    d = mujoco.MjData(m)
    idx.set_start_pose(d, layout.start_points)
    mujoco.mj_forward(m, d)
    steps = int(math.ceil(t_relax / s.timestep))
    c0 = time.process_time()
    mujoco.mj_step(m, d, steps)
    cpu = time.process_time() - c0
    x = idx.positions(d)
    # MuJoCo resets the state after a bad acceleration: count its warnings, not only non-finite positions
    finite = bool(np.all(np.isfinite(x))) and not any(int(d.warning[w].number) for w in (
        mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS))
    out = {"finite": finite, "steps": steps, "cpu_s": cpu, "n_nodes": idx.n_nodes, "timestep_s": s.timestep,
           "positions": x}
    if not finite:
        return out
    heel = x[1:]
    lying_v = heel[:, 2] < s.radius * 1.25
    out["penetration_m"] = float(s.radius - np.median(heel[lying_v, 2])) if lying_v.any() else None
    out.update({k: crossing_distance(heel, f * s.lgb) for k, f in HEEL_HEIGHTS.items()})
    out["speed_max_m_s"] = float(np.max(np.abs(d.qvel[idx.vert_dadr[ok].ravel()])))
    le = np.linalg.norm(np.diff(x, axis=0), axis=1)
    out["max_strain"] = float(np.max(np.abs(le / layout.dl - 1.0)))
    return out


def floor_reference(s: MujocoSettings, z_rest: float | None = None) -> dict:
    """The frictionless heel's BVP at the settings' H and rod (:func:`solvers.closed_forms.heel_on_floor`), with
    the observables of :func:`relax_floor_heel` from its centreline."""
    from solvers.closed_forms import heel_on_floor
    from ..compare import HEEL_HEIGHTS, crossing_distance
    ref = heel_on_floor(height=s.height, radius=s.radius, young=s.young, density=s.density,
                        g=s.gravity, z_rest=z_rest)
    y = ref["shape"](np.linspace(0.0, 1.0, 20001))
    line = np.stack([y[2], np.zeros_like(y[2]), y[3]], axis=1)
    return {"s_star_m": ref["s_star"], "touchdown_x_m": ref["touchdown_x"],
            **{k: crossing_distance(line, f * s.lgb) for k, f in HEEL_HEIGHTS.items()}}


# ------------------------------------------------------------------------------------------------- the belt heel
def flow_lag(sim) -> float:
    """Time [s] by which the belt run ``sim`` (:class:`coilbench.mujoco.belt.BeltSim`) lags a run that starts with
    the free rod reaching the belt (the DER's start, node 0 at z = r0): its start pose's tip is
    start_z - r0 above that, and the rod is fed at v, so at t + lag its free rod is as long as the other's at t."""
    return float((sim.layout.start_points[0, 2] - sim.r0) / sim.v)


def place_belt_rod(sim, x_ref: np.ndarray) -> float:
    """Put the free rod of the running belt scene ``sim`` on the centreline ``x_ref`` (n, 3) [m] (another run's rod,
    either ordering; its end nearest the nozzle is taken as the fed end), vertex by vertex at the same arclength
    from the nozzle (0, 0, H); beyond x_ref's far end along its last edge. Velocities: the steady flow's, v along the
    tangent towards the tip, and the belt's (vb, 0, 0) for vertices lying on it (z < r0 (1 + CONTACT_TOL)).
    Twist and reference frames are left as they are (a planar run). Returns the largest edge strain after it."""
    import mujoco
    from .belt import CONTACT_TOL
    x = np.asarray(x_ref, dtype=float)
    H = sim.H
    if np.linalg.norm(x[0] - [0.0, 0.0, H]) > np.linalg.norm(x[-1] - [0.0, 0.0, H]):
        x = x[::-1]
    top = int(np.argmin(np.linalg.norm(x - [0.0, 0.0, H], axis=1)))
    x = x[top:]
    s_ref = (H - x[0, 2]) + np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    lo, il = sim.lo, sim.i_low
    ii = np.arange(lo, il)
    s_i = (H - sim.clamp_height()) + (il - ii) * sim.dl
    new = np.stack([np.interp(s_i, s_ref, x[:, k]) for k in range(3)], axis=1)
    far = s_i > s_ref[-1]
    if far.any():
        e = (x[-1] - x[-2]) / np.linalg.norm(x[-1] - x[-2])
        new[far] = x[-1] + (s_i[far] - s_ref[-1])[:, None] * e
    idx, d = sim.idx, sim.d
    loc = ii - lo
    above = np.vstack([new[1:], sim.positions()[il: il + 1]])      # each vertex's neighbour towards the nozzle
    below = np.vstack([new[:1] + (new[:1] - new[1:2]), new[:-1]])
    t = below - above
    vel = sim.v * t / np.linalg.norm(t, axis=1)[:, None]
    vel[new[:, 2] < sim.r0 * (1.0 + CONTACT_TOL)] = [sim.vb, 0.0, 0.0]
    ok = idx.vert_qadr[loc, 0] >= 0
    d.qpos[idx.vert_qadr[loc[ok]].ravel()] = (new[ok] - idx.rest_positions[loc[ok]]).ravel()
    d.qvel[idx.vert_dadr[loc[ok]].ravel()] = vel[ok].ravel()
    d.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(sim.m, d)
    return sim.max_strain()


def belt_heel_series(sim, t_end: float, t_from: float = 0.0, *, every: float = 0.01, lag: float = 0.0,
                     before_step=None) -> tuple[list, list]:
    """Step the belt run ``sim`` to t_end + lag [s]; rho_1 [m] (:func:`coilbench.compare.heel_observables`) every
    ``every`` [s] from t_from + lag on, with the times less lag [s]. before_step(sim), if given, is called before
    every step and after every rebuild of the model (for a change of the model's parameters that must persist).
    Stops early if MuJoCo rejects a step (sim.failure)."""
    from ..compare import heel_observables
    s = sim.settings
    if before_step is not None:
        rebuild = sim.rebuild

        def rebuilt(*a, **k):
            rebuild(*a, **k)
            before_step(sim)
        sim.rebuild = rebuilt
    n_every = max(1, int(round(every / s.timestep)))
    ts, vals, k = [], [], 0
    while sim.t < t_end + lag - 1e-9 and not sim.failure:
        if before_step is not None:
            before_step(sim)
        sim.step()
        k += 1
        if sim.t >= t_from + lag - 1e-9 and k % n_every == 0:
            ts.append(sim.t - lag)
            vals.append(heel_observables(sim.positions(), height=s.height, radius=s.radius, lgb=s.lgb)["rho_1"])
    return ts, vals
