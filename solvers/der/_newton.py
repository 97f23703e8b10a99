"""The compiled Newton solve of the DER (numba): one skeleton for the dynamic, quasi-static and static steps.

Every solve finds the free DOFs q_F (the constrained ones sit at their targets) with

    r(q) = a M (q - q0) - b M u0 + grad E(q) - f_ext + grad W_moments(q) = 0,

a, b >= 0 the step's weights: implicit Euler a = 1/dt^2 + c/dt, b = 1/dt (c the viscous rate); the
quasi-static step a = eta/dt^2, b = 0; statics a = b = 0. r is the gradient of the merit

    Phi(q) = E(q) - f_ext . q + a/2 sum M (q - q0)^2 - b sum M u0 (q - q0)

(the incremental potential) when there are no end moments (their potential -M phi is multi-valued).

One iteration: the Newton matrix (banded Hessian + a M on the diagonal) is factorised by a banded LDL^T
(:func:`ldlt_band`, no pivoting: the matrix is symmetric and, away from buckling, positive definite), the
update dq solves it, the update is capped (no nodal displacement above cap_x, no angle change above
cap_theta), and a backtracking line search accepts alpha dq when Phi decreases by the Armijo amount or the
largest residual decreases (halving alpha up to 12 times; the last trial is taken). An iterate is converged
when its largest residual (torques times theta_scale) is below tol, after at least min_updates updates.

NumPy references: :func:`solvers.der.reference.ldlt_band_solve` and
``tests/der_reference_newton.py`` (the same iteration in NumPy/scipy); the tests compare them.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._kernels import BAND, assemble, update_frames

# status codes of newton_solve
CONVERGED = 0
NONFINITE_RESIDUAL = 1
SINGULAR = 2
NONFINITE_UPDATE = 3
STAGNATED = 4
MAX_ITER = 5
LINE_SEARCH_STEPS = 12
DYNAMIC_CHORD_RATIO = 1e4  # implicit Euler: the first update from the predictor takes the residual from
# ~1e5 tol to 1e2-1e4 tol (measured on belt-meander), so the second reuses the first Newton matrix
HESSIAN_FIRST_RATIO = 1e3  # an iterate whose predecessor's residual was above this times tol gets its Hessian
# with its gradient (it is unlikely to be accepted); otherwise the gradient first, the Hessian only if needed


@njit(cache=True)
def ldlt_band(ab, n, W, D):
    """Banded LDL^T (no pivoting) of the symmetric matrix A whose lower band is ab[BAND + k, j] = A[j + k, j]
    (k = 0..BAND; the layout :func:`solvers.der._kernels.assemble` writes), n its size. Right-looking, on the
    working copy W (n, BAND + 1), W[j, k] = A[j + k, j]; on return W[j, k] = L[j + k, j] (k >= 1) and D (n,)
    the pivots. Returns False on a zero or non-finite pivot."""
    for j in range(n):
        for k in range(BAND + 1):
            W[j, k] = ab[BAND + k, j]
    for j in range(n):
        d = W[j, 0]
        if d == 0.0 or not np.isfinite(d):
            return False
        D[j] = d
        kmax = BAND if j + BAND < n else n - 1 - j
        for k in range(1, kmax + 1):
            ck = W[j, k] / d
            for m in range(1, k + 1):
                W[j + m, k - m] -= ck * W[j, m]
        for k in range(1, kmax + 1):
            W[j, k] /= d
    return True


@njit(cache=True)
def ldlt_band_solve(W, D, n, rhs, out):
    """out = A^{-1} rhs with the factors of :func:`ldlt_band` (rhs and out (n,), may be the same array)."""
    for i in range(n):
        out[i] = rhs[i]
    for j in range(n):
        kmax = BAND if j + BAND < n else n - 1 - j
        y = out[j]
        for k in range(1, kmax + 1):
            out[j + k] -= W[j, k] * y
    for j in range(n):
        out[j] /= D[j]
    for j in range(n - 1, -1, -1):
        kmax = BAND if j + BAND < n else n - 1 - j
        s = out[j]
        for k in range(1, kmax + 1):
            s -= W[j, k] * out[j + k]
        out[j] = s


@njit(cache=True)
def end_moments(x, edges, axes, moments, scale, grad, ab, pos, want_hessian):
    """Add the planar end moments: moment moments[k] * scale [N m] about the unit axes[k] (3,) on edge
    edges[k], potential -M phi (phi the edge's angle in the plane normal to the axis), to grad (n_dofs,) and,
    if want_hessian, to the lower band of ab over the free DOFs (pos: compressed index, -1 if fixed)."""
    H = np.empty((3, 3))
    for k in range(edges.size):
        j = edges[k]
        a = axes[k]
        e0 = x[j + 1, 0] - x[j, 0]
        e1 = x[j + 1, 1] - x[j, 1]
        e2 = x[j + 1, 2] - x[j, 2]
        ea = e0 * a[0] + e1 * a[1] + e2 * a[2]
        p0 = e0 - ea * a[0]
        p1 = e1 - ea * a[1]
        p2 = e2 - ea * a[2]
        r2 = p0 * p0 + p1 * p1 + p2 * p2
        ax0 = a[1] * e2 - a[2] * e1
        ax1 = a[2] * e0 - a[0] * e2
        ax2 = a[0] * e1 - a[1] * e0
        M = moments[k] * scale
        axv = (ax0, ax1, ax2)
        pv = (p0, p1, p2)
        for c in range(3):
            g = axv[c] / r2
            grad[4 * j + c] += M * g
            grad[4 * j + 4 + c] -= M * g
        if not want_hessian:
            continue
        # d(a x e / r2)/de = [a]_x / r2 - 2 (a x e) p^T / r2^2
        H[0, 0] = 0.0
        H[0, 1] = -a[2]
        H[0, 2] = a[1]
        H[1, 0] = a[2]
        H[1, 1] = 0.0
        H[1, 2] = -a[0]
        H[2, 0] = -a[1]
        H[2, 1] = a[0]
        H[2, 2] = 0.0
        for r in range(3):
            for c in range(3):
                H[r, c] = H[r, c] / r2 - 2.0 * axv[r] * pv[c] / (r2 * r2)
        for r in range(3):
            for c in range(3):
                for (ir, ic, sg) in ((4 * j + r, 4 * j + c, -1.0), (4 * j + 4 + r, 4 * j + 4 + c, -1.0),
                                     (4 * j + r, 4 * j + 4 + c, 1.0), (4 * j + 4 + r, 4 * j + c, 1.0)):
                    pa = pos[ir]
                    pb = pos[ic]
                    if pa >= 0 and pb >= 0 and pb <= pa:  # the lower band only
                        ab[BAND + pa - pb, pb] += sg * M * H[r, c]


@njit(cache=True)
def evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, m_edges, m_axes, m_vals,
             m_scale, x, theta, d1, d2, t, rt, grad, ab, en, want_hessian, skip_fixed):
    """Frames transported from (d1_old, t_old, rt_old) to q, then the elastic energies en (3,), gradient
    grad (n_dofs,) and (if want_hessian) the lower band of the banded Hessian ab over the free DOFs, end
    moments included. x (n_nodes, 3) and theta (n_edges,) receive q's positions and angles. skip_fixed: as
    in :func:`solvers.der._kernels.assemble`."""
    n = x.shape[0]
    for i in range(n):
        for k in range(3):
            x[i, k] = q[4 * i + k]
    for j in range(n - 1):
        theta[j] = q[4 * j + 3]
    update_frames(x, d1_old, t_old, rt_old, d1, d2, t, rt)
    assemble(x, theta, d1, d2, rt, t_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, grad, ab, en, want_hessian,
             skip_fixed)
    if m_edges.size:
        end_moments(x, m_edges, m_axes, m_vals, m_scale, grad, ab, pos, want_hessian)


@njit(cache=True)
def _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf):
    """rf over the free DOFs and its largest scaled entry (NaN if any entry is NaN)."""
    res = 0.0
    for k in range(free.size):
        i = free[k]
        r = a * M[k] * (q[i] - q0[i]) - b * M[k] * u0[i] + grad[i] - fext[i]
        rf[k] = r
        v = abs(r * sf[k])
        if np.isnan(v):
            res = np.nan
        elif v > res:
            res = v
    return res


@njit(cache=True)
def _merit(q, q0, u0, free, M, a, b, fext, en):
    phi = en[0] + en[1] + en[2]
    for k in range(free.size):
        i = free[k]
        d = q[i] - q0[i]
        phi += -fext[i] * q[i] + 0.5 * a * M[k] * d * d - b * M[k] * u0[i] * d
    return phi


@njit(cache=True)
def newton_solve(q, q0, u0, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, free, is_theta,
                 mass, a, b, fext, m_edges, m_axes, m_vals, m_scale, force_tol, max_iter, min_updates, cap_theta,
                 chord_ratio, x, theta, d1, d2, t, rt, grad, ab, en, rf, dq, qt, L, D, M, sf):
    """Newton for r(q) = 0 (module docstring) from q (n_dofs,), modified in place, constrained DOFs already at
    their targets. free (n_free,) the free DOFs, pos (n_dofs,) their compressed index (-1 if fixed), is_theta
    (n_free,) bool, mass (n_dofs,) [kg, kg m^2]. The tolerance is force_tol [N], raised to the roundoff floor
    1e3 eps (EA / min l_rest) (max |x0| + rod length) (finer meshes could never converge below it); torques
    enter the residual divided by the mean rest edge length; the cap on nodal displacements is half the
    shortest rest edge. x .. en: work arrays of :func:`evaluate`, holding the state at q on return; rf, dq,
    M, sf (n_free,), qt (n_dofs,), L (n_free, BAND + 1), D (n_free,) scratch (L, D: the factors).
    chord_ratio [-] >= 0: an iterate whose residual is below chord_ratio tol is updated with the Newton matrix
    already factorised in this solve (a chord step: no new Hessian), kept only if it lowers the largest
    residual (else a fresh Newton step from the same iterate); trial iterates then get their gradient alone.
    chord_ratio = 0: full Newton, a Hessian with the gradient at every trial iterate whose predecessor's
    residual was above HESSIAN_FIRST_RATIO tol.
    Returns (status, updates, residual): status one of CONVERGED, NONFINITE_RESIDUAL, SINGULAR,
    NONFINITE_UPDATE, STAGNATED, MAX_ITER; updates the Newton updates taken; residual the last largest
    scaled residual. With moments (m_edges non-empty) the line search uses the residual only."""
    nf = free.size
    use_energy = m_edges.size == 0
    lmin = l_rest[0]
    ltot = 0.0
    for j in range(l_rest.size):
        ltot += l_rest[j]
        if l_rest[j] < lmin:
            lmin = l_rest[j]
    xmax = 0.0
    for i in range(q0.size):
        if i % 4 != 3 and abs(q0[i]) > xmax:
            xmax = abs(q0[i])
    tol = max(force_tol, 1e3 * np.finfo(np.float64).eps * EA / lmin * (xmax + ltot))
    cap_x = 0.5 * lmin
    theta_scale = l_rest.size / ltot
    for k in range(nf):
        M[k] = mass[free[k]]
        sf[k] = theta_scale if is_theta[k] else 1.0
    evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, m_edges, m_axes, m_vals,
             m_scale, x, theta, d1, d2, t, rt, grad, ab, en, True, True)
    res = _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf)
    phi = _merit(q, q0, u0, free, M, a, b, fext, en)
    has_hessian = True
    factored = False
    updates = 0
    while True:
        if not np.isfinite(res):
            return NONFINITE_RESIDUAL, updates, res
        if res < tol and updates >= min_updates:
            return CONVERGED, updates, res
        if updates >= max_iter:
            return MAX_ITER, updates, res
        chord = factored and not has_hessian and res < chord_ratio * tol
        if not chord:
            if not has_hessian:
                evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, m_edges, m_axes,
                         m_vals, m_scale, x, theta, d1, d2, t, rt, grad, ab, en, True, True)
                res = _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf)
            for k in range(nf):
                ab[BAND, k] += a * M[k]
            if not ldlt_band(ab, nf, L, D):
                return SINGULAR, updates, res
            factored = True
        for k in range(nf):
            dq[k] = -rf[k]
        ldlt_band_solve(L, D, nf, dq, dq)
        updates += 1
        # displacement cap, then the line search along alpha dq
        dx = 0.0
        dth = 0.0
        slope = 0.0
        for k in range(nf):
            v = abs(dq[k])
            if not np.isfinite(v):
                return NONFINITE_UPDATE, updates, res
            if is_theta[k]:
                if v > dth:
                    dth = v
            elif v > dx:
                dx = v
            slope += rf[k] * dq[k]
        alpha = 1.0
        if dx > cap_x:
            alpha = min(alpha, cap_x / dx)
        if dth > cap_theta:
            alpha = min(alpha, cap_theta / dth)
        descent = use_energy and slope < 0.0
        want_h = chord_ratio == 0.0 and res > HESSIAN_FIRST_RATIO * tol
        res_t = res
        phi_t = phi
        accepted = False
        for ls in range(1 if chord else LINE_SEARCH_STEPS):
            for i in range(q.size):
                qt[i] = q[i]
            for k in range(nf):
                qt[free[k]] += alpha * dq[k]
            evaluate(qt, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, EA, EI, GJ, pos, m_edges, m_axes,
                     m_vals, m_scale, x, theta, d1, d2, t, rt, grad, ab, en, want_h, True)
            res_t = _residual(qt, q0, u0, free, M, a, b, grad, fext, sf, rf)
            phi_t = _merit(qt, q0, u0, free, M, a, b, fext, en)
            if np.isfinite(res_t) and np.isfinite(phi_t):
                if res_t < res * (1.0 - 1e-4 * alpha) + 1e-300:
                    accepted = True
                    break
                if descent and phi_t <= phi + 1e-4 * alpha * slope:
                    accepted = True
                    break
            if ls < LINE_SEARCH_STEPS - 1:
                alpha *= 0.5
        if chord and not accepted:  # the earlier matrix did not help: a fresh Newton step from q
            updates -= 1
            factored = False
            has_hessian = False
            continue
        # stagnation: the update is below roundoff of q
        dqmax = 0.0
        qmax = 0.0
        for i in range(q.size):
            v = abs(qt[i] - q[i])
            if v > dqmax:
                dqmax = v
            q[i] = qt[i]
            if not np.isfinite(q[i]):
                return NONFINITE_UPDATE, updates, res_t
            v = abs(q[i])
            if v > qmax:
                qmax = v
        res = res_t
        phi = phi_t
        has_hessian = want_h
        if dqmax < 1e-14 * (1.0 + qmax):
            if np.isfinite(res) and res < tol and updates >= min_updates:
                return CONVERGED, updates, res
            return STAGNATED, updates, res
