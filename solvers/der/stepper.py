"""Boundary conditions, loads, and the implicit-Euler / static Newton solvers.

Boundary conditions are a set of constrained DOFs with a prescribed value at the end of the step
(:class:`Constraints`): a clamped end fixes two nodes and one edge angle; the injector prescribes moving
nodes and fixed edge frames; the belt fixes the z DOF of a contact node or all of a stuck node. Fixed
DOFs are removed from the Newton system (the banded matrix is assembled directly over the free DOFs),
so the solve costs O(number of free DOFs).
"""
from __future__ import annotations

import enum
import threading
from dataclasses import dataclass, field

import numpy as np

from . import _kernels as K
from .errors import DERParameterError
from .clamp import ClampPose
from .params import Environment, NewtonSettings
from .rod import Rod


class StepStatus(str, enum.Enum):
    CONVERGED = "converged"
    FAILED = "failed"


@dataclass
class StepReport:
    """How a step ended. iterations: Newton iterations over all attempts; cuts: how deep the step was
    halved; residual [N]: final largest residual; message: why it failed (empty when converged)."""
    status: StepStatus
    iterations: int = 0
    cuts: int = 0
    residual: float = 0.0
    message: str = ""
    reactions: "Reactions | None" = None   # set by solve_static when it converged
    # set by solve_static when it converged: the number of negative eigenvalues of the Newton matrix (the Hessian)
    # over the free DOFs, 0 for a stable equilibrium, > 0 at a saddle (e.g. the straight state of a buckled column),
    # None when its LDL^T factorisation met a zero pivot; and how many pseudo-transient solves it took
    unstable_modes: int | None = None
    relaxation_solves: int = 0


class Constraints:
    """Constrained DOFs of a rod with the value each must have at the end of the step.

    fixed (n_dofs,) bool; value (n_dofs,) [m or rad]. Use fix_node/fix_edge/fix_dofs to set them, clamp_start /
    clamp_end to clamp an end edge and move_clamp to move a clamp (translation and rotation about any axis).
    """

    def __init__(self, n_dofs: int):
        self.fixed = np.zeros(n_dofs, dtype=bool)
        self.value = np.zeros(n_dofs)
        self.clamps: dict = {}   # end ('start', 'end') -> its ClampPose, set by clamp_start / clamp_end

    @classmethod
    def for_rod(cls, rod: Rod) -> "Constraints":
        return cls(rod.n_dofs)

    def fix_dofs(self, idx, values) -> None:
        self.fixed[idx] = True
        self.value[idx] = values

    def fix_nodes(self, idx, positions) -> None:
        """Fix all three components of the nodes idx (k,) at positions (k, 3) [m] (vectorised fix_node)."""
        idx = np.asarray(idx, dtype=np.int64)
        positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        for c in range(3):
            self.fixed[4 * idx + c] = True
            self.value[4 * idx + c] = positions[:, c]

    def fix_node(self, rod: Rod, i: int, position=None, components=(0, 1, 2)) -> None:
        """Fix node i's given components at position (3,) [m] (default: where it is now)."""
        p = rod.x[i] if position is None else np.asarray(position, dtype=float)
        for c in components:
            self.fixed[4 * i + c] = True
            self.value[4 * i + c] = p[c]

    def fix_edge(self, rod: Rod, j: int, angle=None) -> None:
        """Fix edge j's twist angle at angle [rad] (default: its present value)."""
        self.fixed[4 * j + 3] = True
        self.value[4 * j + 3] = rod.theta[j] if angle is None else angle

    def clamp_start(self, rod: Rod) -> None:
        """Clamp the first edge: nodes 0, 1 and theta_0 fixed where they are (the pose :meth:`move_clamp` moves)."""
        self.fix_node(rod, 0)
        self.fix_node(rod, 1)
        self.fix_edge(rod, 0)
        self.clamps["start"] = ClampPose.of(rod, (0, 1), 0)

    def clamp_end(self, rod: Rod) -> None:
        """Clamp the last edge: nodes n-2, n-1 and theta_{n-2} fixed where they are (the pose :meth:`move_clamp`
        moves)."""
        self.fix_node(rod, rod.n_nodes - 2)
        self.fix_node(rod, rod.n_nodes - 1)
        self.fix_edge(rod, rod.n_edges - 1)
        self.clamps["end"] = ClampPose.of(rod, (rod.n_nodes - 2, rod.n_nodes - 1), rod.n_edges - 1)

    def move_clamp(self, rod: Rod, end: str, *, rotation=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0),
                   about=None) -> None:
        """Prescribe the pose of a clamp (end 'start' or 'end', clamped by clamp_start / clamp_end) at the end of
        the next step: the clamp's rigid rotation by the rotation vector ``rotation`` (3,) [rad] (axis times angle,
        any axis, the angle not reduced mod 2 pi) about the point ``about`` (3,) [m] (None: the clamped edge's
        midpoint when clamped), then the translation (3,) [m], both relative to the pose when clamped. Sets the
        targets of the clamp's two nodes and of its edge's angle theta relative to the solver's time-parallel
        reference frame (:mod:`solvers.der.clamp`). Call it with the rod at the start of the step, once per step
        (the edge's tangent turning by well under pi/2 per call; a turn about the edge's own axis may be of any
        size); see :class:`solvers.der.clamp.ClampMotion` for a motion given as functions of time."""
        pose = self.clamps.get(end)
        if pose is None:
            raise DERParameterError(f"end: must be a clamped end, 'start' or 'end' (clamp it first with "
                                    f"clamp_start or clamp_end) [-], got {end!r}")
        x, theta = pose.targets(rod, rotation, translation, about)
        self.fix_nodes(np.array(pose.nodes), x)
        self.fix_dofs(4 * pose.edge + 3, theta)
        pose.commit(rotation, translation)

    def release(self, idx) -> None:
        self.fixed[idx] = False


@dataclass
class EndMoment:
    """A conservative moment M [N m] about the fixed axis (3,) acting on edge j: potential -M phi, phi the
    angle of the edge in the plane normal to axis (planar bending loads). Kernel: _kernels.end_moments."""
    edge: int
    axis: np.ndarray
    moment: float


@dataclass
class Loads:
    """External loads besides gravity: force (n_nodes, 3) [N], torque (n_edges,) [N m] on the twist
    angles, and planar end moments."""
    force: np.ndarray | None = None
    torque: np.ndarray | None = None
    moments: list = field(default_factory=list)

    def vector(self, rod: Rod, env: Environment, scale: float = 1.0) -> np.ndarray:
        f = np.zeros(rod.n_dofs)
        f[2::4] -= rod.node_mass * env.gravity
        if self.force is not None:
            for k in range(3):
                f[k::4] += scale * self.force[:, k]
        if self.torque is not None:
            f[3::4] += scale * self.torque
        return f


def _positions_map(fixed: np.ndarray) -> np.ndarray:
    pos = np.full(fixed.shape[0], -1, dtype=np.int64)
    free = np.flatnonzero(~fixed)
    pos[free] = np.arange(free.size)
    return pos


def roundoff_force_floor(rod: Rod, a: float = 0.0) -> float:
    """The residual force [N] that roundoff alone produces in a step with inertial coefficient a [1/s^2]
    (1/h^2 + c/h for implicit Euler, 0 for a static solve): 1e3 eps max(EA / min l_rest, a max m_node)
    (max |x| + length), the larger of the elastic and the inertial stiffness. Newton tolerances below it are
    raised to it (otherwise fine meshes or small steps could never converge): at h = 1e-6 s a belt rod's
    inertial term a m |x| is ~1e8 times its weight, and its roundoff alone exceeds the weight-scaled tolerance."""
    m = rod.material
    ext = float(np.max(np.abs(rod.x))) + float(np.sum(rod.l_rest))
    return 1e3 * np.finfo(float).eps * max(m.EA / float(np.min(rod.l_rest)), a * float(np.max(rod.node_mass))) * ext


# Per-thread caches (a sweep may step rods in several threads): the index maps of a fixed-DOF pattern, and
# scratch arrays per rod size. The belt's pattern changes only when a node touches, sticks or is dropped, so
# most steps reuse both.
_TLS = threading.local()
_CACHE_MAX = 32


def _cache(name):
    d = getattr(_TLS, name, None)
    if d is None:
        d = {}
        setattr(_TLS, name, d)
    elif len(d) > _CACHE_MAX:
        d.clear()
    return d


def _pattern(fixed: np.ndarray):
    """(pos, free, is_theta) for the boolean pattern fixed: pos the compressed index of each DOF (-1 if
    fixed), free the free DOFs, is_theta (n_free,) whether each free DOF is an angle."""
    cache = _cache("patterns")
    key = fixed.tobytes()
    hit = cache.get(key)
    if hit is None:
        free = np.flatnonzero(~fixed)
        hit = (_positions_map(fixed), free, (free % 4) == 3)
        cache[key] = hit
    return hit


class _Work:
    """Scratch arrays for one rod size and fixed-DOF pattern (cached per thread: do not keep a _Work across
    calls; _commit copies what it keeps). After a solve, d1, d2, t, rt, grad, ab and en hold the state at the
    returned q."""

    def __init__(self, rod: Rod, fixed: np.ndarray):
        self.pos, self.free, self.is_theta = _pattern(fixed)
        nf = self.free.size
        sizes = _cache("scratch")
        key = (rod.n_nodes, nf)
        s = sizes.get(key)
        if s is None:
            n, ne = rod.n_nodes, rod.n_edges
            s = (np.empty((n, 3)), np.empty(ne), np.empty((ne, 3)), np.empty((ne, 3)), np.empty((ne, 3)),
                 np.empty(n), np.empty(rod.n_dofs), np.zeros((2 * K.BAND + 1, nf)), np.empty(3), np.empty(nf),
                 np.empty(nf), np.empty(rod.n_dofs), np.zeros((nf, K.BAND + 1)), np.empty(nf), np.empty(nf),
                 np.empty(nf))
            sizes[key] = s
        (self.x, self.theta, self.d1, self.d2, self.t, self.rt, self.grad, self.ab, self.en, self.rf, self.dq,
         self.qt, self.L, self.D, self.M, self.sf) = s

    def scale_free(self, rod: Rod) -> np.ndarray:
        """(n_free,) scale of the residual entries in the convergence test: 1, or 1 / mean rest edge length
        for torques."""
        return np.where(self.is_theta, 1.0 / float(np.mean(rod.l_rest)), 1.0)


_NO_EDGES = np.zeros(0, dtype=np.int64)
_NO_AXES = np.zeros((0, 3))
_NO_VALUES = np.zeros(0)


def _moment_arrays(loads):
    """(edges (k,) int64, unit axes (k, 3), moments (k,) [N m]) of loads.moments."""
    if loads is None or not loads.moments:
        return _NO_EDGES, _NO_AXES, _NO_VALUES
    axes = np.array([np.asarray(mo.axis, dtype=float) for mo in loads.moments]).reshape(-1, 3)
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    return (np.array([mo.edge for mo in loads.moments], dtype=np.int64), np.ascontiguousarray(axes),
            np.array([mo.moment for mo in loads.moments], dtype=float))


def _evaluate(rod: Rod, q, w: _Work, GJ: float, want_hessian: bool, loads, scale):
    """Frames, energies, gradient and (if want_hessian) banded Hessian at q into w."""
    m = rod.material
    me, ma, mv = _moment_arrays(loads)
    K.evaluate(q, rod.d1, rod.tangent, rod.ref_twist, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
               rod.twist_rest, rod.bending_rest(), m.EA, m.EI, GJ, w.pos, me, ma, mv, scale, w.x, w.theta, w.d1, w.d2,
               w.t, w.rt, w.grad, w.ab, w.en, np.empty((rod.n_edges, 3)), want_hessian, False)


def _commit(rod: Rod, q, v, w: _Work):
    rod.x, rod.theta = Rod.split(q)
    rod.v, rod.omega = Rod.split(v)
    _commit_frames(rod, w)


def _commit_frames(rod: Rod, w: _Work):
    rod.d1, rod.d2, rod.tangent, rod.ref_twist = K.copy_frames(w.d1, w.d2, w.t, w.rt)


_FAILURES = {K.NONFINITE_RESIDUAL: "non-finite residual",
             K.SINGULAR: "singular Newton matrix (zero pivot in its LDL^T factorisation)",
             K.NONFINITE_UPDATE: "non-finite update", K.STAGNATED: "stagnated"}


def newton(rod: Rod, q, q0, u0, fixed, a: float, b: float, fext, settings: NewtonSettings, loads=None,
           scale: float = 1.0, min_updates: int = 0, chord_ratio: float = 0.0, kv=None):
    """Solve a M (q - q0) - b M u0 + grad E(q) - fext + end moments (times scale) = 0 over the free DOFs of
    fixed (n_dofs,) by :func:`solvers.der._kernels.newton_solve`, from q (n_dofs,) with the constrained DOFs
    at their targets: the one Newton skeleton of the dynamic, quasi-static and static solves. a [1/s^2],
    b [1/s]; chord_ratio [-]: see newton_solve (0: full Newton); the reference frame is transported from the
    rod's (last accepted) frame. kv: None, or (kappa1_rest, kappa2_rest, twist_rest, bending rest, factor) of
    :func:`kelvin_voigt_rest` replacing the rest strains, with EI and GJ times factor (material damping).
    Returns (ok, q, updates, residual [N], work space evaluated at q if ok, else a message)."""
    w = _Work(rod, fixed)
    m = rod.material
    me, ma, mv = _moment_arrays(loads)
    q = np.ascontiguousarray(q, dtype=float)  # solved in place
    k1r, k2r, twr, kre, kf = ((rod.kappa1_rest, rod.kappa2_rest, rod.twist_rest, rod.bending_rest(), 1.0)
                              if kv is None else kv)
    status, updates, res = K.newton_solve(
        q, q0, u0, rod.d1, rod.tangent, rod.ref_twist, rod.l_rest, rod.l_vor, k1r, k2r,
        twr, kre, m.EA, m.EI * kf, (m.GJ if settings.twist else 0.0) * kf, w.pos, w.free, w.is_theta, rod.mass, float(a),
        float(b), fext, me, ma, mv, float(scale), settings.force_tol, settings.max_iter, min_updates, 0.5,
        float(chord_ratio), w.x, w.theta, w.d1, w.d2, w.t, w.rt, w.grad, w.ab, w.en, w.rf, w.dq, w.qt, w.L, w.D,
        w.M, w.sf)
    if status == K.CONVERGED:
        return True, q, updates, res, w
    msg = _FAILURES.get(status, f"no convergence in {settings.max_iter} Newton iterations")
    return False, q, updates, res, msg


def solve_constraints(rod: Rod, constraints: Constraints, twist: bool):
    """(fixed, target) (n_dofs,) of a solve: the constraints, and with twist off every angle held (at its
    prescribed value, else where it is)."""
    if constraints.fixed.shape[0] != rod.n_dofs:
        raise DERParameterError(f"constraints: must cover n_dofs = {rod.n_dofs} DOFs [-], "
                                f"got {constraints.fixed.shape[0]}")
    if twist:  # read only by the solves
        return constraints.fixed, constraints.value
    fixed = constraints.fixed.copy()
    target = constraints.value.copy()
    fixed[3::4] = True
    target[3::4] = np.where(constraints.fixed[3::4], target[3::4], rod.theta)
    return fixed, target


def strains(rod: Rod):
    """(kappa1, kappa2, twist (n_nodes,), per-edge curvatures (n_nodes, 4) or None): the strains the bending and
    twisting energy of rod's bending form measures, at the present state."""
    k1, k2, tw = rod.curvatures()
    return k1, k2, tw, (rod.edge_curvatures() if rod.material.bending == "per-edge" else None)


def kelvin_voigt_rest(rod: Rod, r: float, s_ref=None):
    """(kappa1_rest, kappa2_rest, twist_rest (n_nodes,), bending rest (the kernels' kre), factor) for Kelvin-Voigt
    damping over an implicit solve whose strain rate is (s(q) - s_ref) r / tau: r = tau / h for implicit Euler
    (h the solve's length), s_ref the start-of-step strains (:func:`strains`; default: the present ones).

    The dissipation potential of the solve, D(q) = r E_bt(q; rest strains = s_ref), E_bt the bending and
    twisting energy sum_i c_i/2 (s_i - s_rest,i)^2, has the gradient c_i tau (s_i(q) - s_ref,i) (r / tau)
    ds_i/dq: the viscous moment c_i tau ds/dt. E_bt(q; s_rest) + D(q) = (1 + r) E_bt(q; (s_rest + r s_ref) /
    (1 + r)) + const, so the solve uses the same kernels with EI, GJ times factor = 1 + r and the rest strains
    shifted to that weighted mean. Stretching is not damped (its modes, of period ~ 2 dl sqrt(rho / E), are far
    above 1 / dt)."""
    k1, k2, tw, ke = strains(rod) if s_ref is None else s_ref
    f = 1.0 + r
    kre = rod.bending_rest()
    if ke is not None:
        kre = np.ascontiguousarray((kre + r * ke) / f)
    return ((rod.kappa1_rest + r * k1) / f, (rod.kappa2_rest + r * k2) / f, (rod.twist_rest + r * tw) / f, kre, f)


class _History:
    """The previous step of a rod for BDF2: records (x array of the state a step produced, q_prev, u_prev,
    strains at q_prev or None, dt), the last few kept so that a step taken again from a restored state (the
    belt's contact corrector) still finds its own; bdf2 / euler count the steps of each kind."""

    KEEP = 3

    def __init__(self):
        self.records = []
        self.bdf2 = 0
        self.euler = 0

    def find(self, rod: Rod, dt: float):
        for rec in self.records:
            if rec[0] is rod.x and rec[4] == dt and rec[1].size == rod.n_dofs:
                return rec
        return None

    def add(self, rod: Rod, q0, u0, s0, dt: float) -> None:
        self.records = (self.records + [(rod.x, q0, u0, s0, dt)])[-self.KEEP:]


def integrator_history(rod: Rod) -> _History:
    """The BDF2 history of rod (created empty on first use)."""
    h = getattr(rod, "_bdf2_history", None)
    if h is None:
        h = _History()
        rod._bdf2_history = h
    return h


def step(rod: Rod, dt: float, *, constraints: Constraints, env: Environment, settings: NewtonSettings,
         loads: Loads | None = None, predictor_velocity: np.ndarray | None = None) -> StepReport:
    """Advance rod by dt [s] with env.integrator; the constrained DOFs reach constraints.value.

    'implicit-euler': M (q1 - q0 - h u0) / h^2 = f(q1), u1 = (q1 - q0) / h. 'implicit-midpoint': the same
    solve over h/2 gives the midpoint y (M (y - q0 - h/2 u0) / (h/2)^2 = f(y), the constrained DOFs at the
    mean of their start and end values), then q1 = 2 y - q0 and u1 = 2 (q1 - q0) / h - u0 on the free DOFs.
    'bdf2': u1 = (3 q1 - 4 q0 + q_prev) / (2 h) and M (3 u1 - 4 u0 + u_prev) / (2 h) = f(q1), i.e.
    (9 / (4 h^2)) M (q1 - (4 q0 - q_prev) / 3 - (2 h / 3) (4 u0 - u_prev) / 3) = f(q1), with (q_prev, u_prev)
    the state at the start of the previous step; a step without that history (the first, the first after a
    change of the rod's nodes or of dt, after a step cut, every cut sub-step) is implicit Euler
    (:func:`integrator_history` counts both kinds). Constrained DOFs get u1 = (q1 - q0) / h with every
    integrator. Viscous (env.damping) and Kelvin-Voigt (env.retardation_time, :func:`kelvin_voigt_rest`) forces
    act at the solved state with the integrator's velocity and strain rate.
    On non-convergence the step is halved (constrained values interpolated linearly) up to
    settings.max_cuts times. On final failure the rod is left at the start of the step and a FAILED
    report is returned. StepReport.iterations counts Newton updates (linear solves).
    Newton starts from the predictor q0 + h u0 on the free DOFs, or with implicit Euler from q0 + h w for
    predictor_velocity w (n_dofs,) [m/s, rad/s] (e.g. extrapolated from the previous steps; cut sub-steps
    start from q0 + h u0).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DERParameterError(f"dt: must be a finite number in (0, inf) [s], got {dt!r}")
    fixed, target = solve_constraints(rod, constraints, settings.twist)
    loads = loads or Loads()
    fext = loads.vector(rod, env)
    c = env.damping
    tau = env.retardation_time
    midpoint = env.integrator == "implicit-midpoint"
    extrapolate = predictor_velocity is not None and env.integrator == "implicit-euler"
    hist = integrator_history(rod) if env.integrator == "bdf2" else None
    prev = hist.find(rod, dt) if hist is not None else None
    if prev is not None and tau > 0 and prev[3] is None:
        prev = None
    q_start, u_start = rod.q(), rod.qdot()
    s_start = strains(rod) if (hist is not None and tau > 0) else None

    def solve(q0, u0, tgt, h):
        if prev is not None and h == dt:  # BDF2
            _, qp, up, sp, _ = prev
            kv = None
            if tau > 0:
                kv = kelvin_voigt_rest(rod, 1.5 * tau / h, tuple(None if a is None else (4.0 * a - b) / 3.0
                                                                 for a, b in zip(s_start, sp)))
            q = K.predictor(q0, u0, h, fixed, tgt)
            return newton(rod, q, (4.0 * q0 - qp) / 3.0, (4.0 * u0 - up) / 3.0, fixed, 9.0 / (4.0 * h ** 2)
                          + 1.5 * c / h, 1.5 / h, fext, settings, loads, 1.0, 1, K.DYNAMIC_CHORD_RATIO, kv)
        hs = 0.5 * h if midpoint else h
        if midpoint:
            tgt = np.where(fixed, 0.5 * (q0 + tgt), tgt)
        kv = kelvin_voigt_rest(rod, tau / hs) if tau > 0 else None
        w = predictor_velocity if (extrapolate and h == dt) else u0
        q = K.predictor(q0, w, hs, fixed, tgt)
        out = newton(rod, q, q0, u0, fixed, 1.0 / hs ** 2 + c / hs, 1.0 / hs, fext, settings, loads, 1.0, 1,
                     K.DYNAMIC_CHORD_RATIO, kv)
        if not (midpoint and out[0]):
            return out
        ok, y, it, res, w = out
        q1 = 2.0 * y - q0
        x1, _ = Rod.split(q1)
        K.update_frames(np.ascontiguousarray(x1), rod.d1, rod.tangent, rod.ref_twist, w.d1, w.d2, w.t, w.rt)
        return ok, q1, it, res, w

    def velocity(q1, q0, u0, h):
        if midpoint:
            return np.where(fixed, (q1 - q0) / h, 2.0 * (q1 - q0) / h - u0)
        if prev is not None and h == dt:
            return np.where(fixed, (q1 - q0) / h, (3.0 * q1 - 4.0 * q0 + prev[1]) / (2.0 * h))
        return (q1 - q0) / h

    rep = step_with_cuts(rod, dt, fixed, target, settings, solve, "Newton",
                         velocity if (midpoint or prev is not None) else None)
    if hist is not None and rep.status is StepStatus.CONVERGED:
        if rep.cuts == 0:
            hist.add(rod, q_start, u_start, s_start, dt)
        if prev is not None and rep.cuts == 0:
            hist.bdf2 += 1
        else:
            hist.euler += 1
    return rep


def step_with_cuts(rod: Rod, dt: float, fixed: np.ndarray, target: np.ndarray, settings: NewtonSettings,
                   newton, label: str, velocity=None) -> StepReport:
    """Advance rod by dt [s] with newton(q0, u0, target, h) -> (ok, q, iterations, residual, work or message),
    the constrained DOFs fixed (n_dofs,) going to target (n_dofs,); the new velocity is (q - q0) / h, or
    velocity(q, q0, u0, h) (n_dofs,) when given. On failure the step is halved, the
    constrained values interpolated linearly, up to settings.max_cuts times; on final failure the rod is left
    at the start of the step and a FAILED report (naming label) is returned. Shared by :func:`step` and
    :func:`solvers.der.quasistatic.static_step`."""
    q0, u0 = K.pack_state(rod.x, rod.theta, rod.v, rod.omega)
    ok, q, it, res, info = newton(q0, u0, target, dt)
    if ok:  # the common case, without the bookkeeping of the cuts
        rod.x, rod.theta, rod.v, rod.omega = K.split_state(q, q0, dt)
        if velocity is not None:
            rod.v, rod.omega = Rod.split(velocity(q, q0, u0, dt))
        _commit_frames(rod, info)
        return StepReport(StepStatus.CONVERGED, it, 0, res, "")
    if settings.max_cuts == 0:
        return StepReport(StepStatus.FAILED, it, 0, res, f"{label} failed after 0 step cuts (dt down to "
                          f"{dt:.3g} s): {info}; residual {res:.3g} N")
    saved = _save(rod)
    total_iters = [it]
    deepest = [0]

    def advance(h, tgt, depth):
        q0 = rod.q()
        u0 = rod.qdot()
        ok, q, it, res, msg = newton(q0, u0, tgt, h)
        total_iters[0] += it
        if ok:  # msg is the work space holding the frames at q
            _commit(rod, q, (q - q0) / h if velocity is None else velocity(q, q0, u0, h), msg)
            return True, res, ""
        if depth >= settings.max_cuts:
            return False, res, msg
        deepest[0] = max(deepest[0], depth + 1)
        mid = q0.copy()
        mid[fixed] = q0[fixed] + 0.5 * (tgt[fixed] - q0[fixed])
        ok, res, msg = advance(0.5 * h, mid, depth + 1)
        if not ok:
            return False, res, msg
        return advance(0.5 * h, tgt, depth + 1)

    deepest[0] = 1
    mid = q0.copy()
    mid[fixed] = q0[fixed] + 0.5 * (target[fixed] - q0[fixed])
    ok, res, msg = advance(0.5 * dt, mid, 1)
    if ok:
        ok, res, msg = advance(0.5 * dt, target, 1)
    if not ok:
        _restore(rod, saved)
        return StepReport(StepStatus.FAILED, total_iters[0], deepest[0], res,
                          f"{label} failed after {settings.max_cuts} step cuts (dt down to "
                          f"{dt / 2 ** settings.max_cuts:.3g} s): {msg}; residual {res:.3g} N")
    return StepReport(StepStatus.CONVERGED, total_iters[0], deepest[0], res, "")


def _save(rod):
    """References to the rod's state arrays (a solve replaces them in _commit and never writes into them)."""
    return {k: getattr(rod, k) for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist")}


def _restore(rod, saved):
    for k, v in saved.items():
        setattr(rod, k, v)


def solve_static(rod: Rod, *, constraints: Constraints, env: Environment, settings: NewtonSettings,
                 loads: Loads | None = None, load_steps: int = 1, continue_rest_curvature: bool = False,
                 motions=(), relax_solves: int = 0) -> StepReport:
    """Static equilibrium grad E = f_ext by Newton (:func:`newton` with a = b = 0) with load continuation
    (load_steps increments of the loads and gravity, and of the rest curvatures if continue_rest_curvature).
    The constrained values go linearly from the rod's present values to constraints.value, except those of the
    clamps moved by motions (:class:`solvers.der.clamp.ClampMotion`, each applied at the load fraction
    lam = k / load_steps before the k-th solve, so a clamp turns along its rotation path).
    Gravity is env.gravity (Environment's default is 9.81 m/s^2: pass Environment(gravity=0.0) for none).
    A load step whose Newton fails (past a fold of the load path, where the equilibrium it continues ceases to
    exist and the rod snaps) is retried, if relax_solves > 0, by pseudo-transient continuation (:func:`_relax`: up to
    relax_solves proximal solves of E(q) + a/2 |q - q_prev|_M^2, a = 1/h^2, h doubling after each success and halving
    after a failure, each from the last), which descends to an equilibrium at that load, then a static Newton.
    Velocities are set to zero. StepReport.iterations counts Newton updates over all load steps; when converged,
    StepReport.reactions holds the constraints' :class:`Reactions`, StepReport.unstable_modes the stability of the
    equilibrium and StepReport.relaxation_solves the proximal solves taken."""
    if not isinstance(relax_solves, (int, np.integer)) or isinstance(relax_solves, bool) or relax_solves < 0:
        raise DERParameterError(f"relax_solves: must be an integer in [0, inf) [-], got {relax_solves!r}")
    k1_full, k2_full = rod.kappa1_rest.copy(), rod.kappa2_rest.copy()
    ke_full = None if rod.kappa_rest_edges is None else rod.kappa_rest_edges.copy()
    try:
        rep = _solve_static(rod, constraints, env, settings, loads, load_steps,
                            (k1_full, k2_full, ke_full) if continue_rest_curvature else None, motions, relax_solves)
    finally:
        rod.kappa1_rest, rod.kappa2_rest, rod.kappa_rest_edges = k1_full, k2_full, ke_full
    if rep.status is StepStatus.CONVERGED:
        rep.reactions = reactions(rod, constraints=constraints, env=env, loads=loads, twist=settings.twist)
        rep.unstable_modes = unstable_modes(rod, constraints=constraints, loads=loads, twist=settings.twist)
    return rep


def unstable_modes(rod: Rod, *, constraints: Constraints, loads: Loads | None = None, twist: bool = True):
    """The number of negative eigenvalues of the Hessian of the potential energy (elastic and end moments) over
    the free DOFs at the rod's present state (Sylvester's law of inertia on its banded LDL^T): 0 at a stable
    equilibrium, > 0 at a saddle; None if the factorisation meets a zero pivot (a singular Hessian)."""
    fixed, _ = solve_constraints(rod, constraints, twist)
    w = _Work(rod, fixed)
    _evaluate(rod, rod.q(), w, rod.material.GJ if twist else 0.0, True, loads, 1.0)
    nf = w.free.size
    if nf == 0:
        return 0
    if not K.ldlt_band(w.ab, nf, w.L, w.D):
        return None
    return int(np.sum(w.D[:nf] < 0.0))


RELAX_H_GROWTH = 2.0   # the pseudo-time step's growth after a converged proximal solve (halved after a failure)


def _relax(rod, q, fixed, fext, settings, loads, lam, max_solves):
    """Pseudo-transient continuation of one static load step (Kelley & Keyes 1998) from q (the rod's state with the
    constrained DOFs at their targets): proximal solves a M (q - q_prev) + grad E(q) - fext = 0, a = 1/h^2, each
    committed and the start of the next, the pseudo-time step h starting at the bending time of one edge
    sqrt(mu dl^4 / EI) and doubling after each converged solve (halved after a failed one). At a proximal solution
    the static residual is -a M (q - q_prev), so the iteration stops once that is below the Newton tolerance, then
    polishes with a static Newton. Returns (ok, q, Newton updates, residual [N], work space or message, solves)."""
    m = rod.material
    dl = float(np.min(rod.l_rest))
    h = float(np.sqrt(m.mass_per_length * dl ** 4 / m.EI))
    zero = np.zeros(rod.n_dofs)
    free = ~fixed
    scale = np.where(np.arange(rod.n_dofs) % 4 == 3, rod.n_edges / float(np.sum(rod.l_rest)), 1.0)[free]
    total = 0
    res = np.inf
    msg = "no proximal solve converged"
    q_prev = np.ascontiguousarray(q, dtype=float)
    for k in range(1, max_solves + 1):
        a = 1.0 / h ** 2
        ok, qn, it, res, info = newton(rod, q_prev.copy(), q_prev, zero, fixed, a, 0.0, fext, settings, loads, lam, 0)
        total += it
        if not ok:
            msg = info
            h *= 0.5
            continue
        static_res = float(np.max(np.abs(a * rod.mass[free] * (qn - q_prev)[free]) * scale)) if free.any() else 0.0
        _commit(rod, qn, zero, info)
        q_prev = qn
        h *= RELAX_H_GROWTH
        if static_res < 10.0 * settings.force_tol or k == max_solves:
            ok, qs, it, res, info = newton(rod, qn.copy(), qn, zero, fixed, 0.0, 0.0, fext, settings, loads, lam, 0)
            total += it
            if ok:
                return True, qs, total, res, info, k
            msg = info
    return False, q_prev, total, res, msg, max_solves


def _solve_static(rod, constraints, env, settings, loads, load_steps, rest_full, motions, relax_solves):
    loads = loads or Loads()
    fixed, target = solve_constraints(rod, constraints, settings.twist)
    moved = np.zeros(rod.n_dofs, dtype=bool)
    for mo in motions:
        pose = constraints.clamps.get(mo.end)
        if pose is None:
            raise DERParameterError(f"motions: each must move a clamped end ('start' or 'end') [-], got {mo.end!r}")
        moved[[4 * i + c for i in pose.nodes for c in range(3)] + [4 * pose.edge + 3]] = True
    total = 0
    solves = 0
    res = np.inf
    q_start = rod.q()
    zero = np.zeros(rod.n_dofs)
    for ls in range(1, load_steps + 1):
        lam = ls / load_steps
        if rest_full is not None:
            rod.kappa1_rest, rod.kappa2_rest = lam * rest_full[0], lam * rest_full[1]
            if rest_full[2] is not None:
                rod.kappa_rest_edges = lam * rest_full[2]
        for mo in motions:
            mo.apply(constraints, rod, lam)
        if motions:
            fixed, target = solve_constraints(rod, constraints, settings.twist)
        q = rod.q()
        q[fixed] = q_start[fixed] + lam * (target[fixed] - q_start[fixed])
        q[moved] = target[moved]
        fext = loads.vector(rod, Environment(gravity=env.gravity * lam, damping=0.0), scale=lam)
        q_try = q.copy()
        ok, q, it, res, info = newton(rod, q, q, zero, fixed, 0.0, 0.0, fext, settings, loads, lam, 0)
        total += it
        if not ok and relax_solves > 0:
            ok, q, it, res, info, k = _relax(rod, q_try, fixed, fext, settings, loads, lam, relax_solves)
            total += it
            solves += k
            if not ok:
                info = f"{info}, also after {k} pseudo-transient solves"
        if not ok:
            return StepReport(StepStatus.FAILED, total, 0, res,
                              f"static Newton did not converge at load fraction {lam:.3g}: {info}; "
                              f"residual {res:.3g} N" + ("" if relax_solves else " (relax_solves > 0 retries "
                                                         "a failed load step by pseudo-transient continuation)"),
                              relaxation_solves=solves)
        _commit(rod, q, zero, info)
    return StepReport(StepStatus.CONVERGED, total, 0, res, "", relaxation_solves=solves)


@dataclass
class Reactions:
    """What the constraints exert on the rod at a static equilibrium (grad E = f_ext + reactions).

    force (n_nodes, 3) [N] on each node's constrained components (0 on free ones); torque (n_edges,) [N m] about
    each edge's tangent where its angle is fixed (0 where free). The rod exerts the opposite on its supports."""
    force: np.ndarray
    torque: np.ndarray

    def resultant(self, rod: Rod, nodes, edges, about) -> tuple[np.ndarray, np.ndarray]:
        """(force (3,) [N], moment (3,) [N m] about the point about (3,) [m]) of the reactions at the nodes
        and edges given (a clamp: its two nodes and its edge), the edge torques along the edges' tangents."""
        nodes = np.asarray(nodes, dtype=np.int64)
        edges = np.asarray(edges, dtype=np.int64)
        f = self.force[nodes]
        moment = np.cross(rod.x[nodes] - np.asarray(about, dtype=float), f).sum(axis=0)
        moment = moment + (self.torque[edges, None] * rod.tangent[edges]).sum(axis=0)
        return f.sum(axis=0), moment


def reactions(rod: Rod, *, constraints: Constraints, env: Environment, loads: Loads | None = None,
              twist: bool = True) -> Reactions:
    """The reactions of constraints at the rod's present state, taken as a static equilibrium: grad E - f_ext
    (gravity of env, loads and end moments) on the constrained DOFs. Exact at a converged :func:`solve_static`;
    for a moving rod the inertial and damping forces are not included."""
    if constraints.fixed.shape[0] != rod.n_dofs:
        raise DERParameterError(f"constraints: must cover n_dofs = {rod.n_dofs} DOFs [-], "
                                f"got {constraints.fixed.shape[0]}")
    w = _Work(rod, np.ones(rod.n_dofs, dtype=bool))
    _evaluate(rod, rod.q(), w, rod.material.GJ if twist else 0.0, False, loads, 1.0)
    r = np.where(constraints.fixed, w.grad - (loads or Loads()).vector(rod, env), 0.0)
    if not twist:
        r[3::4] = 0.0   # without twist energy the held angles carry no torque
    return Reactions(force=np.column_stack([r[0::4], r[1::4], r[2::4]]), torque=r[3::4].copy())


def elastic_gradient(rod: Rod, twist: bool = True) -> np.ndarray:
    """Gradient of the elastic energy at the present state (4 n_nodes - 1,) [N, N m]."""
    fixed = np.ones(rod.n_dofs, dtype=bool)
    w = _Work(rod, fixed)
    _evaluate(rod, rod.q(), w, rod.material.GJ if twist else 0.0, False, None, 1.0)
    return w.grad.copy()


def elastic_hessian_banded(rod: Rod, q=None, fixed=None, twist: bool = True):
    """(gradient, banded Hessian over the free DOFs (full band, LAPACK layout), free indices) at q (default:
    present state), with the reference frame transported from the present state. For tests and diagnostics."""
    fixed = np.zeros(rod.n_dofs, dtype=bool) if fixed is None else fixed
    w = _Work(rod, fixed)
    _evaluate(rod, rod.q() if q is None else np.asarray(q, dtype=float), w, rod.material.GJ if twist else 0.0,
              True, None, 1.0)
    K.mirror_band(w.ab)
    return w.grad.copy(), w.ab.copy(), w.free.copy()
