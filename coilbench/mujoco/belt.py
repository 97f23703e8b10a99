"""The belt scene in MuJoCo 4.x: injector, belt, readout.

Injector (the nozzle at height H feeding at speed v, material frame clamped):
- the whole rod is built at t = 0 (MuJoCo cannot add bodies at run time): a free part hanging from the
  nozzle to just above the belt, and a held part above the nozzle long enough for the run;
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

Belt: the plane's ``surfacevel`` = (vb, 0, 0) with condim 6 and rolling/torsional friction mu * r0 (a
lying rod is carried at vb, not rolled). The DER's 'frictionless sliding then sticking' model has no
MuJoCo equivalent; Coulomb friction with mu = belt.mu is used and reported.

Contact point: the vertex nearest the nozzle (in arclength) that touches the belt (z < r0 + contact_tol).
Trace: the vertices from the tip to the contact point, in the belt frame (x - vb t, y), in deposition
order (tip first).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .build import belt_model_xml
from .rod import RodIndex
from .settings import MujocoSettings

CONTACT_TOL = 0.25   # a vertex touches the belt when z < r0 (1 + CONTACT_TOL)
FREEZE_CHECK_STEPS = 10   # steps between updates of the frozen set
FREEZE_SLIP = 1e-3        # a lying vertex counts as stuck when it slips over the belt slower than this * v


@dataclass
class BeltState:
    """A snapshot of the belt simulation. Arrays in SI units.

    t [s]; positions (n_nodes, 3) [m]; i_low: lowest held vertex (the clamp); i_contact: contact vertex
    (-1 if none); fed_length [m]: free arclength below the clamp counted in edges, i_low * dl.
    """
    t: float
    positions: np.ndarray
    i_low: int
    i_contact: int
    fed_length: float


@dataclass
class BeltSim:
    """A running MuJoCo belt scene. Build with :meth:`build` from the resolved settings; advance with :meth:`step`."""
    settings: MujocoSettings
    xml: str
    m: object = None
    d: object = None
    idx: RodIndex = None
    layout: object = None
    i_low: int = 0
    steps: int = 0
    wall_step_s: float = 0.0
    release_height: float = 0.0
    info: dict = field(default_factory=dict)

    @classmethod
    def build(cls, s: MujocoSettings) -> "BeltSim":
        import mujoco
        xml, layout = belt_model_xml(s)
        sim = cls(settings=s, xml=xml)
        sim.layout = layout
        sim.m = mujoco.MjModel.from_xml_string(xml)
        sim.d = mujoco.MjData(sim.m)
        sim.idx = RodIndex(sim.m)
        sim._setup()
        return sim

    # ------------------------------------------------------------------ setup
    def _setup(self) -> None:
        import mujoco
        m, d, s = self.m, self.d, self.settings
        self.H, self.v, self.vb = s.height, s.feed_speed, s.belt_speed
        self.dl = self.layout.dl
        self.r0 = s.radius
        self.release_height = self.H - 0.5 * self.dl
        self.feeder_q = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_v = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "feeder_z")]
        self.feeder_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "feeder")
        K = s.held_constrained
        self.hold_eq = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"hold_{k}") for k in range(K)]
        self.twist_eq = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"twist_hold_{k}")
                         for k in range(K + 1)]
        # run.damping c [1/s]: a viscous force -c m v on every vertex, as in the DER
        c = s.damping
        if c > 0:
            ok = self.idx.vert_dadr[:, 0] >= 0
            m.dof_damping[self.idx.vert_dadr[ok].ravel()] = c * np.repeat(m.body_mass[self.idx.body[ok]], 3)
        self.idx.set_start_pose(d, self.layout.start_points)
        self.i_low = self.layout.i_nozzle                # lowest held vertex (the clamp)
        self.n_frozen = 0                                # vertices 0 .. n_frozen-1 are frozen
        self.frozen_xy = np.zeros((self.idx.n_nodes, 2))
        self.frozen_t = np.zeros(self.idx.n_nodes)
        self.freeze_behind = int(math.ceil(s.freeze_distance / self.dl))   # vertices behind the contact
        # held vertices feel no gravity (their support is the feeder); released ones do
        m.body_gravcomp[self.idx.body[self.i_low:]] = 1.0
        m.body_gravcomp[self.feeder_body] = 1.0
        self.z_top0 = self.layout.start_points[:, 2].copy()
        self._retarget()
        self._drive_held(0.0)
        # the held part (equality window included) moves with the feeder from the start
        va = self.idx.vert_dadr[self.i_low:]
        d.qvel[va[:, 2]] = -self.v
        mujoco.mj_forward(m, d)

    def feeder_z(self, t: float) -> float:
        return -self.v * t

    def _retarget(self) -> None:
        """Point the equality window at vertices i_low .. i_low+K-1 and edges i_low-1 .. i_low+K-1."""
        m, d = self.m, self.d
        for k, eid in enumerate(self.hold_eq):
            i = self.i_low + k
            m.eq_obj1id[eid] = self.idx.body[i]
            m.eq_obj2id[eid] = self.feeder_body
            m.eq_data[eid, 0:3] = 0.0                       # anchor at the vertex (body1 frame)
            m.eq_data[eid, 3:6] = [0.0, 0.0, self.z_top0[i]]  # in the feeder frame (feeder at z = -v t)
        for k, eid in enumerate(self.twist_eq):
            e = self.i_low - 1 + k
            jid = self.idx.twist_jnt[e]
            m.eq_obj1id[eid] = jid
            m.eq_obj2id[eid] = -1
            m.eq_data[eid, 0] = d.qpos[self.idx.twist_qadr[e]]           # hold the current angle
            m.eq_data[eid, 1:5] = 0.0

    def _drive_held(self, t: float) -> None:
        """Feeder and kinematically held vertices (above the equality window) follow z = z0 - v t."""
        d, idx = self.d, self.idx
        d.qpos[self.feeder_q] = self.feeder_z(t)
        d.qvel[self.feeder_v] = -self.v
        lo = self.i_low + len(self.hold_eq)
        if lo < idx.n_nodes:
            target = np.zeros((idx.n_nodes - lo, 3))
            target[:, 2] = self.z_top0[lo:] + self.feeder_z(t)
            qa = idx.vert_qadr[lo:]
            d.qpos[qa.ravel()] = (target - idx.rest_positions[lo:]).ravel()
            va = idx.vert_dadr[lo:]
            d.qvel[va[:, 0]] = 0.0
            d.qvel[va[:, 1]] = 0.0
            d.qvel[va[:, 2]] = -self.v
            ta = idx.twist_qadr[lo:]
            ta = ta[ta >= 0]
            d.qpos[ta] = 0.0
            d.qvel[idx.twist_dadr[lo:][idx.twist_dadr[lo:] >= 0]] = 0.0

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance by settings.timestep. During the start-up (t < settings.startup_time) the step is taken as
        settings.startup_substeps MuJoCo steps of timestep / startup_substeps (see
        :func:`coilbench.mujoco.settings.startup_substeps`): the start pose is not in bending equilibrium at
        the segment scale, and its relaxation is faster than the time step."""
        s, d = self.settings, self.d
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
        while self.i_low < self.idx.n_nodes - len(self.hold_eq) - 1:
            z = self.z_top0[self.i_low] + self.feeder_z(d.time + self.m.opt.timestep)   # at the step's end
            if z > self.release_height:
                break
            self.i_low += 1
            released = True
        if released:
            self.m.body_gravcomp[self.idx.body[first: self.i_low]] = 0.0   # released vertices feel gravity
            self._retarget()
        self._drive_held(d.time)
        if self.settings.freeze:
            self._freeze()
        t0 = time.perf_counter()
        mujoco.mj_step(self.m, d)
        self.wall_step_s += time.perf_counter() - t0
        # the kinematically held vertices answered their neighbours within the step (a rest shape curved
        # at kappa_n pushes the straight held rod: its top end moved by 0.6 dl per step, 11 % edge strain,
        # at kappa_n_bar = 2); put them back on their prescribed path, so the state read between steps is
        # the prescribed one (the next step overwrote them anyway: the dynamics is unchanged)
        self._drive_held(d.time)
        if self.settings.freeze and self.n_frozen:
            self._apply_frozen()        # within the step they answered their neighbours; put them back

    def _freeze(self) -> None:
        """Freeze the vertices more than ``freeze_behind`` vertices behind the contact point that also stick
        (slip speed over the belt < FREEZE_SLIP * v, measured over FREEZE_CHECK_STEPS steps), and carry the
        frozen ones with the belt (x = x_f + vb (t - t_f), y = y_f, z = r0 (1 + lift), twist fixed).

        Frozen vertices stay in the model (MuJoCo cannot remove bodies) but make no contacts. Their state is
        written before and after every step; within a step they still answer their neighbours' forces (at
        the freeze boundary by a few 0.01 r0), which is alpha L_gb away from the heel."""
        d, idx = self.d, self.idx
        if self.steps % FREEZE_CHECK_STEPS == 0:
            x = self.positions()
            prev, self._freeze_prev = getattr(self, "_freeze_prev", None), (d.time, x[:, :2].copy())
            ic = self.contact_index(x)
            target = ic - self.freeze_behind
            if prev is not None and target > self.n_frozen and d.time > prev[0]:
                # only vertices that really stick: slip speed relative to the belt below FREEZE_SLIP * v
                rel = (x[:target, :2] - prev[1][:target]) / (d.time - prev[0]) - np.array([self.vb, 0.0])
                slipping = np.nonzero(np.linalg.norm(rel, axis=1) >= FREEZE_SLIP * self.v)[0]
                target = min(target, int(slipping[0])) if len(slipping) else target
            if prev is not None and target > self.n_frozen:
                new = np.arange(self.n_frozen, target)
                self.frozen_xy[new] = x[new, :2]
                self.frozen_t[new] = d.time
                self.m.body_gravcomp[idx.body[new]] = 1.0
                self.n_frozen = target
        if self.n_frozen:
            self._apply_frozen()

    def _apply_frozen(self) -> None:
        d, idx, n = self.d, self.idx, self.n_frozen
        qa, va = idx.vert_qadr[:n], idx.vert_dadr[:n]
        rest = idx.rest_positions[:n]
        d.qpos[qa[:, 0]] = self.frozen_xy[:n, 0] + self.vb * (d.time - self.frozen_t[:n]) - rest[:, 0]
        d.qpos[qa[:, 1]] = self.frozen_xy[:n, 1] - rest[:, 1]
        d.qpos[qa[:, 2]] = self.r0 * (1.0 + self.settings.freeze_lift) - rest[:, 2]
        d.qvel[va[:, 0]] = self.vb
        d.qvel[va[:, 1]] = 0.0
        d.qvel[va[:, 2]] = 0.0
        tq = idx.twist_dadr[:n]
        d.qvel[tq[tq >= 0]] = 0.0

    @property
    def t(self) -> float:
        return float(self.d.time)

    def held_exhausted(self) -> bool:
        return self.i_low >= self.idx.n_nodes - len(self.hold_eq) - 1

    # ------------------------------------------------------------------ readout
    def positions(self) -> np.ndarray:
        return self.idx.positions(self.d)

    def contact_index(self, x: np.ndarray | None = None) -> int:
        x = self.positions() if x is None else x
        below = np.nonzero(x[: self.i_low, 2] < self.r0 * (1.0 + CONTACT_TOL))[0]
        return int(below[-1]) if len(below) else -1

    def clamp_height(self) -> float:
        """Height [m] of the lowest held vertex, the effective nozzle."""
        return float(self.z_top0[self.i_low] + self.feeder_z(self.d.time))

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
        tr[:, 0] -= self.vb * self.d.time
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
        ic = max(self.contact_index(), 0)
        tw = self.idx.vertex_twist(self.d)   # vertex i (1..n-2) -> tw[i-1]
        lo, hi = max(ic, 1), min(self.i_low, self.idx.n_nodes - 2)
        return float(np.sum(tw[lo - 1: hi])) if hi >= lo else 0.0

    def max_strain(self, x: np.ndarray | None = None) -> float:
        x = self.positions() if x is None else x
        le = np.linalg.norm(np.diff(x[: self.i_low + 1], axis=0), axis=1)
        return float(np.max(np.abs(le / self.dl - 1.0))) if len(le) else 0.0
