"""MuJoCo 3.x rods: ``<composite type="cable">`` with the ``mujoco.elasticity.cable`` plugin.

The rod is a chain of capsule bodies joined by ball joints; the plugin applies bending (``bend`` = E)
and twist (``twist`` = G) moments [Pa]. Edges are rigid bodies, so the rod is exactly inextensible.
Each body's geom carries its mass rho pi r0^2 dl (``mass=``, since ``density`` would count the end caps).

Derived settings beyond :mod:`coilbench.mujoco.settings` (all documented, none tuned to a scene):
- time step: min(mujoco settings' timestep, dl^2 sqrt(rho A / (E I))). The plugin's moments are explicit,
  so the step must resolve the fastest bending mode of one segment, whose frequency scales as
  sqrt(E I / (rho A)) / dl^2. (At dl = 4 mm this gives 0.6 ms; 1 ms was seen stable with the damping below.)
- joint damping c = CABLE_DAMPING_STEPS * k_b * timestep with k_b = E I / dl, the per-joint bending
  stiffness (a Rayleigh coefficient of 10 time steps). This factor was MEASURED, not derived: with the
  kinematic injector the explicit plugin went unstable at 1x and 3x. Its damping ratio on the heel's
  pendulum mode, 10 timestep sqrt(g / L_gb) / 2, is reported as the metric ``heel_damping_ratio``.
  The cantilever instead uses critical damping of its first mode, 2 k_b / omega_1, to reach statics fast.

Layout: vertex 0 is the top (the clamp / feeder end) and the last vertex the free tip; results are
returned tip first (as the MuJoCo 4 backend does) so the trace is in deposition order.
Injector (belt): the chain's root body is welded (``initial="none"``) to a feeder body that moves down
at v; every ball joint above the nozzle is held straight kinematically (qpos = identity, qvel = 0 each
step), and is released when its vertex passes H - dl/2. Symmetry breaking: the free part starts on the DER's
smooth seeded lateral field (:func:`coilbench.mujoco.build.perturbed_free_rod`, the 4.x generator's start
shape; here the free ball joints are set to it, :func:`set_cable_start_pose`). Natural curvature is not implemented for this
backend (a straight-held reservoir of a curved rod needs a non-identity held pose per joint).
"""
from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET

import numpy as np

from ..result import RunResult, Status
from .build import _fmt, _tostring, _vec, perturbed_free_rod
from .settings import MujocoSettings

CANTILEVER_HEIGHT = 0.3
#: Belt joint damping, in bending times of one segment: c = CABLE_DAMPING_STEPS * (E I / dl) * timestep.
#: Measured, not derived: in the injector scene (H = 5 cm, dl = 4 mm) 1x went unstable at 0.6 s, 3x at
#: 1.3 s, 10x ran; the damping ratio it puts on the heel's pendulum mode is reported as a metric.
CABLE_DAMPING_STEPS = 10.0


def cable_timestep(s: MujocoSettings) -> float:
    """min(s.timestep, dl^2 sqrt(rho A / (E I))) [s]: the step resolves one segment's bending time."""
    rhoA = s.density * math.pi * s.radius ** 2
    return min(s.timestep, s.dl ** 2 * math.sqrt(rhoA / s.bending_stiffness))


def _load(name: str) -> ET.Element:
    from .build import _load_template
    return _load_template(name)


def cable_model_xml(s: MujocoSettings) -> tuple[str, dict]:
    """MJCF text for MuJoCo 3.x and layout info {n_nodes, dl, i_nozzle (top-first index), damping, timestep}."""
    dt = cable_timestep(s)
    kb = s.bending_stiffness / s.dl           # the per-joint bending stiffness E I / dl [N m]
    r0, dl = s.radius, s.dl
    if s.kind == "cantilever":
        root = _load("cable_cantilever")
        L = s.length
        n_edges = int(round(L / dl))
        dl = L / n_edges
        pts = np.zeros((n_edges + 1, 3))
        pts[:, 0] = dl * np.arange(n_edges + 1)
        pts[:, 2] = CANTILEVER_HEIGHT
        omega1 = 2.0 * math.pi / s.physical_time
        damping = 2.0 * kb / omega1
        parent = root.find("worldbody").find("body[@name='clamp']")
        info = {"i_nozzle": -1}
    else:
        root = _load("cable_belt")
        H, v, T = s.height, s.feed_speed, s.duration
        n_free = int(math.floor((H - 2.0 * r0) / dl))
        n_held = int(math.ceil(v * T / dl)) + 2
        n = n_free + n_held + 1
        pts = np.zeros((n, 3))
        pts[:, 2] = H + n_held * dl - dl * np.arange(n)              # world z, vertex 0 at the top
        # the start pose: the DER's smooth seeded lateral field on the free part, exactly as the 4.x generator
        # (build.perturbed_free_rod, tip first there; top first here); set as ball-joint angles at run time
        start = pts.copy()
        start[n_held:] = perturbed_free_rod(pts[n_held:][::-1], dl, s.perturbation, s.seed)[::-1]
        damping = CABLE_DAMPING_STEPS * kb * dt
        wb = root.find("worldbody")
        belt = wb.find("geom[@name='belt']")
        fric = f"{_fmt(s.friction)} {_fmt(s.torsional_friction)} {_fmt(s.rolling_friction)}"
        belt.set("surfacevel", f"{_fmt(s.belt_speed)} 0 0 0 0 0")
        belt.set("friction", fric)
        half = max(2.0, 1.5 * (s.belt_speed * T + H))
        belt.set("size", f"{_fmt(half)} {_fmt(half)} 0.01")
        parent = wb.find("body[@name='feeder']")
        info = {"i_nozzle": n_held, "start_points": start, "n_free0": n_free}
    opt = root.find("option")
    opt.set("timestep", _fmt(dt))
    opt.set("integrator", "implicitfast")
    opt.set("solver", s.solver)
    opt.set("gravity", f"0 0 {_fmt(-s.gravity)}")
    comp = parent.find("composite")
    comp.set("vertex", _vec(pts - np.array(parent.get("pos", "0 0 0").split(), dtype=float)))
    plug = comp.find("plugin")
    for c in plug.findall("config"):
        if c.get("key") == "bend":
            c.set("value", _fmt(s.young))
        elif c.get("key") == "twist":
            c.set("value", _fmt(s.shear_modulus))
    comp.find("joint").set("damping", _fmt(damping))
    g = comp.find("geom")
    g.set("size", _fmt(r0))
    g.set("mass", _fmt(s.density * math.pi * r0 ** 2 * dl))
    if s.kind == "belt":
        g.set("condim", "6")
        g.set("friction", f"{_fmt(s.friction)} {_fmt(s.torsional_friction)} {_fmt(s.rolling_friction)}")
        g.set("solref", f"{_fmt(2.0 * dt)} 1")
    info.update({"n_nodes": len(pts), "dl": dl, "damping": damping, "timestep": dt, "points": pts})
    return _tostring(root), info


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
    """Readout of a composite cable with prefix 'rod' (bodies rodB_first, rodB_1, ..., rodB_last)."""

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
        self.dadr = np.array([m.jnt_dofadr[j] if j >= 0 else -1 for j in self.jnt])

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


def set_cable_start_pose(m, d, rod: "CableRod", points: np.ndarray, i_clamp: int) -> None:
    """Put the chain's free part (vertices i_clamp .. n-1, top first) on ``points`` (n_nodes, 3) [m] by its
    ball joints. Each free joint turns its body's axis (the body x axis is its edge) from the parent edge's
    direction onto the target edge's by the smallest rotation: discrete parallel transport, so the start
    pose carries no twist (as the DER's and the 4.x flexcomp's start frames). The edges above i_clamp stay
    as built (straight). Edge lengths are the rigid bodies' dl, so ``points`` must have edges of length dl."""
    import mujoco
    mujoco.mj_kinematics(m, d)
    R = d.xmat[rod.body[i_clamp - 1]].reshape(3, 3).copy()      # the (straight, held) parent of the first free edge
    for e in range(i_clamp, rod.n_nodes - 1):                  # body e carries edge e (vertex e -> e + 1)
        t = points[e + 1] - points[e]
        t = R.T @ (t / np.linalg.norm(t))                      # target direction in the parent body's frame
        q = _quat_between(np.array([1.0, 0.0, 0.0]), t)
        a = rod.qadr[e - 1]                                    # joint rodJ_e is list index e - 1
        d.qpos[a:a + 4] = q
        R = R @ _quat_to_mat(q)
    mujoco.mj_kinematics(m, d)


def run_cable(s: MujocoSettings, *, recorder=None, progress=None) -> RunResult:
    """Run a resolved belt or cantilever scene. extra["model_xml"] holds the generated model's MJCF text."""
    import mujoco
    xml, info = cable_model_xml(s)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    rod = CableRod(m, info["n_nodes"], info["dl"])
    dt = info["timestep"]
    n_steps = int(math.ceil(s.duration / dt - 1e-9))
    wall = 0.0
    if s.kind == "cantilever":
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
                   "step_cost_ms": 1e3 * wall / max(k, 1), "cost_per_sim_second_s": wall / max(d.time, 1e-12)}
        msg = f"static sag reached at t = {d.time:.4g} s" if still >= need else "not settled within run.duration"
        return RunResult(status=Status.OK, message=msg, metrics=metrics, sim_time_s=float(d.time), steps=k,
                         positions=x, twist=np.concatenate([[0.0], rod.joint_twist_top_first(d)]),
                         extra={"model_xml": xml})
    res = _run_cable_belt(m, d, rod, info, s, recorder=recorder, progress=progress, n_steps=n_steps)
    res.extra["model_xml"] = xml
    return res


def _run_cable_belt(m, d, rod, info, s, *, recorder, progress, n_steps) -> RunResult:
    import mujoco
    H, v, vb, dl, r0 = s.height, s.feed_speed, s.belt_speed, info["dl"], s.radius
    fq = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
    fv = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
    z0 = info["points"][:, 2]
    i_low = info["i_nozzle"]             # lowest held vertex (top-first index)
    dt = info["timestep"]
    # symmetry breaking: the free joints take the start pose with the DER's smooth seeded lateral field
    set_cable_start_pose(m, d, rod, info["start_points"], i_low)

    def hold():
        d.qpos[fq] = -v * d.time
        d.qvel[fv] = -v
        # joints rodJ_1 .. rodJ_{i_low-1} (list index 0 .. i_low-2) are held straight
        for j in range(0, i_low - 1):
            a = rod.qadr[j]
            d.qpos[a:a + 4] = [1.0, 0.0, 0.0, 0.0]
            b = rod.dadr[j]
            d.qvel[b:b + 3] = 0.0

    wall, ser_t, ser_fed, ser_clamp = 0.0, [], [], []
    status, message = Status.OK, f"ran {s.duration:g} s of simulated time"
    k = 0
    t_prev = 0.0
    hold()
    mujoco.mj_forward(m, d)
    for k in range(1, n_steps + 1):
        while i_low >= 2 and z0[i_low] - v * (d.time + dt) <= H - 0.5 * dl:
            i_low -= 1
        if i_low < 2:
            status, message = Status.FAILED, f"held rod exhausted at t = {d.time:.4g} s"
            break
        hold()
        good = (d.qpos.copy(), d.qvel.copy())
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        if not np.all(np.isfinite(d.qpos)) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            status = Status.DIVERGED
            message = (f"MuJoCo reported an unstable state (bad qacc) at step {k}, t = {t_prev:.4g} s; "
                       "reduce mujoco.timestep")
            # MuJoCo resets the data on a bad qacc: report the last good state and its time
            d.qpos[:], d.qvel[:] = good
            d.time = t_prev
            break
        t_prev = d.time
        if k % s.record_stride == 0:
            ser_t.append(d.time)
            ser_fed.append((len(z0) - 1 - i_low) * dl)
            ser_clamp.append(z0[i_low] - v * d.time - H)
            if recorder is not None and recorder.wants(k):
                recorder.rod(k, d.time, rod.positions_top_first(d)[::-1])
            if progress is not None:
                progress(k / n_steps, f"t={d.time:.2f}s")
    x_top = rod.positions_top_first(d)
    x = x_top[::-1]                                  # tip first
    i_low_tip = len(x) - 1 - i_low
    touching = np.nonzero(x[:i_low_tip, 2] < r0 * 1.25)[0]
    ic = int(touching[-1]) if len(touching) else -1
    trace = None
    if ic >= 0:
        trace = x[: ic + 1, :2].copy()
        trace[:, 0] -= vb * d.time
    tw = rod.joint_twist_top_first(d)[::-1]
    heel_tw = float(np.sum(tw[max(ic, 0): i_low_tip])) if ic >= 0 else 0.0
    fed = np.asarray(ser_fed)
    tt = np.asarray(ser_t)
    metrics = {"n_nodes": len(x), "timestep_s": dt, "dl_m": info["dl"], "joint_damping_Nms": info["damping"],
               "heel_damping_ratio": 0.5 * CABLE_DAMPING_STEPS * dt * math.sqrt(s.gravity / s.lgb),
               "step_cost_ms": 1e3 * wall / max(k, 1), "cost_per_sim_second_s": wall / max(d.time, 1e-12),
               "heel_twist_final_rad": heel_tw,
               "fed_length_error_max_m": float(np.max(np.abs(fed - info["n_free0"] * dl - v * tt))) if len(fed) else None,
               "nozzle_height_error_max_m": float(np.max(np.abs(ser_clamp))) if ser_clamp else None,
               "contact_x_m": float(x[ic, 0]) if ic >= 0 else None, "contact_y_m": float(x[ic, 1]) if ic >= 0 else None,
               "max_strain": 0.0}
    return RunResult(status=status, message=message, metrics=metrics, sim_time_s=float(d.time), steps=k,
                     positions=x, twist=np.concatenate([tw, [0.0]]), trace=trace,
                     series={"t": tt, "fed_length": fed, "clamp_height": np.asarray(ser_clamp)})
