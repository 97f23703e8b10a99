"""MuJoCo 3.x rods: ``<composite type="cable">`` with the ``mujoco.elasticity.cable`` plugin.

The rod is a chain of capsule bodies joined by ball joints; the plugin applies bending (``bend`` = E)
and twist (``twist`` = G) moments [Pa]. Edges are rigid bodies, so the rod is exactly inextensible.
Each body's geom carries its mass rho pi r0^2 dl (``mass=``, since ``density`` would count the end caps).

Natural curvature: the plugin's reference curvature is each joint's rest rotation, the body_quat of the
composite's vertex list (MuJoCo 3.17 plugin/elasticity/cable.cc: omega0 = subQuat(body_quat, qpos0), qpos0 the
identity), unless the plugin's ``flat`` is "true" (not set here). A curved rod is therefore built on its curved
rest shape (:func:`cable_rest_points`) and posed by its joints (qpos = rest rotation^-1 * wanted relative
rotation): the reservoir straight, the free part on the start shape.

Derived settings beyond :mod:`coilbench.mujoco.settings` (all documented, none tuned to a scene):
- time step: min(mujoco settings' timestep, dl^2 sqrt(rho A / (E I))). The plugin's moments are explicit
  (MuJoCo issue #2433: the implicit integrators leave plugin passive forces out of qDeriv), so the step must
  resolve the fastest bending mode of one segment, whose frequency scales as sqrt(E I / (rho A)) / dl^2.
- joint damping (belt): c = CABLE_DAMPING_STEPS * k_b * timestep with k_b = E I / dl, the per-joint bending
  stiffness (a Rayleigh coefficient of CABLE_DAMPING_STEPS time steps; :func:`cable_damping`): every mode gets
  the damping ratio N dt omega / 2 (measured on a cantilever's free oscillation, tools/mujoco_full_length.py
  decay). On the heel's pendulum mode, CABLE_DAMPING_STEPS timestep sqrt(g / L_gb) / 2, reported as the metric
  ``heel_damping_ratio``: at dl 5 mm it equals the DER's implicit-Euler dissipation at its belt step (0.087 vs
  0.086), at 10 mm it is 3.5x that (docs/results/mujoco_full_length.md). The cantilever instead uses critical
  damping of its first mode, 2 k_b / omega_1, to reach statics fast.
- belt contact: solref (mujoco.contact_timeconst, 1), derived 2 dt on the cable's step (:func:`cable_settings`),
  and :data:`CABLE_CONTACT_SOLIMP` on the rod and on the belt geom, so that MuJoCo's mixing of the two keeps them.

Belt scenes run on :class:`CableBeltSim`, the 4.x flexcomp's :class:`coilbench.mujoco.belt.BeltSim` with the
cable's model and state: the same injector bookkeeping, deposited-rod removal (a window of the rod in the model,
rebuilt with its state copied, the first edge welded to a sink moving with the belt), readout and
:class:`coilbench.mujoco.run.BeltRun` packaging. Global vertex 0 is the tip, as there.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import numpy as np

from ..result import RunResult, Status
from .belt import BeltSim
from .build import _fmt, _tostring, _vec
from .settings import MujocoSettings

CANTILEVER_HEIGHT = 0.3
#: Belt joint damping, in bending times of one segment: c = CABLE_DAMPING_STEPS * (E I / dl) * timestep.
CABLE_DAMPING_STEPS = 10.0


#: solimp of the cable's belt contact (rod and belt geom): MuJoCo's default impedance. With the 4.x flexcomp's
#: stiffer CONTACT_SOLIMP (0.99 0.999 1e-4) the lying capsule chain chatters on the belt: on belt-meander at
#: H = 6 cm, dl 5 mm, 4-6 s, its lying vertices move vertically at 2.8 mm/s RMS and slide forward at 1.5 mm/s
#: (6.5 % of v), against 0.37 and 0.09 mm/s with this solimp (both at solref 2 dt, 1).
CABLE_CONTACT_SOLIMP = "0.9 0.95 0.001"

#: MuJoCo integrator of the cable models (joint damping implicit; the plugin's moments explicit either way)
CABLE_INTEGRATOR = "implicitfast"
#: The cable's constraint solver when mujoco.solver is 'auto'. The chain's mass matrix and contact Jacobians are
#: dense (every body lies below all those above it), so Newton's Hessian costs nv^2 nefc per iteration: on
#: belt-meander at dl 10 mm (73 bodies, nv 215, 34 contacts, 210 rows) a step took 33 ms CPU with Newton
#: (6.5 iterations) and 11 ms with CG (68), and CG's state 0.87 s later was as near a Newton run at tolerance
#: 1e-12 as Newton's at the default tolerance (0.06 against 0.19 mm); a 60 s run cost 3.2x less
#: (docs/results/mujoco_full_length.md).
CABLE_SOLVER = "CG"
#: The cable's step as a fraction of one segment's bending time (:func:`cable_timestep`).
CABLE_STEP_FRACTION = 1.0


def cable_solver(s: MujocoSettings) -> str:
    """The cable's constraint solver: s.solver, or for 'auto' :data:`CABLE_SOLVER`."""
    return CABLE_SOLVER if s.solver == "auto" else s.solver


def cable_timestep(s: MujocoSettings) -> float:
    """min(s.timestep, CABLE_STEP_FRACTION dl^2 sqrt(rho A / (E I))) [s]: the step resolves one segment's bending
    time."""
    rhoA = s.density * math.pi * s.radius ** 2
    return min(s.timestep, CABLE_STEP_FRACTION * s.dl ** 2 * math.sqrt(rhoA / s.bending_stiffness))


def cable_damping(s: MujocoSettings, steps: float | None = None) -> float:
    """The belt's joint damping [N m s / rad]: ``steps`` (default CABLE_DAMPING_STEPS) * (E I / dl) * s.timestep
    (s already on the cable's step)."""
    return (CABLE_DAMPING_STEPS if steps is None else steps) * s.bending_stiffness / s.dl * s.timestep


def cable_settings(s: MujocoSettings) -> MujocoSettings:
    """``s`` on the cable's time step (:func:`cable_timestep`), the record stride and the belt contact's time
    constant re-derived for it when they were derived (about 0.05 s; 2 dt), and no start-up substeps (they resolve
    the 4.x edges' stretch; cable edges are rigid). A derived value is recognised by being the derivation's for
    the 4.x step. A set contact time constant is kept; below 2 dt (which MuJoCo would silently raise to 2 dt) it
    is refused with a ConfigError."""
    from ..schema import ConfigError
    dt = cable_timestep(s)
    stride = s.record_stride
    if stride == max(1, int(round(0.05 / s.timestep))):
        stride = max(1, int(round(0.05 / dt)))
    tc = s.contact_timeconst
    if tc == 2.0 * s.timestep:
        tc = 2.0 * dt
    elif s.kind == "belt" and tc < 2.0 * dt * (1.0 - 1e-9):
        raise ConfigError(f"mujoco.contact_timeconst: must be 0 (derive: 2 * timestep) or >= 2 * the cable's time "
                          f"step = {2.0 * dt:.4g} [s] for --backend mujoco-cable (MuJoCo raises a shorter one to "
                          f"2 * timestep), got {tc!r}")
    return replace(s, timestep=dt, record_stride=stride, startup_substeps=1, startup_time=0.0,
                   contact_timeconst=tc)


def _load(name: str) -> ET.Element:
    from .build import _load_template
    return _load_template(name)


def _cable_common(root: ET.Element, comp: ET.Element, s: MujocoSettings, dt: float, damping: float) -> None:
    """Options, plugin moduli, joint damping and geom (radius, mass per body) of a cable model."""
    opt = root.find("option")
    opt.set("timestep", _fmt(dt))
    opt.set("integrator", CABLE_INTEGRATOR)
    opt.set("solver", cable_solver(s))
    # dense constraint Jacobians: the chain's mass matrix is dense (every body is below all the ones above it),
    # and at 67 bodies (belt-meander, dl 10 mm) a step took 2.5 ms CPU dense against 4.2 ms sparse
    opt.set("jacobian", "dense")
    opt.set("gravity", f"0 0 {_fmt(-s.gravity)}")
    for c in comp.find("plugin").findall("config"):
        if c.get("key") == "bend":
            c.set("value", _fmt(s.young))
        elif c.get("key") == "twist":
            c.set("value", _fmt(s.shear_modulus))
    comp.find("joint").set("damping", _fmt(damping))
    g = comp.find("geom")
    g.set("size", _fmt(s.radius))
    g.set("mass", _fmt(s.density * math.pi * s.radius ** 2 * s.dl))


def cable_model_xml(s: MujocoSettings) -> tuple[str, dict]:
    """MJCF text and layout info {n_nodes, dl, damping, timestep, points (top first)} of a resolved scene: the
    cantilever, or the belt scene holding the whole rod (the model at t = 0 of ``mujoco.deposited = 'keep'``)."""
    if s.kind == "belt":
        from .build import belt_layout
        s = cable_settings(s)
        lay = belt_layout(s)
        rest = cable_rest_points(lay.n_nodes, lay.dl, s.kappa_n, lay.start_points[-1, 2])
        return cable_belt_xml(s, rest, sink=False), {"n_nodes": lay.n_nodes, "dl": lay.dl, "timestep": s.timestep,
                                                     "damping": cable_damping(s), "points": rest}
    dt = cable_timestep(s)
    kb = s.bending_stiffness / s.dl           # the per-joint bending stiffness E I / dl [N m]
    root = _load("cable_cantilever")
    L = s.length
    n_edges = int(round(L / s.dl))
    dl = L / n_edges
    pts = np.zeros((n_edges + 1, 3))
    pts[:, 0] = dl * np.arange(n_edges + 1)
    omega1 = 2.0 * math.pi / s.physical_time
    damping = 2.0 * kb / omega1
    comp = root.find("worldbody").find("body[@name='clamp']").find("composite")
    comp.set("vertex", _vec(pts))
    _cable_common(root, comp, replace(s, dl=dl), dt, damping)
    pts[:, 2] += CANTILEVER_HEIGHT
    return _tostring(root), {"n_nodes": len(pts), "dl": dl, "damping": damping, "timestep": dt, "points": pts}


def cable_rod_xml(s: MujocoSettings, rest_top_first: np.ndarray, *, clamped: bool, damping: float) -> str:
    """A cable with the rod of ``s`` and the rest shape ``rest_top_first`` (n, 3) [m], no contact, gravity
    s.gravity, time step :func:`cable_timestep`, joint damping ``damping`` [N m s / rad]: its first vertex welded
    to the world (clamped) or the chain free (a free joint on its first body). Used by the tests of the rest shape
    and of the damping."""
    root = _load("cable_cantilever")
    wb = root.find("worldbody")
    clamp = wb.find("body[@name='clamp']")
    comp = clamp.find("composite")
    clamp.set("pos", "0 0 0")
    comp.set("vertex", _vec(rest_top_first))
    if not clamped:
        clamp.remove(comp)
        comp.set("initial", "free")
        wb.append(comp)
    _cable_common(root, comp, s, cable_timestep(s), damping)
    return _tostring(root)


def cable_lying_xml(s: MujocoSettings, *, direction: str, length: float) -> tuple[str, dict]:
    """A free cable of ``length`` [m] lying on the belt along 'x' or 'y', with the belt scene's settings."""
    if direction not in ("x", "y"):
        raise ValueError(f"direction: must be 'x' or 'y', got {direction!r}")
    xml, info = cable_model_xml(s)
    root = ET.fromstring(xml)
    wb = root.find("worldbody")
    feeder = wb.find("body[@name='feeder']")
    comp = feeder.find("composite")
    feeder.remove(comp)
    dl = info["dl"]
    n = int(round(length / dl)) + 1
    pts = np.zeros((n, 3))
    pts[:, 0 if direction == "x" else 1] = dl * np.arange(n) - 0.5 * dl * (n - 1)
    pts[:, 2] = s.radius
    comp.set("vertex", _vec(pts))
    comp.set("initial", "free")
    wb.append(comp)
    info = dict(info, n_nodes=n, points=pts)
    return _tostring(root), info


class CableRod:
    """Readout of a composite cable with prefix 'rod' (bodies rodB_first, rodB_1, ..., rodB_last), top first."""

    def __init__(self, m, n_nodes: int, dl: float):
        import mujoco
        self.m, self.n_nodes, self.dl = m, n_nodes, dl
        names = ["rodB_first"] + [f"rodB_{i}" for i in range(1, n_nodes - 2)] + ["rodB_last"]
        self.body = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in names])
        if np.any(self.body < 0):
            raise ValueError("cable bodies not found (expected rodB_first .. rodB_last)")
        jn = [f"rodJ_{i}" for i in range(1, n_nodes - 2)] + ["rodJ_last"]
        self.jnt = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in jn])
        self.qadr = np.array([m.jnt_qposadr[j] if j >= 0 else -1 for j in self.jnt])

    def positions_top_first(self, d) -> np.ndarray:
        import mujoco
        mujoco.mj_kinematics(self.m, d)
        x = np.empty((self.n_nodes, 3))
        x[:-1] = d.xpos[self.body]
        R = d.xmat[self.body[-1]].reshape(3, 3)
        x[-1] = x[-2] + R @ np.array([self.dl, 0.0, 0.0])
        return x

    def joint_twist_top_first(self, d) -> np.ndarray:
        """Twist [rad] of each ball joint about the child edge's axis (swing-twist decomposition), (n_joints,)."""
        q = d.qpos[self.qadr[self.qadr >= 0][:, None] + np.arange(4)]
        return 2.0 * np.arctan2(q[:, 1], q[:, 0])


def _quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the smallest rotation taking unit vector a to unit vector b."""
    c = float(np.dot(a, b))
    ax = np.cross(a, b)
    q = np.array([1.0 + c, *ax])
    nq = np.linalg.norm(q)
    if nq < 1e-12:     # antiparallel: half turn about any axis normal to a
        n = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return np.array([0.0, *(n / np.linalg.norm(n))])
    return q / nq


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def cable_belt_run(s: MujocoSettings, *, recorder=None, progress=None):
    """A belt scene's :class:`coilbench.mujoco.run.BeltRun` on the cable (:class:`CableBeltSim`, the cable's
    settings :func:`cable_settings`), not yet advanced."""
    from .run import BeltRun
    return BeltRun(cable_settings(s), recorder=recorder, progress=progress, sim_class=CableBeltSim)


def cable_belt_result(run) -> RunResult:
    """The RunResult of a cable belt run (so far): BeltRun's, with the joint damping [N m s / rad], the heel
    pendulum mode's damping ratio, the constraint solver and the MuJoCo version."""
    import mujoco
    sc = run.s
    res = run.result()
    res.metrics.update({"joint_damping_Nms": cable_damping(sc),
                        "heel_damping_ratio": 0.5 * CABLE_DAMPING_STEPS * sc.timestep * math.sqrt(sc.gravity / sc.lgb),
                        "solver": cable_solver(sc), "mujoco_version": mujoco.__version__})
    return res


def run_cable(s: MujocoSettings, *, recorder=None, progress=None) -> RunResult:
    """Run a resolved belt or cantilever scene. extra["model_xml"] holds the (last) model's MJCF text."""
    import mujoco
    if s.kind == "belt":
        run = cable_belt_run(s, recorder=recorder, progress=progress)
        run.advance()
        return cable_belt_result(run)
    xml, info = cable_model_xml(s)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rod = CableRod(m, info["n_nodes"], info["dl"])
    dt = info["timestep"]
    n_steps = int(math.ceil(s.duration / dt - 1e-9))
    wall = 0.0
    import time
    still, need, prev = 0, max(1, int(math.ceil(s.physical_time / dt))), None
    k = 0
    for k in range(1, n_steps + 1):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        if not np.all(np.isfinite(d.qpos)) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            return RunResult(status=Status.DIVERGED, message=f"MuJoCo reported an unstable state at step {k}; "
                             "reduce mujoco.timestep", steps=k, sim_time_s=float(k * dt),
                             extra={"model_xml": xml})
        tip = rod.positions_top_first(d)[-1]
        if prev is not None:
            still = still + 1 if np.linalg.norm(tip - prev) / dt < 1e-7 else 0
        prev = tip
        if progress is not None and k % 200 == 0:
            progress(k / n_steps, f"t={d.time:.3f}s")
        if still >= need:
            break
    x = rod.positions_top_first(d)
    metrics = {"tip_deflection_m": float(CANTILEVER_HEIGHT - x[-1, 2]), "tip_x_m": float(x[-1, 0]),
               "settled": still >= need, "n_nodes": len(x),
               "timestep_s": dt, "dl_m": info["dl"], "joint_damping_Nms": info["damping"],
               "step_cost_ms": 1e3 * wall / max(k, 1), "cost_per_sim_second_s": wall / max(d.time, 1e-12),
               "mujoco_version": mujoco.__version__}
    msg = f"static sag reached at t = {d.time:.4g} s" if still >= need else "not settled within run.duration"
    return RunResult(status=Status.OK, message=msg, metrics=metrics, sim_time_s=float(d.time), steps=k,
                     positions=x, twist=np.concatenate([[0.0], rod.joint_twist_top_first(d)]),
                     extra={"model_xml": xml})


# ---------------------------------------------------------------------------------------------- belt (window)

def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z), broadcast over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (angle * axis) of unit quaternions (..., 4) (w >= 0 taken), as mju_quat2Vel."""
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    ang = 2.0 * np.arctan2(s, q[..., :1])
    return np.where(s > 1e-300, q[..., 1:] * ang / np.maximum(s, 1e-300), 2.0 * q[..., 1:])


def cable_rest_points(n: int, dl: float, kappa: float, z_top: float) -> np.ndarray:
    """The rest shape of a belt cable of ``n`` vertices, top first (n, 3) [m]: a vertical line down from
    (0, 0, z_top), or for kappa > 0 [1/m] a planar polygon in the x-z plane on a circle of radius 1/kappa, its
    first edge (the root body, welded to the feeder) along -z and turning towards +x by 2 asin(kappa dl / 2) at
    each vertex, so that its curvature vector is +x while it points down. Every window
    of the rod starts its arc at its own top vertex, so each joint's rest rotation (the plugin's reference, read
    from the composite's vertex list) is the same in every rebuilt model, and a reservoir held straight makes the
    rest curvature point along +x at the nozzle (the DER's and the 4.x flexcomp's convention)."""
    if kappa > 0:
        if kappa * dl > 1.9:
            raise ValueError(f"kappa: must be < 1.9/dl = {1.9 / dl:.4g} [1/m], got {kappa!r}")
        phi = np.arange(n - 1) * 2.0 * math.asin(0.5 * kappa * dl)       # the first edge (the root body) vertical
        steps = dl * np.stack([np.sin(phi), np.zeros_like(phi), -np.cos(phi)], axis=1)
        pts = np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    else:
        pts = np.zeros((n, 3))
        pts[:, 2] = -dl * np.arange(n)
    return pts + np.array([0.0, 0.0, z_top])


def cable_belt_xml(s: MujocoSettings, rest_top_first: np.ndarray, *, sink: bool) -> str:
    """MJCF text of the belt scene with the cable's rest shape ``rest_top_first`` (n, 3) [m] (top vertex welded to
    the feeder, which sits at z = 0 at t = 0). sink: add a body 'sink' on a slide joint 'sink_x' (driven along x at
    the belt speed at run time) and a weld 'sink' of the lowest body to it, the clamp of a model whose first
    vertices were removed (the 4.x flexcomp's sink, :func:`coilbench.mujoco.build.belt_model_xml`)."""
    dt = s.timestep
    root = _load("cable_belt")
    wb = root.find("worldbody")
    belt = wb.find("geom[@name='belt']")
    fric = f"{_fmt(s.friction)} {_fmt(s.torsional_friction)} {_fmt(s.rolling_friction)}"
    belt.set("surfacevel", f"{_fmt(s.belt_speed)} 0 0 0 0 0")
    belt.set("friction", fric)
    half = max(2.0, 1.5 * (s.belt_speed * s.duration + s.height))
    belt.set("size", f"{_fmt(half)} {_fmt(half)} 0.01")
    wb.find("site[@name='nozzle']").set("pos", f"0 0 {_fmt(s.height)}")
    parent = wb.find("body[@name='feeder']")
    comp = parent.find("composite")
    comp.set("vertex", _vec(rest_top_first))
    _cable_common(root, comp, s, dt, cable_damping(s))
    g = comp.find("geom")
    g.set("condim", "6")
    g.set("friction", fric)
    g.set("solref", f"{_fmt(s.contact_timeconst)} {_fmt(s.contact_dampratio)}")
    g.set("solimp", CABLE_CONTACT_SOLIMP)
    # the belt carries the rod's solref and solimp too: MuJoCo averages the two geoms' (solmix 1 each), and the
    # belt's MuJoCo default solref (0.02 1) would soften the contact to tc = (2 dt + 0.02) / 2
    belt.set("solref", g.get("solref"))
    belt.set("solimp", CABLE_CONTACT_SOLIMP)
    # the rod touches the belt but not itself, as the 4.x flexcomp (selfcollide="none") and the DER: contype 2
    # meets the belt's conaffinity 1 only through the belt's contype 1
    g.set("contype", "2")
    g.set("conaffinity", "1")
    opt = root.find("option")
    opt.set("cone", s.cone)
    opt.set("impratio", _fmt(s.impratio))
    if sink:
        eq = root.find("equality")
        if eq is None:
            eq = ET.SubElement(root, "equality")
        body = ET.SubElement(wb, "body", name="sink", pos="0 0 0", gravcomp="1")
        ET.SubElement(body, "joint", name="sink_x", type="slide", axis="1 0 0")
        ET.SubElement(body, "geom", name="sink", type="sphere", size="0.002", mass="1", contype="0",
                      conaffinity="0", rgba="0.3 1 0.3 1")
        ET.SubElement(eq, "weld", name="sink", body1="rodB_last", body2="sink", solref=f"{_fmt(2.0 * dt)} 1")
    return _tostring(root)


class CableIndex:
    """Addresses and readout of a belt cable in the flexcomp rod's conventions (:class:`coilbench.mujoco.rod.RodIndex`):
    local vertex 0 is the lowest (tip) end, n_nodes - 1 the top (the root body's origin, welded to the feeder).

    The composite's bodies are top first: body k carries edge k (top-first vertices k -> k + 1) and its ball joint
    (k >= 1) sits at top-first vertex k, i.e. local vertex n_nodes - 1 - k. body (n_nodes,): for local vertex i the
    body of the edge above it (i -> i + 1; the root body for the top vertex), the body whose gravity a released
    vertex switches on. joint_qadr / joint_dadr (n_nodes,): qpos / qvel address of the ball joint at each local
    vertex (-1 at the tip and the top, which have none). rest_quat (n_nodes, 4): each joint's rest rotation (its
    body_quat: the plugin's reference curvature)."""

    def __init__(self, m, n_nodes: int, dl: float):
        import mujoco
        self.m, self.n_nodes, self.n_edges, self.dl = m, n_nodes, n_nodes - 1, dl
        names = ["rodB_first"] + [f"rodB_{k}" for k in range(1, n_nodes - 2)] + ["rodB_last"]
        top = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in names])
        if np.any(top < 0):
            raise ValueError("cable bodies not found (expected rodB_first .. rodB_last)")
        self.bodies_top_first = top
        self.body = np.concatenate([top[::-1], top[:1]])          # local vertex i -> body of edge i -> i + 1
        self.joint_qadr = -np.ones(n_nodes, dtype=int)
        self.joint_dadr = -np.ones(n_nodes, dtype=int)
        self.rest_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n_nodes, 1))
        for k in range(1, n_nodes - 1):
            b = top[k]
            i = n_nodes - 1 - k
            self.joint_qadr[i] = m.jnt_qposadr[m.body_jntadr[b]]
            self.joint_dadr[i] = m.jnt_dofadr[m.body_jntadr[b]]
            self.rest_quat[i] = m.body_quat[b]
        self.joints = np.nonzero(self.joint_qadr >= 0)[0]          # local vertices 1 .. n - 2

    def _q(self, d) -> np.ndarray:
        return d.qpos[self.joint_qadr[self.joints][:, None] + np.arange(4)]

    def relative_rotations(self, d) -> np.ndarray:
        """(len(joints), 4): the rotation of each joint's child body relative to its parent (rest rotation * qpos)."""
        return _quat_mul(self.rest_quat[self.joints], self._q(d))

    def set_relative_rotations(self, d, verts: np.ndarray, q_rel: np.ndarray) -> None:
        """Set the joints at local vertices ``verts`` to the relative rotations ``q_rel`` (len(verts), 4)."""
        q = _quat_mul(_quat_conj(self.rest_quat[verts]), q_rel)
        d.qpos[self.joint_qadr[verts][:, None] + np.arange(4)] = q / np.linalg.norm(q, axis=1, keepdims=True)

    def positions(self, d) -> np.ndarray:
        """Vertex positions (n_nodes, 3) [m], local vertex 0 (the tip) first, from the current qpos."""
        import mujoco
        mujoco.mj_kinematics(self.m, d)
        top = self.bodies_top_first
        x = np.empty((self.n_nodes, 3))
        x[1:] = d.xpos[top][::-1]
        R = d.xmat[top[-1]].reshape(3, 3)
        x[0] = x[1] + R @ np.array([self.dl, 0.0, 0.0])
        return x

    def vertex_velocities(self, d) -> np.ndarray:
        """Linear velocities (n_nodes, 3) [m/s] of the vertices (each body's origin; the tip: its body's origin)."""
        import mujoco
        res = np.zeros(6)
        v = np.empty((self.n_nodes, 3))
        for i in range(self.n_nodes):       # vertex i >= 1 is the origin of the body of edge i - 1 -> i
            mujoco.mj_objectVelocity(self.m, d, mujoco.mjtObj.mjOBJ_XBODY, int(self.body[max(i - 1, 0)]), res, 0)
            v[i] = res[3:]
        return v

    def vertex_twist(self, d) -> np.ndarray:
        """Twist [rad] at the interior vertices 1 .. n - 2 (n_nodes - 2,): the component along the child edge of
        the joint's rotation vector, the plugin's twist strain times dl (its rest value is 0)."""
        tw = np.zeros(self.n_nodes - 2)
        tw[self.joints - 1] = _rotvec(self.relative_rotations(d))[:, 0]
        return tw

    def twist(self, d) -> np.ndarray:
        """Material angle [rad] of each edge (n_edges,) relative to the top edge (clamped): the vertex twists summed
        from the top down."""
        tw = self.vertex_twist(d)
        th = np.zeros(self.n_edges)
        th[:-1] = np.cumsum(tw[::-1])[::-1]
        return th


@dataclass
class CableBeltSim(BeltSim):
    """The belt scene with the 3.x cable: :class:`coilbench.mujoco.belt.BeltSim`'s injector bookkeeping, window of
    the rod held in the model (``mujoco.deposited = 'remove'``: rod more than keep_behind behind the contact point
    leaves the model, the model is rebuilt every REBUILD_EDGES fed edges on the new window, the state copied, the
    first edge welded to a sink moving with the belt), release rule and readout, with the cable's model and state.

    The clamp is the chain's root: the model ends at the clamped edge (from the lowest held vertex i_low up one
    edge), the composite's first body, welded to the feeder (``initial="none"``), which moves down at v. When
    i_low passes H - dl/2 it is released and the model is rebuilt one edge longer at the top (the state copied, the
    released edge's new joint straight and still), so that the model holds no reservoir: held joints above a clamp
    would be part of the chain, and setting them back on their path after a step moves every vertex below them.
    (Measured: with a held reservoir, even with a weld on the clamp edge, the hanging rod swung by +-10 cm by 3 s
    and every belt run diverged within 20 s.) The reservoir's rest shape is therefore never stressed. A release
    is one step late (the released edge stays clamped for the step in which its vertex passes H - dl/2: v dt).
    Joint damping: :func:`cable_damping`. A step MuJoCo rejects (bad qacc: it resets the data) ends the run with
    the last good state (``failure``). Lying rod more than keep_behind behind the contact point leaves the model,
    as in :class:`BeltSim`."""

    def _window_top(self) -> int:
        """One past the model's top vertex: the top of the clamped edge above i_low."""
        return min(self.n_total, self.i_low + 2)

    def _needs_rebuild(self) -> bool:
        """The clamp vertex has reached the model's top: its released edge needs the joint above it."""
        return self.i_low >= self.lo + self.idx.n_nodes - 1 and self.lo + self.idx.n_nodes < self.n_total

    def cut_index(self) -> int:
        return super().cut_index() if self.remove else self.lo

    def _load_model(self, lo: int, hi: int, twist_targets) -> None:
        import mujoco
        s = self.settings
        hi = min(hi, self._window_top())                # (also with 'keep': the model ends at the clamp)
        rest = cable_rest_points(hi - lo, self.dl, s.kappa_n, self.z_top0[hi - 1])
        self.xml = cable_belt_xml(s, rest, sink=lo > 0 and self.sink_clamp)
        self.m = m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(m)
        self.idx = idx = CableIndex(m, hi - lo, self.dl)
        self.lo = lo
        self.model_nodes_max = max(self.model_nodes_max, idx.n_nodes)
        self.feeder_q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_v = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "feeder")
        self.hold_eq, self.twist_eq = [], []
        self.sink_q = self.sink_v = -1
        if lo > 0 and self.sink_clamp:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "sink_x")
            self.sink_q, self.sink_v = m.jnt_qposadr[j], m.jnt_dofadr[j]
        self._bad = 0

    def _retarget(self) -> None:
        """(The clamp is the chain's root: nothing to re-point.)"""

    def _drive_held(self, t: float) -> None:
        """The feeder (carrying the clamped root) and the sink; the cable has no other held part."""
        self._drive_feeder_and_sink(t)

    def _start_pose(self, points: np.ndarray) -> None:
        """The free part on ``points`` (vertices from the tip, the model's first; more may follow) by its ball
        joints: each joint turns its child edge from the parent edge's direction onto the target's by the smallest
        rotation (discrete parallel transport: no twist, as the DER's and the 4.x flexcomp's start frames); the
        clamped root straight down."""
        import mujoco
        d, idx = self.d, self.idx
        self._drive_held(0.0)
        mujoco.mj_kinematics(self.m, d)
        top = idx.bodies_top_first
        n = idx.n_nodes
        k0 = n - 1 - self.i_low                                  # top-first index of the clamp vertex
        R = d.xmat[top[k0 - 1]].reshape(3, 3).copy()             # the clamped edge
        pts = points[:n][::-1]                                   # the model's vertices (lo = 0), top first
        for k in range(k0, n - 1):                               # joint at top-first vertex k turns edge k
            t = pts[k + 1] - pts[k]
            t = R.T @ (t / np.linalg.norm(t))
            q = _quat_between(np.array([1.0, 0.0, 0.0]), t)
            idx.set_relative_rotations(d, np.array([n - 1 - k]), q[None, :])
            R = R @ _quat_to_mat(q)
        mujoco.mj_kinematics(self.m, d)

    @staticmethod
    def _rod_state(m, d, idx) -> dict:
        return {"x": idx.positions(d), "v": idx.vertex_velocities(d), "th": idx.twist(d),
                "q_rel": idx.relative_rotations(d), "w": d.qvel[idx.joint_dadr[idx.joints][:, None] + np.arange(3)],
                "ww": d.qacc_warmstart[idx.joint_dadr[idx.joints][:, None] + np.arange(3)],
                "joints": idx.joints.copy()}

    def _copy_state(self, st: dict, j: int, n_keep: int, old_d, old_idx, old_feeder_v) -> None:
        """The joints present in both models get their relative rotations, angular velocities and warm start (the
        rest rotations are the same in every window, :func:`cable_rest_points`); a joint new to the model (below the
        edge added at the top, the edge that was clamped) is straight and still; the sink welds the lowest body
        where it lies."""
        import mujoco
        m, d, idx = self.m, self.d, self.idx
        both = (idx.joints < n_keep) & np.isin(idx.joints + j, st["joints"])
        fresh = idx.joints[~both]
        idx.set_relative_rotations(d, fresh, np.tile([1.0, 0.0, 0.0, 0.0], (len(fresh), 1)))
        new = idx.joints[both]
        pos = np.searchsorted(st["joints"], new + j)
        idx.set_relative_rotations(d, new, st["q_rel"][pos])
        da = idx.joint_dadr[new][:, None] + np.arange(3)
        d.qvel[da] = st["w"][pos]
        d.qacc_warmstart[da] = st["ww"][pos]
        d.qacc_warmstart[self.feeder_v] = old_d.qacc_warmstart[old_feeder_v]
        if self.sink_q >= 0:
            self._drive_held(d.time)
            mujoco.mj_kinematics(m, d)
            eid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "sink")
            b1, b2 = idx.bodies_top_first[-1], mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "sink")
            # weld at the current relative pose: anchor = body1's origin, given in the sink's frame
            # (data 0:3), and at body1's origin in its own frame (3:6); relative rotation q1^-1 q2 (6:10)
            R2 = d.xmat[b2].reshape(3, 3)
            m.eq_data[eid, 0:3] = R2.T @ (d.xpos[b1] - d.xpos[b2])
            m.eq_data[eid, 3:6] = 0.0
            m.eq_data[eid, 6:10] = _quat_mul(_quat_conj(d.xquat[b1]), d.xquat[b2])
            m.eq_data[eid, 10] = 1.0

    def _substep(self) -> None:
        import mujoco
        d = self.d
        good = (d.qpos.copy(), d.qvel.copy(), d.time)
        super()._substep()
        bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        if bad > self._bad or not np.all(np.isfinite(d.qpos)):
            # MuJoCo resets the data on a bad qacc: go back to the last good state and its time
            d.qpos[:], d.qvel[:], d.time = good
            mujoco.mj_forward(self.m, d)
            self.failure = (f"MuJoCo reported an unstable state (bad qacc) at t = {good[2]:.4g} s; reduce "
                            "mujoco.timestep")
        self._bad = bad
