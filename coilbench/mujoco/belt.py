"""The belt scene in MuJoCo 4.x: injector, belt, deposited rod, readout.

Injector (the nozzle at height H feeding at speed v, material frame clamped):
- the rod is one line of vertices (global index 0 = the free tip, ``layout.i_nozzle`` at the nozzle at t = 0, the
  held reservoir above it, :func:`coilbench.mujoco.build.belt_layout`), of which the MuJoCo model holds a window
  ``lo .. hi - 1`` (MuJoCo cannot add or remove bodies at run time, so the window is moved by rebuilding the model,
  below);
- the ``held_constrained`` held vertices nearest the nozzle are tied by ``connect`` equalities to the
  feeder body, which moves down at v, and the twist hinges of their edges (and of the edge that crosses
  the nozzle) are fixed by joint equalities: this clamps position and material frame at the nozzle;
- held vertices further up are moved kinematically with the feeder (qpos/qvel written each step); they
  are straight and unstressed, and never touch the free rod, so this is exact and cheaper than
  constraining them all;
- a held vertex is released when it passes the release height H - dl/2; the equality window then moves
  up by one vertex (the equality's body / joint id is re-targeted in the model). The clamp point (the
  lowest held vertex) therefore moves through (H - dl/2, H + dl/2]: the nozzle-height discretisation
  error is a sawtooth of amplitude dl/2 with mean zero, measured by ``clamp_height`` in the series.

Deposited rod (``mujoco.deposited = 'remove'``): rod lying more than ``keep_behind`` behind the contact point
leaves the model. Every ``REBUILD_EDGES`` fed edges the model is rebuilt on a new window: its first vertex is
``keep_behind`` (rounded up to whole edges) behind the contact point, and its held reservoir is long enough for
the next ``REBUILD_EDGES`` edges plus a margin. The state of every kept vertex and edge is copied (positions,
velocities, twist angles, the time-parallel reference frames and reference twists in ``d.plastic``, the solver's
warm start, the nozzle's twist targets), so a rebuild that removes nothing continues the run unchanged. The new
first vertex is a free end lying on the belt, held by its friction as before. Removed vertices stay in the
trace and the outputs: carried exactly by the belt (X(t) below) from where they were when they left, with their
twist angles fixed.
With ``'keep'`` the model holds the whole rod for the whole run.

Belt: the plane's ``surfacevel`` = (vb, 0, 0) with condim 6 and rolling/torsional friction mu * r0 (a
lying rod is carried at vb, not rolled). The belt-speed history (settings.belt_schedule): each step applies at the
first step starting at t >= its time - dt/2 (as in the DER), sets ``surfacevel`` (also in every model rebuilt after
it), and the belt's displacement X(t) (:meth:`BeltSim.belt_travel`, the integral of the applied vb; vb t without a
history) carries the sink and the removed vertices and defines the belt frame. The DER's 'frictionless sliding then sticking' model has no
MuJoCo equivalent; Coulomb friction with mu = belt.mu is used and reported.

Contact point: the vertex nearest the nozzle (in arclength) that touches the belt (z < r0 + contact_tol).
Trace: the vertices from the tip to the contact point, in the belt frame (x - X(t), y), in deposition
order (tip first). Every index this class returns or takes is global (0 = the tip of the whole rod).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .build import SINK_VERTICES, RodLayout, belt_layout, belt_model_xml
from .rod import RodIndex
from .settings import MujocoSettings

CONTACT_TOL = 0.25   # a vertex touches the belt when z < r0 (1 + CONTACT_TOL)
#: Fed edges between rebuilds of the model (mujoco.deposited = 'remove'). belt-meander (5 mm, v = 2.3 cm/s: a
#: rebuild every 2.2 s): a rebuild of its 157-vertex model took 1.3 % of the stepping's time over 120 s; the
#: model's size is its suspended rod, keep_behind, the nozzle's equalities and up to REBUILD_EDGES + 2 reservoir
#: vertices (40 edges: 187 vertices and a 15 % dearer step).
REBUILD_EDGES = 10
RESERVOIR_MARGIN = 2      # held vertices kept beyond the equality window and the next REBUILD_EDGES edges
SLIP_STUCK = 1e-3         # a removed vertex counts as stuck when it slips over the belt slower than this * v


def _rod_state(m, d, idx: RodIndex) -> dict:
    """The rod's state in the model's local indices (positions, velocities, twist, plastic, warm start)."""
    n, ne = idx.n_nodes, idx.n_edges
    a = idx.plastic_adr
    return {"x": idx.positions(d), "v": d.qvel[idx.vert_dadr].copy(), "vw": d.qacc_warmstart[idx.vert_dadr].copy(),
            "th": idx.twist(d), "thv": np.where(idx.twist_dadr >= 0, d.qvel[np.maximum(idx.twist_dadr, 0)], 0.0),
            "thw": np.where(idx.twist_dadr >= 0, d.qacc_warmstart[np.maximum(idx.twist_dadr, 0)], 0.0),
            "frames": np.array(d.plastic[a: a + 6 * ne]).reshape(ne, 6),
            "ref_twist": np.array(d.plastic[a + 6 * ne: a + 6 * ne + n - 2])}


@dataclass
class BeltSim:
    """A running MuJoCo belt scene. Build with :meth:`build` from the resolved settings; advance with :meth:`step`."""
    settings: MujocoSettings
    layout: RodLayout = None
    xml: str = ""
    m: object = None
    d: object = None
    idx: RodIndex = None
    lo: int = 0                  # global index of the model's vertex 0
    i_low: int = 0               # global index of the lowest held vertex (the clamp)
    steps: int = 0
    wall_step_s: float = 0.0
    wall_rebuild_s: float = 0.0
    rebuilds: int = 0
    model_nodes_max: int = 0
    n_removed_slipping: int = 0
    info: dict = field(default_factory=dict)
    sink_clamp: bool = True      # a model behind removed rod holds its first edge on the belt (False: a free end)
    failure: str = ""            # why the run cannot go on (set by a step that MuJoCo rejected; the state is the last good)

    @classmethod
    def build(cls, s: MujocoSettings) -> "BeltSim":
        sim = cls(settings=s, layout=belt_layout(s))
        sim._init()
        return sim

    # ------------------------------------------------------------------ setup
    def _init(self) -> None:
        s, lay = self.settings, self.layout
        self.H, self.v, self.vb = s.height, s.feed_speed, s.belt_speed
        self.schedule = list(s.belt_schedule)    # belt-speed steps not yet applied: (time [s], speed [m/s])
        self.belt_offset = 0.0                   # [m] belt travel X(t) minus vb t (nonzero after a speed step)
        self.switches: list[tuple[float, float, float, int]] = []  # (t, vb before, vb after, trace points before)
        self.dl = lay.dl
        self.r0 = s.radius
        self.release_height = self.H - 0.5 * self.dl
        self.K = s.held_constrained
        self.n_total = lay.n_nodes
        self.z_top0 = lay.start_points[:, 2].copy()
        self.keep_behind = int(math.ceil(s.keep_behind / self.dl - 1e-9))    # vertices kept behind the contact
        self.remove = s.deposited == "remove"
        self.i_low = lay.i_nozzle
        # removed vertices: belt-frame (x - X(t), y) and z when they left, and their edges' twist angles
        self.removed_xyz = np.zeros((0, 3))
        self.removed_twist = np.zeros(0)
        hi = self._window_top() if self.remove else self.n_total
        self._load_model(0, hi, None)
        self._start_pose(lay.start_points[:hi])
        import mujoco
        mujoco.mj_forward(self.m, self.d)

    def _start_pose(self, points: np.ndarray) -> None:
        """Put the model's rod on ``points`` (n_nodes, 3) [m] at t = 0, the held part moving with the feeder."""
        self.idx.set_start_pose(self.d, points)
        # the held part (equality window included) moves with the feeder from the start
        self._drive_held(0.0)
        va = self.idx.vert_dadr[self.i_low:]
        self.d.qvel[va[:, 2]] = -self.v

    def _window_top(self) -> int:
        """One past the highest vertex the next model holds: the equality window, REBUILD_EDGES edges to feed
        before the next rebuild, and a margin (at most the whole rod)."""
        return min(self.n_total, self.i_low + self.K + 1 + REBUILD_EDGES + RESERVOIR_MARGIN + 1)

    def _load_model(self, lo: int, hi: int, twist_targets) -> None:
        """Compile the model of vertices lo .. hi-1 and set its static data: gravity compensation of the held
        vertices, run.damping, and the nozzle equalities (twist targets copied when given)."""
        import mujoco
        lay = self.layout.window(lo, hi, i_nozzle=self.i_low - lo)
        self.xml, _ = belt_model_xml(self.settings, lay, sink=lo > 0 and self.sink_clamp)
        self.m = m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(m)
        self.idx = idx = RodIndex(m)
        self.lo = lo
        self.model_nodes_max = max(self.model_nodes_max, idx.n_nodes)
        self.feeder_q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_v = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "feeder")
        self.hold_eq = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"hold_{k}") for k in range(self.K)]
        self.twist_eq = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"twist_hold_{k}")
                         for k in range(self.K + 1)]
        self.sink_q = self.sink_v = -1
        if lo > 0 and self.sink_clamp:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "sink_x")
            self.sink_q, self.sink_v = m.jnt_qposadr[j], m.jnt_dofadr[j]
            m.body_gravcomp[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "sink")] = 1.0
        # run.damping c [1/s]: a viscous force -c m v on every vertex, as in the DER
        c = self.settings.damping
        if c > 0:
            ok = idx.vert_dadr[:, 0] >= 0
            m.dof_damping[idx.vert_dadr[ok].ravel()] = c * np.repeat(m.body_mass[idx.body[ok]], 3)
        # held vertices feel no gravity (their support is the feeder); released ones do
        m.body_gravcomp[idx.body[self.i_low - lo:]] = 1.0
        m.body_gravcomp[self.feeder_body] = 1.0
        self._retarget()
        if twist_targets is not None:
            m.eq_data[self.twist_eq, 0] = twist_targets

    def feeder_z(self, t: float) -> float:
        return -self.v * t

    def _retarget(self) -> None:
        """Point the equality window at vertices i_low .. i_low+K-1 and edges i_low-1 .. i_low+K-1."""
        m, d, lo = self.m, self.d, self.lo
        for k, eid in enumerate(self.hold_eq):
            i = self.i_low + k
            m.eq_obj1id[eid] = self.idx.body[i - lo]
            m.eq_obj2id[eid] = self.feeder_body
            m.eq_data[eid, 0:3] = 0.0                       # anchor at the vertex (body1 frame)
            m.eq_data[eid, 3:6] = [0.0, 0.0, self.z_top0[i]]  # in the feeder frame (feeder at z = -v t)
        for k, eid in enumerate(self.twist_eq):
            e = self.i_low - 1 + k - lo
            jid = self.idx.twist_jnt[e]
            m.eq_obj1id[eid] = jid
            m.eq_obj2id[eid] = -1
            m.eq_data[eid, 0] = d.qpos[self.idx.twist_qadr[e]]           # hold the current angle
            m.eq_data[eid, 1:5] = 0.0

    def belt_travel(self, t: float) -> float:
        """The belt's displacement X(t) [m] since t = 0 (the integral of the applied belt speed, valid from the last
        speed step on); x - X(t) is the belt frame."""
        return self.vb * t + self.belt_offset

    def _apply_schedule(self) -> None:
        """Apply the belt-speed steps due at this step's start (t >= time - dt/2), in order: the belt travel
        continues from where it is at the new speed, and the belt plane's surfacevel is set to it."""
        d = self.d
        while self.schedule and d.time + 0.5 * self.settings.timestep >= self.schedule[0][0]:
            _, vb = self.schedule.pop(0)
            travel = self.belt_travel(d.time)
            self.switches.append((float(d.time), self.vb, vb, self.contact_index() + 1))
            self.vb = vb
            self.belt_offset = travel - vb * d.time
            self._set_surface_velocity()

    def _set_surface_velocity(self) -> None:
        """The belt plane's surfacevel along x = the current belt speed (the model's own after a speed step)."""
        import mujoco
        self.m.geom_surfacevel[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_GEOM, "belt"), 0] = self.vb

    def _drive_feeder_and_sink(self, t: float) -> None:
        """The feeder at z = -v t, the sink (if any) at x = X(t) (:meth:`belt_travel`), with their velocities."""
        d = self.d
        d.qpos[self.feeder_q] = self.feeder_z(t)
        d.qvel[self.feeder_v] = -self.v
        if self.sink_q >= 0:
            d.qpos[self.sink_q] = self.belt_travel(t)
            d.qvel[self.sink_v] = self.vb

    def _drive_held(self, t: float) -> None:
        """Feeder and kinematically held vertices (above the equality window) follow z = z0 - v t; the sink
        (a model behind removed rod) moves with the belt, x = X(t)."""
        d, idx, lo = self.d, self.idx, self.lo
        self._drive_feeder_and_sink(t)
        a = self.i_low + len(self.hold_eq) - lo        # first kinematic vertex, local
        if a < idx.n_nodes:
            target = np.zeros((idx.n_nodes - a, 3))
            target[:, 2] = self.z_top0[lo + a: lo + idx.n_nodes] + self.feeder_z(t)
            qa = idx.vert_qadr[a:]
            d.qpos[qa.ravel()] = (target - idx.rest_positions[a:]).ravel()
            va = idx.vert_dadr[a:]
            d.qvel[va[:, 0]] = 0.0
            d.qvel[va[:, 1]] = 0.0
            d.qvel[va[:, 2]] = -self.v
            ta = idx.twist_qadr[a:]
            d.qpos[ta[ta >= 0]] = 0.0
            td = idx.twist_dadr[a:]
            d.qvel[td[td >= 0]] = 0.0

    # ------------------------------------------------------------------ rebuilding
    def rebuild(self, lo: int | None = None, hi: int | None = None) -> None:
        """Rebuild the model on the window lo .. hi-1, copying the state of every kept vertex and edge.

        lo >= the current lo (default: keep ``keep_behind`` vertices behind the contact point); hi: default
        :meth:`_window_top`. Copying is exact: rebuilt on the same window, the run continues to round-off. On
        another window it continues within the constraint solver's tolerance (the Newton solve has other rows:
        1e-10 m measured at once, against 1e-13 m)."""
        t0 = time.perf_counter()
        old_m, old_d, old_idx, old_lo, old_feeder_v = self.m, self.d, self.idx, self.lo, self.feeder_v
        if lo is None:
            lo = self.cut_index()
        lo = min(lo, self.i_low - 1)
        hi = self._window_top() if hi is None else hi
        st = self._rod_state(old_m, old_d, old_idx)
        if lo > old_lo:          # archive the vertices and edges that leave
            cut = lo - old_lo
            x = st["x"][:cut]
            slip = st["v"][:cut, :2] - np.array([self.vb, 0.0])
            self.n_removed_slipping += int(np.sum(np.linalg.norm(slip, axis=1) >= SLIP_STUCK * self.v))
            xyz = x.copy()
            xyz[:, 0] -= self.belt_travel(old_d.time)
            self.removed_xyz = np.vstack([self.removed_xyz, xyz])
            self.removed_twist = np.concatenate([self.removed_twist, st["th"][:cut]])
        twist_targets = np.array(old_m.eq_data[self.twist_eq, 0])
        t_now = old_d.time
        self._load_model(lo, hi, twist_targets)
        if self.switches:
            self._set_surface_velocity()
        m, d, idx = self.m, self.d, self.idx
        d.time = t_now
        m.opt.timestep = old_m.opt.timestep    # (the template's is rounded to 9 digits; the start-up sets it exactly)
        self._copy_state(st, lo - old_lo, min(old_lo + old_idx.n_nodes, hi) - lo, old_d, old_idx, old_feeder_v)
        self._drive_held(d.time)
        import mujoco
        mujoco.mj_forward(m, d)
        self.rebuilds += 1
        self.wall_rebuild_s += time.perf_counter() - t0

    @staticmethod
    def _rod_state(m, d, idx) -> dict:
        """The rod's state in the model's local indices; rebuild reads "x" (n, 3) [m], "v" (n, 3) [m/s] and "th"
        (the edges' twist angles [rad]) and hands the whole dict to :meth:`_copy_state`."""
        return _rod_state(m, d, idx)

    def _copy_state(self, st: dict, j: int, n_keep: int, old_d, old_idx, old_feeder_v) -> None:
        """Into the new model: the state ``st`` of the old model's vertices j .. j + n_keep - 1 (its local indices),
        which are the new model's vertices 0 .. n_keep - 1, and the sink's hold of the first edge."""
        m, d, idx, lo = self.m, self.d, self.idx, self.lo
        ok = slice(0, n_keep)
        old = slice(j, j + n_keep)
        d.qpos[idx.vert_qadr[ok].ravel()] = (st["x"][old] - idx.rest_positions[ok]).ravel()
        d.qvel[idx.vert_dadr[ok].ravel()] = st["v"][old].ravel()
        d.qacc_warmstart[idx.vert_dadr[ok].ravel()] = st["vw"][old].ravel()
        d.qacc_warmstart[self.feeder_v] = old_d.qacc_warmstart[old_feeder_v]
        ne = n_keep - 1                                           # edges present in both
        eo = slice(j, j + ne)
        tq, td = idx.twist_qadr[:ne], idx.twist_dadr[:ne]
        has = (tq >= 0) & (old_idx.twist_qadr[eo] >= 0)
        d.qpos[tq[has]] = st["th"][eo][has]
        d.qvel[td[has]] = st["thv"][eo][has]
        d.qacc_warmstart[td[has]] = st["thw"][eo][has]
        a = idx.plastic_adr
        n_e = idx.n_edges
        pl = np.array(d.plastic)
        pl[a: a + 6 * n_e].reshape(n_e, 6)[:ne] = st["frames"][eo]
        # reference twist of interior vertex v (1 .. n-2) at a + 6 n_edges + v - 1
        nv = max(ne - 1, 0)                                       # interior vertices present in both
        pl[a + 6 * n_e: a + 6 * n_e + nv] = st["ref_twist"][j: j + nv]
        d.plastic[:] = pl
        if lo > 0 and self.sink_clamp:       # the sink holds the first edge where it lies, in the belt frame
            import mujoco
            for k in range(SINK_VERTICES):
                eid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"sink_{k}")
                m.eq_data[eid, 0:3] = 0.0
                m.eq_data[eid, 3:6] = st["x"][j + k] - [self.belt_travel(d.time), 0.0, 0.0]
            eid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "sink_twist")
            m.eq_data[eid, 0] = st["th"][j]
            m.eq_data[eid, 1:5] = 0.0

    def cut_index(self) -> int:
        """The first vertex of the next model: ``keep_behind`` vertices behind the contact point, or nearer the tip
        so that it and the next vertex (the sink's edge) lie on the belt; the current first vertex if there is
        none (a rest shape curved at kappa_n curls the tip up off the belt in the start-up: the sink must not
        clamp it in the air)."""
        ic = self.contact_index()
        if ic < 0:
            return self.lo
        x = self.idx.positions(self.d)
        lying = x[:, 2] < self.r0 * (1.0 + CONTACT_TOL)
        for j in range(ic - self.keep_behind, self.lo, -1):
            if all(lying[j - self.lo + k] for k in range(SINK_VERTICES)):
                return j
        return self.lo

    def _needs_rebuild(self) -> bool:
        """The reservoir left in the model is down to the equality window and the margin."""
        return self.remove and self.lo + self.idx.n_nodes < min(self.n_total, self.i_low + self.K + 1
                                                                 + RESERVOIR_MARGIN + 1)

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance by settings.timestep. During the start-up (t < settings.startup_time) the step is taken as
        settings.startup_substeps MuJoCo steps of timestep / startup_substeps (see
        :func:`coilbench.mujoco.settings.startup_substeps`): the start pose is not in bending equilibrium at
        the segment scale, and its relaxation is faster than the time step."""
        s, d = self.settings, self.d
        self._apply_schedule()
        if self._needs_rebuild():
            self.rebuild()
            d = self.d
        n = s.startup_substeps if d.time < s.startup_time - 1e-9 * s.timestep else 1
        if n > 1:
            self.m.opt.timestep = s.timestep / n
            try:
                for _ in range(n):
                    self._substep()
            finally:
                self.m.opt.timestep = s.timestep
        else:
            self._substep()
        self.steps += 1

    def _substep(self) -> None:
        import mujoco
        d = self.d
        # release every held vertex that will have passed the release height at the end of this step
        released = False
        first = self.i_low
        top = min(self.n_total, self.lo + self.idx.n_nodes) - len(self.hold_eq) - 1
        while self.i_low < top:
            z = self.z_top0[self.i_low] + self.feeder_z(d.time + self.m.opt.timestep)   # at the step's end
            if z > self.release_height:
                break
            self.i_low += 1
            released = True
        if released:
            self.m.body_gravcomp[self.idx.body[first - self.lo: self.i_low - self.lo]] = 0.0   # they feel gravity
            self._retarget()
        self._drive_held(d.time)
        t0 = time.perf_counter()
        mujoco.mj_step(self.m, d)
        self.wall_step_s += time.perf_counter() - t0
        # the kinematically held vertices answered their neighbours within the step (a rest shape curved
        # at kappa_n pushes the straight held rod: its top end moved by 0.6 dl per step, 11 % edge strain,
        # at kappa_n_bar = 2); put them back on their prescribed path, so the state read between steps is
        # the prescribed one (the next step overwrote them anyway: the dynamics is unchanged)
        self._drive_held(d.time)

    @property
    def t(self) -> float:
        return float(self.d.time)

    @property
    def n_removed(self) -> int:
        """Vertices that have left the model (global indices 0 .. lo - 1)."""
        return self.lo

    def held_exhausted(self) -> bool:
        return self.i_low >= self.n_total - len(self.hold_eq) - 1

    # ------------------------------------------------------------------ readout
    def positions(self) -> np.ndarray:
        """Positions (n_total, 3) [m] of the whole rod: removed vertices carried by the belt (X(t)), then the
        model's vertices, then the part of the reservoir not yet in the model (on its prescribed path)."""
        x = np.empty((self.n_total, 3))
        lo, n = self.lo, self.idx.n_nodes
        x[:lo] = self.removed_xyz
        x[:lo, 0] += self.belt_travel(self.d.time)
        x[lo: lo + n] = self.idx.positions(self.d)
        x[lo + n:] = 0.0
        x[lo + n:, 2] = self.z_top0[lo + n:] + self.feeder_z(self.d.time)
        return x

    def twist(self) -> np.ndarray:
        """Material angle of each edge of the whole rod (n_total - 1,) [rad] (the reservoir's is 0)."""
        th = np.zeros(self.n_total - 1)
        th[: self.lo] = self.removed_twist
        th[self.lo: self.lo + self.idx.n_edges] = self.idx.twist(self.d)
        return th

    def contact_index(self, x: np.ndarray | None = None) -> int:
        """Global index of the contact vertex (the touching vertex nearest the clamp), -1 if none."""
        lo = self.lo
        if x is None:
            xl = self.idx.positions(self.d)[: self.i_low - lo]
        else:
            xl = x[lo: self.i_low]
        below = np.nonzero(xl[:, 2] < self.r0 * (1.0 + CONTACT_TOL))[0]
        if len(below):
            return int(below[-1]) + lo
        return lo - 1 if lo > 0 else -1      # everything in the model is suspended: the last removed vertex

    def clamp_height(self) -> float:
        """Height [m] of the lowest held vertex, the effective nozzle."""
        return float(self.z_top0[self.i_low] + self.feeder_z(self.d.time))

    def clamp_force(self) -> np.ndarray:
        """Force (3,) [N] the feeder's connect equalities exerted on the held vertices in the last step (MuJoCo's
        constraint forces; +z up): the suspended rod's weight while it hangs, less once the belt carries part of
        it, downward while the rod is pushed into the belt."""
        import mujoco
        d = self.d
        rows = np.isin(d.efc_id, self.hold_eq) & (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        return np.asarray(d.efc_force[rows], dtype=float).reshape(-1, 3).sum(axis=0)

    def fed_length(self) -> float:
        """Free arclength below the clamp, in whole edges: i_low * dl [m]."""
        return self.i_low * self.dl

    def trace(self, x: np.ndarray | None = None) -> np.ndarray:
        """Deposited centreline (n, 2) [m] in the belt frame, tip first."""
        x = self.positions() if x is None else x
        ic = self.contact_index(x)
        if ic < 0:
            return np.zeros((0, 2))
        tr = x[: ic + 1, :2].copy()
        tr[:, 0] -= self.belt_travel(self.d.time)
        return tr

    def heel(self, x: np.ndarray | None = None) -> np.ndarray:
        """Suspended centreline from the contact point to the clamp, (k, 3) [m] relative to the nozzle."""
        x = self.positions() if x is None else x
        ic = max(self.contact_index(x), 0)
        h = x[ic: self.i_low + 1].copy()
        h[:, 2] -= self.H
        return h

    def heel_twist(self) -> float:
        """Total twist [rad] of the suspended part: the sum of the vertex twists from contact to clamp."""
        lo = self.lo
        ic = max(self.contact_index(), lo)
        tw = self.idx.vertex_twist(self.d)   # local vertex i (1..n-2) -> tw[i-1]
        a, b = max(ic - lo, 1), min(self.i_low - lo, self.idx.n_nodes - 2)
        return float(np.sum(tw[a - 1: b])) if b >= a else 0.0

    def max_strain(self, x: np.ndarray | None = None) -> float:
        """Largest |edge length / dl - 1| of the model's free rod (global vertices lo .. i_low)."""
        x = self.positions() if x is None else x
        le = np.linalg.norm(np.diff(x[self.lo: self.i_low + 1], axis=0), axis=1)
        return float(np.max(np.abs(le / self.dl - 1.0))) if len(le) else 0.0
