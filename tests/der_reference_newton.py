"""Reference of the DER's compiled Newton solve (solvers.der._kernels.newton_solve), for the equivalence tests.

The same iteration written with NumPy: the kernels' assembly (checked against solvers.der.reference in
tests/test_der_kernels.py), end moments by solvers.der.reference.end_moment, scipy's banded LU
(``scipy.linalg.solve_banded``) in place of the banded LDL^T, the displacement cap and the backtracking line
search in NumPy, the Hessian assembled at every evaluation; chord steps (the solve's last Newton matrix
reused below chord_ratio tol, a fresh one after a chord step that left more than K.CHORD_REFRESH_RATIO of the
residual) as the kernel takes them. Same signature and return value as
``solvers.der.stepper.newton``, so a test can swap it in.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from solvers.der import _kernels as K
from solvers.der import reference as R
from solvers.der import stepper as S
from solvers.der.rod import Rod


def _evaluate(rod, q, w, GJ, loads, scale, kv=None):
    x, theta = Rod.split(q)
    K.update_frames(x, rod.d1, rod.tangent, rod.ref_twist, w.d1, w.d2, w.t, w.rt)
    m = rod.material
    k1r, k2r, twr, kre, kf = ((rod.kappa1_rest, rod.kappa2_rest, rod.twist_rest, rod.bending_rest(), 1.0)
                              if kv is None else kv)
    K.assemble(x, theta, w.d1, w.d2, w.rt, rod.tangent, rod.l_rest, rod.l_vor, k1r, k2r, twr, kre, m.EA, m.EI * kf,
               GJ * kf, w.pos, w.grad, w.ab, w.en, np.empty((rod.n_edges, 3)), True)
    for mo in (loads.moments if loads is not None else []):
        g, H = R.end_moment(x, mo.edge, mo.axis, mo.moment * scale)
        w.grad += g
        Hf = H[np.ix_(w.free, w.free)]
        for d in range(-K.BAND, 1):  # the lower band, as the kernels write it
            idx = np.arange(max(0, -d), min(w.free.size, w.free.size - d))
            w.ab[K.BAND - d, idx + d] += Hf[idx, idx + d]


def newton(rod, q, q0, u0, fixed, a, b, fext, settings, loads=None, scale=1.0, min_updates=0, chord_ratio=0.0,
           kv=None):
    w = S._Work(rod, fixed)
    matrix = None
    free = w.free
    GJ = rod.material.GJ if settings.twist else 0.0
    tol = max(settings.force_tol, S.roundoff_force_floor(rod, a))
    M = rod.mass[free]
    sf = w.scale_free(rod)
    cap_x = 0.5 * float(np.min(rod.l_rest))
    use_energy = not (loads is not None and loads.moments)
    q = np.array(q, dtype=float)

    Mall = rod.mass

    def state(qq):
        _evaluate(rod, qq, w, GJ, loads, scale, kv)
        d = qq[free] - q0[free]
        # the angles' non-elastic forces act on the material frame (angle theta - psi(x)): J^T on them
        x = Rod.split(qq)[0]
        th = np.arange(rod.n_edges) * 4 + 3
        n_e = a * Mall[th] * (qq[th] - q0[th]) - b * Mall[th] * u0[th] - fext[th]
        extra = np.zeros(qq.size)
        for e in range(rod.n_edges):
            om = R.holonomy(x[e + 1] - x[e], rod.tangent[e])[0]
            extra[4 * e:4 * e + 3] -= R.HOLONOMY_SIGN * n_e[e] * om
            extra[4 * e + 4:4 * e + 7] += R.HOLONOMY_SIGN * n_e[e] * om
        r = a * M * d - b * M * u0[free] + w.grad[free] - fext[free] + extra[free]
        res = float(np.max(np.abs(r * sf))) if r.size else 0.0
        phi = float(np.sum(w.en) - fext[free] @ qq[free] + 0.5 * a * np.sum(M * d * d)
                    - b * np.sum(M * u0[free] * d))
        return r, res, phi

    r, res, phi = state(q)
    updates = 0
    stale = False  # the last chord step left more than K.CHORD_REFRESH_RATIO of the residual
    while True:
        if not np.isfinite(res):
            return False, q, updates, res, "non-finite residual"
        if res < tol and updates >= min_updates:
            return True, q, updates, res, w
        if updates >= settings.max_iter:
            return False, q, updates, res, f"no convergence in {settings.max_iter} Newton iterations"
        chord = matrix is not None and res < chord_ratio * tol and not stale
        if not chord:
            _evaluate(rod, q, w, GJ, loads, scale, kv)  # the Hessian at q
            matrix = w.ab.copy()
            K.mirror_band(matrix)
            matrix[K.BAND] += a * M
        dq = solve_banded((K.BAND, K.BAND), matrix, -r)
        updates += 1
        dx = np.abs(dq[~w.is_theta]).max(initial=0.0)
        dth = np.abs(dq[w.is_theta]).max(initial=0.0)
        alpha = min(1.0, cap_x / dx if dx > cap_x else 1.0, 0.5 / dth if dth > 0.5 else 1.0)
        slope = float(r @ dq)
        descent = use_energy and slope < 0
        accepted = False
        for ls in range(1 if chord else K.LINE_SEARCH_STEPS):
            qt = q.copy()
            qt[free] += alpha * dq
            rt, rest, phit = state(qt)
            if np.isfinite(rest) and np.isfinite(phit) and (
                    rest < res * (1 - 1e-4 * alpha) + 1e-300 or (descent and phit <= phi + 1e-4 * alpha * slope)):
                accepted = True
                break
            if ls < K.LINE_SEARCH_STEPS - 1:
                alpha *= 0.5
        if chord and not accepted:  # a fresh Newton step from q
            updates -= 1
            matrix = None
            r, res, phi = state(q)
            continue
        stale = chord and rest > K.CHORD_REFRESH_RATIO * res
        stagnated = np.max(np.abs(qt - q)) < 1e-14 * (1.0 + np.max(np.abs(qt)))
        q, r, res, phi = qt, rt, rest, phit
        if not np.all(np.isfinite(q)):
            return False, q, updates, res, "non-finite update"
        if stagnated:
            ok = bool(res < tol and updates >= min_updates)
            return ok, q, updates, res, w if ok else "stagnated"
