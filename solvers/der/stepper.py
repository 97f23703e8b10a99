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
from scipy.linalg import LinAlgError, get_lapack_funcs

from . import _kernels as K
from .errors import DERParameterError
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


class Constraints:
    """Constrained DOFs of a rod with the value each must have at the end of the step.

    fixed (n_dofs,) bool; value (n_dofs,) [m or rad]. Use fix_node/fix_edge/fix_dofs to set them.
    """

    def __init__(self, n_dofs: int):
        self.fixed = np.zeros(n_dofs, dtype=bool)
        self.value = np.zeros(n_dofs)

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
        """Clamp the first edge: nodes 0, 1 and theta_0 fixed where they are."""
        self.fix_node(rod, 0)
        self.fix_node(rod, 1)
        self.fix_edge(rod, 0)

    def clamp_end(self, rod: Rod) -> None:
        """Clamp the last edge: nodes n-2, n-1 and theta_{n-2} fixed where they are."""
        self.fix_node(rod, rod.n_nodes - 2)
        self.fix_node(rod, rod.n_nodes - 1)
        self.fix_edge(rod, rod.n_edges - 1)

    def release(self, idx) -> None:
        self.fixed[idx] = False


@dataclass
class EndMoment:
    """A conservative moment M [N m] about the fixed unit axis (3,) acting on edge j: potential -M phi,
    phi the angle of the edge in the plane normal to axis (planar bending loads)."""
    edge: int
    axis: np.ndarray
    moment: float

    def add(self, x, grad, blocks, scale: float) -> None:
        a = np.asarray(self.axis, dtype=float)
        a = a / np.linalg.norm(a)
        j = self.edge
        e = x[j + 1] - x[j]
        p = e - (e @ a) * a
        r2 = p @ p
        ax = np.cross(a, e)
        g = ax / r2
        S = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        H = S / r2 - 2.0 * np.outer(ax, p) / r2 ** 2
        M = self.moment * scale
        # W = -M phi(e), e = x_{j+1} - x_j
        grad[4 * j:4 * j + 3] += M * g
        grad[4 * j + 4:4 * j + 7] -= M * g
        Hl = np.zeros((7, 7))
        Hl[0:3, 0:3] = -M * H
        Hl[4:7, 4:7] = -M * H
        Hl[0:3, 4:7] = M * H
        Hl[4:7, 0:3] = M * H
        blocks.append((4 * j, Hl))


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


def roundoff_force_floor(rod: Rod) -> float:
    """The residual force [N] that roundoff alone produces: 1e3 eps (EA / min l_rest) (max |x| + length).
    Newton tolerances below it are raised to it (otherwise fine meshes could never converge)."""
    m = rod.material
    ext = float(np.max(np.abs(rod.x))) + float(np.sum(rod.l_rest))
    return 1e3 * np.finfo(float).eps * m.EA / float(np.min(rod.l_rest)) * ext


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
    """(pos, free, free_x, free_theta) for the boolean pattern fixed: pos the compressed index of each DOF
    (-1 if fixed), free the free DOFs, free_x / free_theta the positions in free of position / angle DOFs."""
    cache = _cache("patterns")
    key = fixed.tobytes()
    hit = cache.get(key)
    if hit is None:
        free = np.flatnonzero(~fixed)
        is_theta = (free % 4) == 3
        hit = (_positions_map(fixed), free, np.flatnonzero(~is_theta), np.flatnonzero(is_theta))
        cache[key] = hit
    return hit


class _Work:
    """Scratch arrays for one rod size and fixed-DOF pattern (cached per thread: do not keep a _Work across
    calls; _commit copies what it keeps). ab (2 BAND + 1, n_free) is a view into ab_lapack
    (3 BAND + 1, n_free), the LAPACK gbsv layout with BAND extra rows for the LU fill-in, so the banded
    solve needs no repacking."""

    def __init__(self, rod: Rod, fixed: np.ndarray):
        self.pos, self.free, self.free_x, self.free_theta = _pattern(fixed)
        nf = self.free.size
        sizes = _cache("scratch")
        key = (rod.n_nodes, nf)
        s = sizes.get(key)
        if s is None:
            ne = rod.n_edges
            s = (np.empty((ne, 3)), np.empty((ne, 3)), np.empty((ne, 3)), np.empty(rod.n_nodes),
                 np.empty(rod.n_dofs), np.empty(3), np.zeros((3 * K.BAND + 1, nf)))
            sizes[key] = s
        self.d1, self.d2, self.t, self.rt, self.grad, self.en, self.ab_lapack = s
        self.ab = self.ab_lapack[K.BAND:]
        # torques -> forces for the convergence test, over the free DOFs
        self.theta_scale = 1.0 / float(np.mean(rod.l_rest))
        self.scale_free = np.ones(nf)
        self.scale_free[self.free_theta] = self.theta_scale

    @property
    def scale(self) -> np.ndarray:
        """(n_dofs,) scale of each residual entry (1, or 1 / mean edge length for torques)."""
        s = np.ones(self.grad.size)
        s[3::4] = self.theta_scale
        return s


_HESSIAN_FIRST_RATIO = 1e3
_GBSV = get_lapack_funcs(("gbsv",), (np.zeros((1, 1)),))[0]


def _solve_band(w: _Work, rhs: np.ndarray) -> np.ndarray:
    """Solve (w.ab) x = rhs: the same LAPACK gbsv call as scipy.linalg.solve_banded((BAND, BAND), w.ab, rhs)
    (bitwise equal results, tested), without its argument checks and repacking copy. Overwrites w.ab."""
    n = rhs.size
    if n == 0:
        return np.empty(0)
    if n == 1:
        return rhs / w.ab[K.BAND, 0]
    w.ab_lapack[:K.BAND] = 0.0
    _, _, x, info = _GBSV(K.BAND, K.BAND, w.ab_lapack, rhs, overwrite_ab=True, overwrite_b=True)
    if info > 0:
        raise LinAlgError("singular matrix")
    if info < 0:
        raise ValueError(f"illegal value in {-info}-th argument of internal gbsv")
    return x


def _evaluate(rod: Rod, q, w: _Work, GJ: float, want_hessian: bool, loads, scale):
    x, theta = Rod.split(q)
    K.update_frames(x, rod.d1, rod.tangent, rod.ref_twist, w.d1, w.d2, w.t, w.rt)
    m = rod.material
    K.assemble(x, theta, w.d1, w.d2, w.rt, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
               rod.twist_rest, m.EA, m.EI, GJ, w.pos, w.grad, w.ab, w.en, want_hessian)
    if loads is not None and loads.moments:
        blocks = []
        for mo in loads.moments:
            mo.add(x, w.grad, blocks, scale)
        if want_hessian:
            for i0, Hl in blocks:
                K._add_banded(w.ab, w.pos, i0, Hl, Hl.shape[0])
    return x, theta


def _commit(rod: Rod, q, v, w: _Work):
    rod.x, rod.theta = Rod.split(q)
    rod.v = np.ascontiguousarray(np.column_stack([v[0::4], v[1::4], v[2::4]]))
    rod.omega = np.ascontiguousarray(v[3::4])
    rod.d1 = w.d1.copy()
    rod.d2 = w.d2.copy()
    rod.tangent = w.t.copy()
    rod.ref_twist = w.rt.copy()


def _newton_dynamic(rod, q0, u0, fixed, target, dt, env, settings, loads, fext):
    """One implicit-Euler step from (q0, u0) without cutting. Returns (ok, q, iters, residual, info):
    info is the work space evaluated at q when ok (its frames are committed), else a message.

    An iterate whose residual is likely to pass (the previous one was below 1e3 tol) gets its gradient alone
    first and its Hessian only if it fails; the residual (over the free DOFs only) and the capped update are
    one-pass numba kernels; the index maps and scratch arrays are cached; the banded system goes straight to
    LAPACK gbsv."""
    w = _Work(rod, fixed)
    free = w.free
    GJ = rod.material.GJ if settings.twist else 0.0
    M = rod.mass[free]
    c = env.damping
    diag = M / dt ** 2 + c * M / dt
    tol = max(settings.force_tol, roundoff_force_floor(rod))
    q0f = q0[free]
    u0f = u0[free]
    fextf = fext[free]
    sf = w.scale_free
    cap_x = 0.5 * float(np.min(rod.l_rest))
    q = q0 + dt * u0
    q[fixed] = target[fixed]
    res = np.inf
    dt2 = dt ** 2
    rf = np.empty(free.size)

    def residual():
        return rf, K.dynamic_residual(q, free, q0f, u0f, M, c, dt, dt2, w.grad, fextf, sf, rf)

    for it in range(1, settings.max_iter + 1):
        # Whether to assemble the Hessian together with the gradient, or the gradient alone first (and the
        # Hessian only if the iterate is not accepted). This choice changes the work, never the iterates.
        # The first iterate is never accepted; Newton rarely brings a residual above 1e3 tol below tol in one
        # update (measured on belt-meander: the first update takes ~1e5 tol to 1e2-1e4 tol).
        hessian_now = it == 1 or res > _HESSIAN_FIRST_RATIO * tol
        _evaluate(rod, q, w, GJ, hessian_now, loads, 1.0)
        rf, res = residual()
        if not np.isfinite(res):
            return False, q, it, res, "non-finite residual"
        if res < tol and it > 1:
            return True, q, it, res, w
        if not hessian_now:
            _evaluate(rod, q, w, GJ, True, loads, 1.0)  # the same gradient, now with the Hessian
        w.ab[K.BAND] += diag
        try:
            dq = _solve_band(w, -rf)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return False, q, it, res, f"singular Newton matrix ({exc})"
        # the same trust region as the static solver (inactive for ordinary steps, |dq| << dl/2), the update,
        # the finiteness and the stagnation tests in one kernel
        finite, stagnated = K.capped_update(q, free, dq, w.free_x, w.free_theta, cap_x, 0.5)
        if not finite:
            return False, q, it, res, "non-finite update"
        if stagnated:
            _evaluate(rod, q, w, GJ, False, loads, 1.0)
            rf, res = residual()
            return res < tol, q, it, res, w if res < tol else "stagnated"
    # final check after the last update
    _evaluate(rod, q, w, GJ, False, loads, 1.0)
    rf, res = residual()
    if res < tol:
        return True, q, settings.max_iter, res, w
    return False, q, settings.max_iter, res, f"no convergence in {settings.max_iter} Newton iterations"


def step(rod: Rod, dt: float, *, constraints: Constraints, env: Environment, settings: NewtonSettings,
         loads: Loads | None = None) -> StepReport:
    """Advance rod by dt [s] with implicit Euler; the constrained DOFs reach constraints.value.

    On non-convergence the step is halved (constrained values interpolated linearly) up to
    settings.max_cuts times. On final failure the rod is left at the start of the step and a FAILED
    report is returned.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DERParameterError(f"dt: must be a finite number in (0, inf) [s], got {dt!r}")
    if constraints.fixed.shape[0] != rod.n_dofs:
        raise DERParameterError(f"constraints: must cover n_dofs = {rod.n_dofs} DOFs [-], "
                                f"got {constraints.fixed.shape[0]}")
    fixed = constraints.fixed.copy()
    if not settings.twist:
        fixed[3::4] = True
    target = constraints.value.copy()
    if not settings.twist:
        target[3::4] = np.where(constraints.fixed[3::4], target[3::4], rod.theta)
    loads = loads or Loads()

    def newton(q0, u0, tgt, h):
        return _newton_dynamic(rod, q0, u0, fixed, tgt, h, env, settings, loads, loads.vector(rod, env))

    return step_with_cuts(rod, dt, fixed, target, settings, newton, "Newton")


def step_with_cuts(rod: Rod, dt: float, fixed: np.ndarray, target: np.ndarray, settings: NewtonSettings,
                   newton, label: str) -> StepReport:
    """Advance rod by dt [s] with newton(q0, u0, target, h) -> (ok, q, iterations, residual, work or message),
    the constrained DOFs fixed (n_dofs,) going to target (n_dofs,). On failure the step is halved, the
    constrained values interpolated linearly, up to settings.max_cuts times; on final failure the rod is left
    at the start of the step and a FAILED report (naming label) is returned. Shared by :func:`step` and
    :func:`solvers.der.quasistatic.static_step`."""
    saved = _save(rod)
    total_iters = [0]
    deepest = [0]

    def advance(h, tgt, depth):
        q0 = rod.q()
        u0 = rod.qdot()
        ok, q, it, res, msg = newton(q0, u0, tgt, h)
        total_iters[0] += it
        if ok:
            _commit(rod, q, (q - q0) / h, msg)  # msg is the work space holding the frames at q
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

    ok, res, msg = advance(dt, target, 0)
    if not ok:
        _restore(rod, saved)
        return StepReport(StepStatus.FAILED, total_iters[0], deepest[0], res,
                          f"{label} failed after {settings.max_cuts} step cuts (dt down to "
                          f"{dt / 2 ** settings.max_cuts:.3g} s): {msg}; residual {res:.3g} N")
    return StepReport(StepStatus.CONVERGED, total_iters[0], deepest[0], res, "")


def _save(rod):
    return {k: getattr(rod, k).copy() for k in ("x", "theta", "v", "omega", "d1", "d2", "tangent", "ref_twist")}


def _restore(rod, saved):
    for k, v in saved.items():
        setattr(rod, k, v)


def solve_static(rod: Rod, *, constraints: Constraints, env: Environment, settings: NewtonSettings,
                 loads: Loads | None = None, load_steps: int = 1, continue_rest_curvature: bool = False) -> StepReport:
    """Static equilibrium grad E = f_ext by Newton with load continuation (load_steps increments of the
    loads and gravity, and of the rest curvatures if continue_rest_curvature) and a backtracking line
    search on the residual. Gravity is env.gravity (Environment's default is 9.81 m/s^2: pass
    Environment(gravity=0.0) for none). Velocities are set to zero; when converged, StepReport.reactions holds
    the constraints' :class:`Reactions`."""
    k1_full, k2_full = rod.kappa1_rest.copy(), rod.kappa2_rest.copy()
    try:
        rep = _solve_static(rod, constraints, env, settings, loads, load_steps,
                            (k1_full, k2_full) if continue_rest_curvature else None)
    finally:
        rod.kappa1_rest, rod.kappa2_rest = k1_full, k2_full
    if rep.status is StepStatus.CONVERGED:
        rep.reactions = reactions(rod, constraints=constraints, env=env, loads=loads, twist=settings.twist)
    return rep


def _step_cap(dq, free, *, cap_x: float, cap_theta: float) -> float:
    """Largest factor <= 1 that keeps every nodal displacement below cap_x [m] and every angle change
    below cap_theta [rad] for the step dq over the free DOFs."""
    is_theta = (free % 4) == 3
    dx = np.abs(dq[~is_theta]).max(initial=0.0)
    dth = np.abs(dq[is_theta]).max(initial=0.0)
    f = 1.0
    if dx > cap_x:
        f = min(f, cap_x / dx)
    if dth > cap_theta:
        f = min(f, cap_theta / dth)
    return f


def _solve_static(rod, constraints, env, settings, loads, load_steps, rest_full):
    loads = loads or Loads()
    fixed = constraints.fixed.copy()
    if not settings.twist:
        fixed[3::4] = True
    target = constraints.value.copy()
    if not settings.twist:
        target[3::4] = np.where(constraints.fixed[3::4], target[3::4], rod.theta)
    GJ = rod.material.GJ if settings.twist else 0.0
    tol = max(settings.force_tol, roundoff_force_floor(rod))
    total = 0
    res = np.inf
    q_start = rod.q()
    for ls in range(1, load_steps + 1):
        lam = ls / load_steps
        if rest_full is not None:
            rod.kappa1_rest, rod.kappa2_rest = lam * rest_full[0], lam * rest_full[1]
        w = _Work(rod, fixed)
        q = rod.q()
        q[fixed] = q_start[fixed] + lam * (target[fixed] - q_start[fixed])
        env_l = Environment(gravity=env.gravity * lam, damping=0.0)
        fext = loads.vector(rod, env_l, scale=lam)

        def resid(qq, hess):
            _evaluate(rod, qq, w, GJ, hess, loads, lam)
            r = (w.grad - fext)[w.free]
            return r, float(np.max(np.abs(r * w.scale_free))) if r.size else 0.0

        def potential(qq):
            _evaluate(rod, qq, w, GJ, False, loads, lam)
            return float(np.sum(w.en) - fext @ qq)

        r, res = resid(q, True)
        converged = res < tol
        it = 0
        while not converged and it < settings.max_iter:
            it += 1
            try:
                dq = _solve_band(w, -r)
            except (np.linalg.LinAlgError, ValueError) as exc:
                return StepReport(StepStatus.FAILED, total + it, 0, res, f"singular stiffness matrix ({exc})")
            # Trust region: a Newton step of a soft (bending-dominated) rod from a far-off state can predict
            # displacements many times the rod length (the linear cantilever sag qL^4/8EI), which no line
            # search along it recovers from. Cap the largest nodal displacement at half the shortest edge
            # and the largest angle change at 0.5 rad; near the solution the cap is inactive (full Newton).
            # Merit: the total potential energy (Armijo) when the loads are conservative and dq descends,
            # else the largest residual force.
            alpha = min(1.0, _step_cap(dq, w.free, cap_x=0.5 * float(np.min(rod.l_rest)), cap_theta=0.5))
            slope = float(r @ dq)
            use_energy = not (loads is not None and loads.moments) and slope < 0
            if use_energy:
                pot0 = potential(q)
            for _ in range(12):
                qt = q.copy()
                qt[w.free] += alpha * dq
                rt, rest = resid(qt, False)
                if use_energy:
                    pot = float(np.sum(w.en) - fext @ qt)
                    if np.isfinite(pot) and np.isfinite(rest) and pot <= pot0 + 1e-4 * alpha * slope:
                        break
                elif np.isfinite(rest) and rest < res * (1 - 1e-4 * alpha) + 1e-300:
                    break
                alpha *= 0.5
            q = qt
            r, res = resid(q, True)
            converged = res < tol
        total += it
        if not converged:
            return StepReport(StepStatus.FAILED, total, 0, res,
                              f"static Newton did not converge at load fraction {lam:.3g}; residual {res:.3g} N")
        _evaluate(rod, q, w, GJ, False, loads, lam)
        _commit(rod, q, np.zeros_like(q), w)
    return StepReport(StepStatus.CONVERGED, total, 0, res, "")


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
    """(gradient, banded Hessian over the free DOFs, free indices) at q (default: present state), with
    the reference frame transported from the present state. For tests and diagnostics."""
    fixed = np.zeros(rod.n_dofs, dtype=bool) if fixed is None else fixed
    w = _Work(rod, fixed)
    _evaluate(rod, rod.q() if q is None else q, w, rod.material.GJ if twist else 0.0, True, None, 1.0)
    return w.grad.copy(), w.ab.copy(), w.free.copy()
