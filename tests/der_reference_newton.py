"""Reference Newton loop of the DER implicit-Euler step, for the equivalence tests (not used by the solver).

The straightforward form of one step: the NumPy residual, a Hessian at every iterate, scipy's banded LU
(``scipy.linalg.solve_banded``) and the displacement cap of :func:`solvers.der.stepper._step_cap`. Same
signature and return value as ``solvers.der.stepper._newton_dynamic``, so a test can swap it in.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from solvers.der import _kernels as K
from solvers.der import stepper as S
from solvers.der.rod import Rod


class _Work:
    """Scratch arrays of one step (allocated per call)."""

    def __init__(self, rod: Rod, fixed: np.ndarray):
        ne = rod.n_edges
        self.d1 = np.empty((ne, 3))
        self.d2 = np.empty((ne, 3))
        self.t = np.empty((ne, 3))
        self.rt = np.empty(rod.n_nodes)
        self.grad = np.empty(rod.n_dofs)
        self.en = np.empty(3)
        self.pos = S._positions_map(fixed)
        self.free = np.flatnonzero(~fixed)
        self.ab = np.empty((2 * K.BAND + 1, self.free.size))
        self.scale = np.ones(rod.n_dofs)
        self.scale[3::4] = 1.0 / float(np.mean(rod.l_rest))  # torques -> forces for the convergence test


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


def newton_dynamic(rod, q0, u0, fixed, target, dt, env, settings, loads, fext):
    """One implicit-Euler step from (q0, u0) without cutting. Returns (ok, q, iters, residual, info): info is
    the work space evaluated at q when ok, else a message."""
    w = _Work(rod, fixed)
    GJ = rod.material.GJ if settings.twist else 0.0
    M = rod.mass
    c = env.damping
    diag = (M / dt ** 2 + c * M / dt)[w.free]
    tol = max(settings.force_tol, S.roundoff_force_floor(rod))
    q = q0 + dt * u0
    q[fixed] = target[fixed]

    def residual():
        r = M * (q - q0 - dt * u0) / dt ** 2 + c * M * (q - q0) / dt + w.grad - fext
        rf = r[w.free]
        return rf, (float(np.max(np.abs(rf * w.scale[w.free]))) if rf.size else 0.0)

    for it in range(1, settings.max_iter + 1):
        _evaluate(rod, q, w, GJ, True, loads, 1.0)
        rf, res = residual()
        if not np.isfinite(res):
            return False, q, it, res, "non-finite residual"
        if res < tol and it > 1:
            return True, q, it, res, w
        w.ab[K.BAND] += diag
        try:
            dq = solve_banded((K.BAND, K.BAND), w.ab, -rf, overwrite_ab=True, check_finite=False)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return False, q, it, res, f"singular Newton matrix ({exc})"
        dq *= S._step_cap(dq, w.free, cap_x=0.5 * float(np.min(rod.l_rest)), cap_theta=0.5)
        q[w.free] += dq
        if not np.all(np.isfinite(q)):
            return False, q, it, res, "non-finite update"
        if np.max(np.abs(dq)) < 1e-14 * (1.0 + np.max(np.abs(q))):
            _evaluate(rod, q, w, GJ, False, loads, 1.0)
            rf, res = residual()
            return res < tol, q, it, res, w if res < tol else "stagnated"
    _evaluate(rod, q, w, GJ, False, loads, 1.0)
    rf, res = residual()
    if res < tol:
        return True, q, settings.max_iter, res, w
    return False, q, settings.max_iter, res, f"no convergence in {settings.max_iter} Newton iterations"
