"""numba kernels of the DER solver: frames, energies, gradient and banded Hessian.

All arrays are contiguous float64 (int64 for index maps). Shapes: x (n_nodes, 3), theta (n_edges,),
d1/d2/tangent (n_edges, 3), per-node quantities (n_nodes,) with the value at interior node i
(i = 1..n_nodes-2) describing the joint between edges i-1 and i.

Degree-of-freedom layout of the generalised coordinate q (size 4*n_nodes - 1):
    q[4i:4i+3] = x_i,   q[4j+3] = theta_j.
A bending/twisting stencil at interior node i touches q[4i-4 : 4i+7] (11 contiguous DOFs), so the
Hessian is banded with 10 sub- and 10 super-diagonals.

The NumPy references of every kernel are in :mod:`solvers.der.reference` (and of the Newton solve in
tests/der_reference_newton.py); the tests compare them. The Newton solve (:func:`newton_solve`) is at the end.
"""
from __future__ import annotations

import numpy as np
from numba import njit

BAND = 10  # half-bandwidth of the Hessian in the DOF layout above
# The small per-edge and per-joint helpers are inlined (inline="always", numba's IR inlining) into their callers:
# measured on belt-meander, 15-20 % less time per gradient and Hessian evaluation than calls (array views passed
# as arguments are reference counted at every call).


@njit(cache=True, inline="always")
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _transport(u, t1, t2):
    """Parallel transport of u from unit tangent t1 to unit tangent t2."""
    b = _cross(t1, t2)
    nb = np.sqrt(_dot(b, b))
    if nb < 1e-14:
        return u.copy()
    b = b / nb
    n1 = _cross(b, t1)
    n2 = _cross(b, t2)
    a = _dot(u, t1)
    c = _dot(u, n1)
    d = _dot(u, b)
    return a * t2 + c * n2 + d * b


@njit(cache=True, inline="always")
def _transport_into(u, t1, t2, out):
    """out = parallel transport of u (3,) from unit t1 to unit t2 (no allocation)."""
    b0 = t1[1] * t2[2] - t1[2] * t2[1]
    b1 = t1[2] * t2[0] - t1[0] * t2[2]
    b2 = t1[0] * t2[1] - t1[1] * t2[0]
    nb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    if nb < 1e-14:
        out[0] = u[0]
        out[1] = u[1]
        out[2] = u[2]
        return
    b0 /= nb
    b1 /= nb
    b2 /= nb
    # n1 = b x t1, n2 = b x t2
    n10 = b1 * t1[2] - b2 * t1[1]
    n11 = b2 * t1[0] - b0 * t1[2]
    n12 = b0 * t1[1] - b1 * t1[0]
    n20 = b1 * t2[2] - b2 * t2[1]
    n21 = b2 * t2[0] - b0 * t2[2]
    n22 = b0 * t2[1] - b1 * t2[0]
    a = u[0] * t1[0] + u[1] * t1[1] + u[2] * t1[2]
    c = u[0] * n10 + u[1] * n11 + u[2] * n12
    d = u[0] * b0 + u[1] * b1 + u[2] * b2
    out[0] = a * t2[0] + c * n20 + d * b0
    out[1] = a * t2[1] + c * n21 + d * b1
    out[2] = a * t2[2] + c * n22 + d * b2


@njit(cache=True)
def update_frames(x, d1_old, t_old, ref_twist_old, d1, d2, tangent, ref_twist):
    """Time-parallel transport of the reference frame from the old tangents to the tangents of x.

    Writes d1, d2 (n_edges, 3), tangent (n_edges, 3) and the reference twist (n_nodes,) [rad],
    continued from ref_twist_old so that it does not jump by 2 pi.
    """
    ne = x.shape[0] - 1
    u = np.empty(3)
    for j in range(ne):
        e0 = x[j + 1, 0] - x[j, 0]
        e1 = x[j + 1, 1] - x[j, 1]
        e2 = x[j + 1, 2] - x[j, 2]
        le = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        tangent[j, 0] = e0 / le
        tangent[j, 1] = e1 / le
        tangent[j, 2] = e2 / le
        _transport_into(d1_old[j], t_old[j], tangent[j], u)
        ut = u[0] * tangent[j, 0] + u[1] * tangent[j, 1] + u[2] * tangent[j, 2]
        for k in range(3):
            u[k] -= ut * tangent[j, k]
        nu = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        for k in range(3):
            d1[j, k] = u[k] / nu
        t = tangent[j]
        d2[j, 0] = t[1] * d1[j, 2] - t[2] * d1[j, 1]
        d2[j, 1] = t[2] * d1[j, 0] - t[0] * d1[j, 2]
        d2[j, 2] = t[0] * d1[j, 1] - t[1] * d1[j, 0]
    ref_twist[0] = 0.0
    ref_twist[ne] = 0.0
    two_pi = 2.0 * np.pi
    for i in range(1, ne):
        _transport_into(d1[i - 1], tangent[i - 1], tangent[i], u)
        t = tangent[i]
        # the signed angle phi from u to d1[i] about t, continued from ref_twist_old[i]: ang + (phi - ang) taken
        # in [-pi, pi] (the same as rotating u by ang first and adding the angle from there, without cos, sin)
        w0 = u[1] * d1[i, 2] - u[2] * d1[i, 1]
        w1 = u[2] * d1[i, 0] - u[0] * d1[i, 2]
        w2 = u[0] * d1[i, 1] - u[1] * d1[i, 0]
        phi = np.arctan2(t[0] * w0 + t[1] * w1 + t[2] * w2, u[0] * d1[i, 0] + u[1] * d1[i, 1] + u[2] * d1[i, 2])
        ang = ref_twist_old[i]
        dphi = phi - ang
        ref_twist[i] = ang + (dphi - two_pi * np.round(dphi / two_pi))


@njit(cache=True)
def material_frames(d1, d2, theta, m1, m2):
    """m1 = cos(theta) d1 + sin(theta) d2, m2 = -sin(theta) d1 + cos(theta) d2."""
    for j in range(d1.shape[0]):
        c = np.cos(theta[j])
        s = np.sin(theta[j])
        for k in range(3):
            m1[j, k] = c * d1[j, k] + s * d2[j, k]
            m2[j, k] = -s * d1[j, k] + c * d2[j, k]


@njit(cache=True, inline="always")
def _cross_into(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def _joint_tangents_into(e, f, s):
    """The joint between edges e and f (3,): writes the unit tangents te = s[0], tf = s[1], tt = (te + tf) / chi = s[2]
    and the curvature binormal kb = 2 te x tf / chi = s[3] (chi = 1 + te . tf); returns (1/|e|, 1/|f|, 1/chi).
    (Rows of s are indexed, not taken as views: numba counts a reference of every view, at a cost comparable to the
    arithmetic of a joint.)"""
    ine = 1.0 / np.sqrt(_dot(e, e))
    inf = 1.0 / np.sqrt(_dot(f, f))
    for k in range(3):
        s[0, k] = e[k] * ine
        s[1, k] = f[k] * inf
    ichi = 1.0 / (1.0 + _dot_rows(s, 0, s, 1))
    _cross_rows_into(s, 0, s, 1, s, 3)
    for k in range(3):
        s[2, k] = (s[0, k] + s[1, k]) * ichi
        s[3, k] = 2.0 * s[3, k] * ichi
    return ine, inf, ichi


@njit(cache=True, inline="always")
def _dot_rows(a, i, b, j):
    """a[i] . b[j] for rows of (n, 3) arrays (no views)."""
    return a[i, 0] * b[j, 0] + a[i, 1] * b[j, 1] + a[i, 2] * b[j, 2]


@njit(cache=True, inline="always")
def _cross_rows_into(a, i, b, j, out, k):
    """out[k] = a[i] x b[j] for rows of (n, 3) arrays (no views)."""
    out[k, 0] = a[i, 1] * b[j, 2] - a[i, 2] * b[j, 1]
    out[k, 1] = a[i, 2] * b[j, 0] - a[i, 0] * b[j, 2]
    out[k, 2] = a[i, 0] * b[j, 1] - a[i, 1] * b[j, 0]


@njit(cache=True, inline="always")
def _bend_twist_local_into(e, f, m1, m2, je, jf, g1, g2, H1, H2, gm, Hm, s, want_hessian):
    """Curvatures k1, k2 at one joint between edges je and jf = je + 1 (e, f (3,) their edge vectors, m1, m2
    (n_edges, 3) the material directors); writes their gradients g1, g2 (8,) and Hessians H1, H2 (8, 8), and
    gm (8,), Hm (8, 8), the gradient/Hessian of (reference twist + theta_f - theta_e), with respect to the local
    variables y = (e[0:3], f[0:3], theta_e, theta_f). s (18, 3) is scratch, its rows (indexed, not taken as views;
    see :func:`_joint_tangents_into`): 0 te, 1 tf, 2 tt, 3 kb, 4 td1 = (m1e + m1f) / chi, 5 td2 = (m2e + m2f) / chi,
    6 tf x td2, 7 te x td2, 8 tf x td1, 9 te x td1, 10 tf x m1e, 11 tf x m1f, 12 te x m1e, 13 te x m1f, 14 tf x m2e,
    15 tf x m2f, 16 te x m2e, 17 te x m2f (m1e = m1[je], ...). H1, H2, Hm are written only if want_hessian. The NumPy
    reference is solvers.der.reference._joint. Returns (k1, k2)."""
    ine, inf, ichi = _joint_tangents_into(e, f, s)
    for k in range(3):
        s[4, k] = (m1[je, k] + m1[jf, k]) * ichi
        s[5, k] = (m2[je, k] + m2[jf, k]) * ichi
    k1 = 0.5 * (_dot_rows(s, 3, m2, je) + _dot_rows(s, 3, m2, jf))
    k2 = -0.5 * (_dot_rows(s, 3, m1, je) + _dot_rows(s, 3, m1, jf))
    _cross_rows_into(s, 1, s, 5, s, 6)
    _cross_rows_into(s, 0, s, 5, s, 7)
    _cross_rows_into(s, 1, s, 4, s, 8)
    _cross_rows_into(s, 0, s, 4, s, 9)
    for k in range(3):
        g1[k] = (-k1 * s[2, k] + s[6, k]) * ine
        g1[3 + k] = (-k1 * s[2, k] - s[7, k]) * inf
        g2[k] = (-k2 * s[2, k] - s[8, k]) * ine
        g2[3 + k] = (-k2 * s[2, k] + s[9, k]) * inf
    kbm1e = _dot_rows(s, 3, m1, je)
    kbm1f = _dot_rows(s, 3, m1, jf)
    kbm2e = _dot_rows(s, 3, m2, je)
    kbm2f = _dot_rows(s, 3, m2, jf)
    g1[6] = -0.5 * kbm1e
    g1[7] = -0.5 * kbm1f
    g2[6] = -0.5 * kbm2e
    g2[7] = -0.5 * kbm2f
    _ref_twist_local_into(s, ine, inf, ichi, gm, Hm, want_hessian)
    if not want_hessian:
        return k1, k2
    ine2 = ine * ine
    inf2 = inf * inf
    inef = ine * inf
    q1e = k1 * ichi * ine2
    q1f = k1 * ichi * inf2
    q1x = k1 * ichi * inef
    q2e = k2 * ichi * ine2
    q2f = k2 * ichi * inf2
    q2x = k2 * ichi * inef
    for a in range(3):
        for b in range(3):
            d = 1.0 if a == b else 0.0
            ttab = s[2, a] * s[2, b]
            if a == b:
                s2 = 0.0
                s1 = 0.0
            else:
                c = 3 - a - b
                sg = 1.0 if (b - a + 3) % 3 == 1 else -1.0
                s2 = -sg * s[5, c]
                s1 = -sg * s[4, c]
            # kappa1
            H1[a, b] = (2.0 * k1 * ttab - s[6, a] * s[2, b] - s[2, a] * s[6, b]) * ine2 \
                - q1e * (d - s[0, a] * s[0, b]) + (s[3, a] * m2[je, b] + m2[je, a] * s[3, b]) * (0.25 * ine2)
            H1[3 + a, 3 + b] = (2.0 * k1 * ttab + s[7, a] * s[2, b] + s[2, a] * s[7, b]) * inf2 \
                - q1f * (d - s[1, a] * s[1, b]) + (s[3, a] * m2[jf, b] + m2[jf, a] * s[3, b]) * (0.25 * inf2)
            c1 = -q1x * (d + s[0, a] * s[1, b]) \
                + (2.0 * k1 * ttab - s[6, a] * s[2, b] + s[2, a] * s[7, b] - s2) * inef
            H1[a, 3 + b] = c1
            H1[3 + b, a] = c1
            # kappa2
            H2[a, b] = (2.0 * k2 * ttab + s[8, a] * s[2, b] + s[2, a] * s[8, b]) * ine2 \
                - q2e * (d - s[0, a] * s[0, b]) - (s[3, a] * m1[je, b] + m1[je, a] * s[3, b]) * (0.25 * ine2)
            H2[3 + a, 3 + b] = (2.0 * k2 * ttab - s[9, a] * s[2, b] - s[2, a] * s[9, b]) * inf2 \
                - q2f * (d - s[1, a] * s[1, b]) - (s[3, a] * m1[jf, b] + m1[jf, a] * s[3, b]) * (0.25 * inf2)
            c2 = -q2x * (d + s[0, a] * s[1, b]) \
                + (2.0 * k2 * ttab + s[8, a] * s[2, b] - s[2, a] * s[9, b] + s1) * inef
            H2[a, 3 + b] = c2
            H2[3 + b, a] = c2
    for r in range(6, 8):
        for cidx in range(8):
            H1[r, cidx] = 0.0
            H1[cidx, r] = 0.0
            H2[r, cidx] = 0.0
            H2[cidx, r] = 0.0
    H1[6, 6] = -0.5 * kbm2e
    H1[7, 7] = -0.5 * kbm2f
    H2[6, 6] = 0.5 * kbm1e
    H2[7, 7] = 0.5 * kbm1f
    _cross_rows_into(s, 1, m1, je, s, 10)
    _cross_rows_into(s, 1, m1, jf, s, 11)
    _cross_rows_into(s, 0, m1, je, s, 12)
    _cross_rows_into(s, 0, m1, jf, s, 13)
    _cross_rows_into(s, 1, m2, je, s, 14)
    _cross_rows_into(s, 1, m2, jf, s, 15)
    _cross_rows_into(s, 0, m2, je, s, 16)
    _cross_rows_into(s, 0, m2, jf, s, 17)
    for k in range(3):
        v = (0.5 * kbm1e * s[2, k] - s[10, k] * ichi) * ine
        H1[k, 6] = v
        H1[6, k] = v
        v = (0.5 * kbm1f * s[2, k] - s[11, k] * ichi) * ine
        H1[k, 7] = v
        H1[7, k] = v
        v = (0.5 * kbm1e * s[2, k] + s[12, k] * ichi) * inf
        H1[3 + k, 6] = v
        H1[6, 3 + k] = v
        v = (0.5 * kbm1f * s[2, k] + s[13, k] * ichi) * inf
        H1[3 + k, 7] = v
        H1[7, 3 + k] = v
        v = (0.5 * kbm2e * s[2, k] - s[14, k] * ichi) * ine
        H2[k, 6] = v
        H2[6, k] = v
        v = (0.5 * kbm2f * s[2, k] - s[15, k] * ichi) * ine
        H2[k, 7] = v
        H2[7, k] = v
        v = (0.5 * kbm2e * s[2, k] + s[16, k] * ichi) * inf
        H2[3 + k, 6] = v
        H2[6, 3 + k] = v
        v = (0.5 * kbm2f * s[2, k] + s[17, k] * ichi) * inf
        H2[3 + k, 7] = v
        H2[7, 3 + k] = v
    return k1, k2


@njit(cache=True, inline="always")
def _sandwich_into(A, p, q, out):
    """out (3, 3) = (I - p p^T) A (I - q q^T) for unit p, q (3,)."""
    for a in range(3):
        Aq = A[a, 0] * q[0] + A[a, 1] * q[1] + A[a, 2] * q[2]
        for b in range(3):
            out[a, b] = A[a, b] - Aq * q[b]
    for b in range(3):
        pA = p[0] * out[0, b] + p[1] * out[1, b] + p[2] * out[2, b]
        for a in range(3):
            out[a, b] -= p[a] * pA


@njit(cache=True, inline="always")
def _kbv_into(te, tf, ine, inf, ichi, kb, v, G, H, w, M, want_hessian):
    """phi = kb . v for a fixed vector v (3,), kb = 2 te x tf / (1 + te . tf) the joint's curvature binormal
    (te = e / |e|, tf = f / |f|, ine = 1 / |e|, inf = 1 / |f|, ichi = 1 / (1 + te . tf)); writes its gradient G (6,)
    and (if want_hessian) Hessian H (6, 6) with respect to (e, f). With N = v . (te x tf), phi = 2 N / chi:
        d phi / d te = 2 (tf x v) / chi - phi tf / chi,  d phi / d tf = 2 (v x te) / chi - phi te / chi,
    their derivatives in (te, tf), and the chain rule through te = e / |e| (d te / de = P_e / |e|, P_e = I - te te^T;
    second derivative -(te_a P_kb + te_b P_ka + te_k P_ab) / |e|^2). w (6, 3), M (4, 3, 3) scratch. Returns phi.
    The NumPy reference is solvers.der.reference.kb_dot."""
    a = w[0]
    b = w[1]
    gte = w[2]
    gtf = w[3]
    pge = w[4]
    pgf = w[5]
    _cross_into(tf, v, a)
    _cross_into(v, te, b)
    phi = _dot(kb, v)
    for k in range(3):
        gte[k] = (2.0 * a[k] - phi * tf[k]) * ichi
        gtf[k] = (2.0 * b[k] - phi * te[k]) * ichi
    ge_t = _dot(gte, te)
    gf_t = _dot(gtf, tf)
    for k in range(3):
        pge[k] = gte[k] - ge_t * te[k]
        pgf[k] = gtf[k] - gf_t * tf[k]
        G[k] = pge[k] * ine
        G[3 + k] = pgf[k] * inf
    if not want_hessian:
        return phi
    Hee = M[0]
    Hff = M[1]
    Hef = M[2]
    out = M[3]
    i2 = ichi * ichi
    for r in range(3):
        for c in range(3):
            Hee[r, c] = -2.0 * i2 * (a[r] * tf[c] + tf[r] * a[c]) + 2.0 * phi * i2 * tf[r] * tf[c]
            Hff[r, c] = -2.0 * i2 * (b[r] * te[c] + te[r] * b[c]) + 2.0 * phi * i2 * te[r] * te[c]
            Hef[r, c] = -2.0 * i2 * (a[r] * te[c] + tf[r] * b[c]) + 2.0 * phi * i2 * tf[r] * te[c]
        Hef[r, r] -= phi * ichi
    # -2 [v]_x / chi (the derivative of tf x v in tf)
    Hef[0, 1] += 2.0 * ichi * v[2]
    Hef[0, 2] -= 2.0 * ichi * v[1]
    Hef[1, 0] -= 2.0 * ichi * v[2]
    Hef[1, 2] += 2.0 * ichi * v[0]
    Hef[2, 0] += 2.0 * ichi * v[1]
    Hef[2, 1] -= 2.0 * ichi * v[0]
    ine2 = ine * ine
    inf2 = inf * inf
    _sandwich_into(Hee, te, te, out)
    for r in range(3):
        for c in range(3):
            d = 1.0 if r == c else 0.0
            H[r, c] = (out[r, c] - (te[r] * pge[c] + pge[r] * te[c] + ge_t * (d - te[r] * te[c]))) * ine2
    _sandwich_into(Hff, tf, tf, out)
    for r in range(3):
        for c in range(3):
            d = 1.0 if r == c else 0.0
            H[3 + r, 3 + c] = (out[r, c] - (tf[r] * pgf[c] + pgf[r] * tf[c] + gf_t * (d - tf[r] * tf[c]))) * inf2
    _sandwich_into(Hef, te, tf, out)
    for r in range(3):
        for c in range(3):
            H[r, 3 + c] = out[r, c] * ine * inf
            H[3 + c, r] = H[r, 3 + c]
    return phi


@njit(cache=True, inline="always")
def _bend_edges_local_into(e, f, m1e, m2e, m1f, m2f, A, gA, HA, gm, Hm, G6, H6, w, M, s, want_hessian):
    """The per-edge material curvatures of one joint (Bergou et al. 2008), A (4,) = (kb . m2e, -kb . m1e, kb . m2f,
    -kb . m1f), each edge's own directors against the joint's curvature binormal kb, with their gradients gA (4, 8)
    and (if want_hessian) Hessians HA (4, 8, 8) with respect to y = (e, f, theta_e, theta_f), the directors carried
    with their edge by parallel transport (the standard-frame derivatives; the holonomy terms are added by _gauge),
    and gm (8,), Hm (8, 8) of the reference twist, as :func:`_bend_twist_local_into`. For a director m of edge e,
    phi(m) = kb . m has the gradient of kb . v at v = m (the frame's turn is along te, normal to kb) and the Hessian
    of kb . v plus the frame's second-order turn (m kb^T + kb m^T) / (2 |e|^2) in the e-e block; d m1 / d theta = m2,
    d m2 / d theta = -m1. G6 (6,), H6 (6, 6), w (6, 3), M (4, 3, 3) scratch; s (18, 3) scratch of
    :func:`_bend_twist_local_into`. The NumPy reference is solvers.der.reference.joint_edges."""
    ine, inf, ichi = _joint_tangents_into(e, f, s)
    te = s[0]
    tf = s[1]
    tt = s[2]
    kb = s[3]
    for r in range(4):
        for c in range(8):
            gA[r, c] = 0.0
    if want_hessian:
        for r in range(4):
            for c in range(8):
                for d in range(8):
                    HA[r, c, d] = 0.0
    for side in range(2):
        m1 = m1e if side == 0 else m1f
        m2 = m2e if side == 0 else m2f
        col = 6 + side        # theta of this edge
        off = 3 * side        # its edge vector in (e, f)
        il2 = ine * ine if side == 0 else inf * inf
        r1 = 2 * side         # the row of kb . m2
        r2 = r1 + 1           # the row of -kb . m1
        # -kb . m1: gradient in (e, f) and d/d theta of kb . m2
        p1 = _kbv_into(te, tf, ine, inf, ichi, kb, m1, G6, H6, w, M, want_hessian)
        for c in range(6):
            gA[r2, c] = -G6[c]
            if want_hessian:
                HA[r1, col, c] = -G6[c]
                HA[r1, c, col] = -G6[c]
                for d in range(6):
                    HA[r2, c, d] = -H6[c, d]
        if want_hessian:
            for a in range(3):
                for b in range(3):
                    HA[r2, off + a, off + b] -= 0.5 * (m1[a] * kb[b] + kb[a] * m1[b]) * il2
        p2 = _kbv_into(te, tf, ine, inf, ichi, kb, m2, G6, H6, w, M, want_hessian)
        for c in range(6):
            gA[r1, c] = G6[c]
            if want_hessian:
                HA[r2, col, c] = -G6[c]
                HA[r2, c, col] = -G6[c]
                for d in range(6):
                    HA[r1, c, d] = H6[c, d]
        if want_hessian:
            for a in range(3):
                for b in range(3):
                    HA[r1, off + a, off + b] += 0.5 * (m2[a] * kb[b] + kb[a] * m2[b]) * il2
            HA[r1, col, col] = -p2
            HA[r2, col, col] = p1
        A[r1] = p2
        A[r2] = -p1
        gA[r1, col] = -p1
        gA[r2, col] = -p2
    _ref_twist_local_into(s, ine, inf, ichi, gm, Hm, want_hessian)


@njit(cache=True, inline="always")
def _ref_twist_local_into(s, ine, inf, ichi, gm, Hm, want_hessian):
    """Gradient gm (8,) and (if want_hessian) Hessian Hm (8, 8) of (reference twist + theta_f - theta_e) with respect
    to y = (e, f, theta_e, theta_f); te, tf, tt = (te + tf) / chi, kb are the rows 0-3 of s (3,) of
    :func:`_joint_tangents_into`, the rest as in :func:`_kbv_into`."""
    for k in range(3):
        gm[k] = 0.5 * s[3, k] * ine
        gm[3 + k] = 0.5 * s[3, k] * inf
    gm[6] = -1.0
    gm[7] = 1.0
    if not want_hessian:
        return
    ine2 = ine * ine
    inf2 = inf * inf
    inef = ine * inf
    tci = 2.0 * ichi
    for r in range(8):
        for c in range(8):
            Hm[r, c] = 0.0
    for a in range(3):
        for b in range(3):
            if a == b:
                ste = 0.0
            else:
                c = 3 - a - b
                ste = -(1.0 if (b - a + 3) % 3 == 1 else -1.0) * s[0, c]
            Hm[a, b] = -(s[3, a] * (s[0, b] + s[2, b]) + (s[0, a] + s[2, a]) * s[3, b]) * (0.25 * ine2)
            Hm[3 + a, 3 + b] = -(s[3, a] * (s[1, b] + s[2, b]) + (s[1, a] + s[2, a]) * s[3, b]) * (0.25 * inf2)
            cm = (tci * ste - s[3, a] * s[2, b]) * (0.5 * inef)
            Hm[a, 3 + b] = cm
            Hm[3 + b, a] = cm


@njit(cache=True, inline="always")
def _map_joint_sparse(g8, H8, g11, H11, tmp, want_hessian):
    """g11 = T g8 and (if want_hessian) H11 = T H8 T^T, T (11, 8) the map from the local variables
    (e, f, theta_e, theta_f) to q[4i-4 : 4i+7] (rows x_{i-1}: -e; theta_{i-1}; x_i: e - f; theta_i; x_{i+1}: f),
    written out; tmp (11, 8) scratch."""
    for k in range(3):
        g11[k] = -g8[k]
        g11[4 + k] = g8[k] - g8[3 + k]
        g11[8 + k] = g8[3 + k]
    g11[3] = g8[6]
    g11[7] = g8[7]
    if not want_hessian:
        return
    for d in range(8):
        for k in range(3):
            tmp[k, d] = -H8[k, d]
            tmp[4 + k, d] = H8[k, d] - H8[3 + k, d]
            tmp[8 + k, d] = H8[3 + k, d]
        tmp[3, d] = H8[6, d]
        tmp[7, d] = H8[7, d]
    for a in range(11):
        for k in range(3):
            H11[a, k] = -tmp[a, k]
            H11[a, 4 + k] = tmp[a, k] - tmp[a, 3 + k]
            H11[a, 8 + k] = tmp[a, 3 + k]
        H11[a, 3] = tmp[a, 6]
        H11[a, 7] = tmp[a, 7]


@njit(cache=True, inline="always")
def _add_banded(ab, pos, i0, Hl, m):
    """Add the lower triangle of the symmetric m x m local block Hl at global offset i0 into the lower band
    of ab (ab[BAND + k, j] = H[j + k, j], k >= 0, over the compressed free DOFs; see :func:`mirror_band`)."""
    p0 = pos[i0]
    if p0 >= 0 and pos[i0 + m - 1] == p0 + m - 1:  # every DOF of the block free (pos increases by one per free DOF)
        for a in range(m):
            for b in range(a + 1):
                ab[BAND + a - b, p0 + b] += Hl[a, b]
        return
    for a in range(m):
        pa = pos[i0 + a]
        if pa < 0:
            continue
        for b in range(a + 1):  # pos increases with the local index, so b <= a is the lower triangle
            pb = pos[i0 + b]
            if pb < 0:
                continue
            ab[BAND + pa - pb, pb] += Hl[a, b]


@njit(cache=True, inline="always")
def _all_fixed(pos, i0, m):
    for a in range(m):
        if pos[i0 + a] >= 0:
            return False
    return True


@njit(cache=True)
def mirror_band(ab):
    """Copy the lower band of the symmetric banded ab (2 BAND + 1, n) onto its upper band (LAPACK layout
    ab[BAND + i - j, j] = H[i, j]), for solvers that read the full band."""
    n = ab.shape[1]
    for j in range(n):
        for k in range(1, BAND + 1):
            if j + k < n:
                ab[BAND - k, j + k] = ab[BAND + k, j]


HOLONOMY_SIGN = -1.0  # E_base(x, theta) = E_x(x, theta + HOLONOMY_SIGN psi(x)), see _holonomy (sign checked by
# the finite-difference tests: the frame transported straight from the base lags the one carried through t)


@njit(cache=True)
def _holonomy(x, t_base, om, Ps, want_hessian):
    """Per edge j, the gradient om[j] (3,) and Hessian Ps[j] (3, 3) with respect to the edge vector
    e = x_{j+1} - x_j of psi_j, the angle about the tangent by which the frame transported from t_base[j]
    straight to e/|e| differs from the frame transported to the present tangent t and on from t to e/|e|
    (the holonomy of the geodesic triangle (t_base, t, e/|e|): psi = 2 atan2(N, D), N = t_base . (t x t'),
    D = 1 + t_base.t + t.t' + t'.t_base), evaluated at t' = t, where psi = 0:
        om = g / |e|, g = (t_base x t) / (1 + c), c = t_base . t;
        Ps = [P H P - (t g^T + g t^T)] / |e|^2, H = -(b s^T + s b^T) / (2 (1 + c)^2), b = t_base x t,
        s = t + t_base, P = I - t t^T.
    Returns False when every edge is at its base tangent (om = Ps = 0)."""
    any_off = False
    ne = x.shape[0] - 1
    t = np.empty(3)
    b = np.empty(3)
    Pu = np.empty(3)
    for j in range(ne):
        le = 0.0
        for k in range(3):
            t[k] = x[j + 1, k] - x[j, k]
            le += t[k] * t[k]
        le = np.sqrt(le)
        for k in range(3):
            t[k] /= le
        c = t_base[j, 0] * t[0] + t_base[j, 1] * t[1] + t_base[j, 2] * t[2]
        b[0] = t_base[j, 1] * t[2] - t_base[j, 2] * t[1]
        b[1] = t_base[j, 2] * t[0] - t_base[j, 0] * t[2]
        b[2] = t_base[j, 0] * t[1] - t_base[j, 1] * t[0]
        if b[0] == 0.0 and b[1] == 0.0 and b[2] == 0.0:
            for k in range(3):
                om[j, k] = 0.0
                for m in range(3):
                    Ps[j, k, m] = 0.0
            continue
        any_off = True
        il = 1.0 / le
        ic = 1.0 / (1.0 + c)
        for k in range(3):
            om[j, k] = b[k] * ic * il
        if want_hessian:
            for k in range(3):
                Pu[k] = t_base[j, k] - c * t[k]  # P s
            h = -0.5 * ic * ic
            for k in range(3):
                for m in range(3):
                    gk = b[k] * ic
                    gm = b[m] * ic
                    Ps[j, k, m] = (h * (b[k] * Pu[m] + Pu[k] * b[m]) - (t[k] * gm + gk * t[m])) * il * il
    return any_off


@njit(cache=True, inline="always")
def _gauge(g8, H8, om, Ps, je, jf, want_hessian):
    """Transform one joint's gradient g8 (8,) and Hessian H8 (8, 8) in its local variables y = (e, f, theta_e,
    theta_f) (in place) from the frame transported from the present tangents to the frame transported from the
    base tangents: the joint's energy is F(e, f, theta_e + s psi_e(e), theta_f + s psi_f(f)) (s = HOLONOMY_SIGN;
    om_e = om[je], Ps_e = Ps[je] (3,), (3, 3) the gradient and Hessian of psi_e in e, om_f = om[jf], Ps_f = Ps[jf]
    those of psi_f in f; rows indexed, not taken as views), so with the Jacobian
    J = I + s (u_6 [om_e, 0, 0, 0]^T + u_7 [0, om_f, 0, 0]^T)
        gradient J^T g,  Hessian J^T H J + s (g_theta_e Ps_e + g_theta_f Ps_f)  (in the e-e and f-f blocks).
    The map to the joint's 11 DOFs (:func:`_map_joint_sparse`) is linear, so transforming before it is exact."""
    s = HOLONOMY_SIGN
    ge = g8[6]
    gf = g8[7]
    if want_hessian:
        # H J: columns 0-2 get s H[:, 6] om_e, columns 3-5 get s H[:, 7] om_f
        for r in range(8):
            h6 = s * H8[r, 6]
            h7 = s * H8[r, 7]
            for k in range(3):
                H8[r, k] += h6 * om[je, k]
                H8[r, 3 + k] += h7 * om[jf, k]
        # J^T (H J): rows 0-2 get s om_e (HJ)[6, :], rows 3-5 get s om_f (HJ)[7, :]
        for c in range(8):
            a6 = s * H8[6, c]
            a7 = s * H8[7, c]
            for k in range(3):
                H8[k, c] += om[je, k] * a6
                H8[3 + k, c] += om[jf, k] * a7
        for k in range(3):
            for m in range(3):
                H8[k, m] += s * ge * Ps[je, k, m]
                H8[3 + k, 3 + m] += s * gf * Ps[jf, k, m]
    for k in range(3):
        g8[k] += s * ge * om[je, k]
        g8[3 + k] += s * gf * om[jf, k]


@njit(cache=True)
def assemble(x, theta, d1, d2, ref_twist, t_base, l_rest, l_vor, kappa1_rest, kappa2_rest, twist_rest, kre,
             EA, EI, GJ, pos, grad, ab, energies, om, want_hessian, skip_fixed=False):
    """Elastic energies, gradient (4 n_nodes - 1,) and the lower band of the banded Hessian (2*BAND+1, n_free)
    (ab[BAND + k, j] = H[j + k, j], k = 0..BAND; :func:`mirror_band` fills the upper band).

    The energy is that of q = (x, theta) with the reference frame (d1, d2) time-parallel transported from
    the base state whose unit tangents are t_base (n_edges, 3) (:func:`update_frames`), and the gradient and
    Hessian are its exact derivatives: at x off the base, the frame's transport adds the holonomy terms of
    :func:`_gauge` (they vanish at the base, where the standard DER formulas are exact). om (n_edges, 3)
    receives each edge's holonomy gradient (:func:`_holonomy`).

    l_rest (n_edges,) [m] rest edge lengths; l_vor (n_nodes,) [m] Voronoi rest lengths (interior nodes);
    kappa1_rest, kappa2_rest (n_nodes,) [-] integrated rest curvatures; twist_rest (n_nodes,) [rad].
    kre selects the bending energy: an empty (0, 4) array, the averaged-frame form of Bergou et al. 2010,
    EI/(2 l_vor) ((kappa1 - kappa1_rest)^2 + (kappa2 - kappa2_rest)^2) with kappa1 = kb . (m2^{i-1} + m2^i)/2,
    kappa2 = -kb . (m1^{i-1} + m1^i)/2; or the per-edge rest curvatures (n_nodes, 4) [-] of the per-edge form of
    Bergou et al. 2008, EI/(2 l_vor) 1/2 sum over the two edges j of (kb . m2^j - r1_j)^2 + (-kb . m1^j - r2_j)^2,
    kre[i] = (r1, r2 of edge i-1, r1, r2 of edge i) (:func:`_bend_edges_local_into`; exact under uniform twist).
    EA [N], EI, GJ [N m^2]. pos (4 n_nodes - 1,) int64: compressed index of each free DOF, -1 if fixed.
    grad and ab are overwritten (ab only if want_hessian). energies (3,) <- (stretch, bend, twist) [J].
    skip_fixed: leave out the edges and joints whose DOFs are all fixed (their gradient entries at fixed DOFs
    and their energies, constant within a solve, are then missing), and of a joint whose three nodes are fixed
    compute only its angles' entries (its gradient entries at the nodes are then missing).
    """
    n = x.shape[0]
    ne = n - 1
    grad[:] = 0.0
    if want_hessian:
        ab[:, :] = 0.0
    es = 0.0
    eb = 0.0
    et = 0.0
    m1 = np.empty((ne, 3))
    m2 = np.empty((ne, 3))
    material_frames(d1, d2, theta, m1, m2)
    # stretching
    Hs = np.zeros((7, 7))
    t = np.empty(3)
    for j in range(ne):
        if skip_fixed and _all_fixed(pos, 4 * j, 3) and _all_fixed(pos, 4 * j + 4, 3):
            continue
        le = 0.0
        for k in range(3):
            t[k] = x[j + 1, k] - x[j, k]
            le += t[k] * t[k]
        le = np.sqrt(le)
        for k in range(3):
            t[k] /= le
        strain = le / l_rest[j] - 1.0
        es += 0.5 * EA * l_rest[j] * strain * strain
        for k in range(3):
            gk = EA * strain * t[k]
            grad[4 * j + k] -= gk
            grad[4 * j + 4 + k] += gk
        if want_hessian:
            c1 = EA / l_rest[j]
            c2 = EA * strain / le
            for a in range(3):
                for b in range(3):
                    kab = (c1 - c2) * t[a] * t[b] + (c2 if a == b else 0.0)
                    Hs[a, b] = kab
                    Hs[4 + a, 4 + b] = kab
                    Hs[a, 4 + b] = -kab
                    Hs[4 + a, b] = -kab
            _add_banded(ab, pos, 4 * j, Hs, 7)
    # holonomy of the frame transport from t_base, per edge (see _gauge)
    Ps = np.empty((ne, 3, 3))
    gauge = _holonomy(x, t_base, om, Ps, want_hessian)
    # bending and twisting
    g11 = np.empty(11)
    H11 = np.empty((11, 11))
    g1 = np.empty(8)
    g2 = np.empty(8)
    gm = np.empty(8)
    g8 = np.empty(8)
    H1 = np.empty((8, 8))
    H2 = np.empty((8, 8))
    Hm = np.empty((8, 8))
    H8 = np.empty((8, 8))
    tmp = np.empty((11, 8))
    e = np.empty(3)
    f = np.empty(3)
    s = np.empty((18, 3))
    per_edge = kre.shape[0] > 0
    A4 = np.empty(4)
    dA = np.empty(4)
    gA = np.empty((4, 8))
    HA = np.empty((4, 8, 8))
    G6 = np.empty(6)
    H6 = np.empty((6, 6))
    w6 = np.empty((6, 3))
    M4 = np.empty((4, 3, 3))
    for i in range(1, ne):
        if skip_fixed and _all_fixed(pos, 4 * i - 4, 11):
            continue
        for k in range(3):
            e[k] = x[i, k] - x[i - 1, k]
            f[k] = x[i + 1, k] - x[i, k]
        ct = GJ / l_vor[i]
        mt = theta[i] - theta[i - 1] + ref_twist[i] - twist_rest[i]
        et += 0.5 * ct * mt * mt
        if skip_fixed and _all_fixed(pos, 4 * i - 4, 3) and _all_fixed(pos, 4 * i, 3) and _all_fixed(pos, 4 * i + 4, 3):
            # the joint's three nodes held: only its two angles' entries, those of the full kernels below (the
            # frames' holonomy does not touch them); d m1 / d theta = m2, d m2 / d theta = -m1
            _joint_tangents_into(e, f, s)
            kbm1e = _dot_rows(s, 3, m1, i - 1)
            kbm1f = _dot_rows(s, 3, m1, i)
            kbm2e = _dot_rows(s, 3, m2, i - 1)
            kbm2f = _dot_rows(s, 3, m2, i)
            if per_edge:
                # A = (kb.m2e, -kb.m1e, kb.m2f, -kb.m1f): d/d theta_e (-kb.m1e, -kb.m2e, 0, 0), second derivative
                # (-kb.m2e, kb.m1e, 0, 0); theta_f alike on the last two
                cb = 0.5 * EI / l_vor[i]
                dA[0] = kbm2e - kre[i, 0]
                dA[1] = -kbm1e - kre[i, 1]
                dA[2] = kbm2f - kre[i, 2]
                dA[3] = -kbm1f - kre[i, 3]
                for r in range(4):
                    eb += 0.5 * cb * dA[r] * dA[r]
                ge = cb * (dA[0] * -kbm1e + dA[1] * -kbm2e) - ct * mt
                gf = cb * (dA[2] * -kbm1f + dA[3] * -kbm2f) + ct * mt
                hee = ct + cb * (kbm1e * kbm1e - dA[0] * kbm2e) + cb * (kbm2e * kbm2e + dA[1] * kbm1e)
                hff = ct + cb * (kbm1f * kbm1f - dA[2] * kbm2f) + cb * (kbm2f * kbm2f + dA[3] * kbm1f)
                hef = -ct
            else:
                # k1 = kb.(m2e + m2f) / 2: d/d theta_e -kb.m1e / 2, second derivative -kb.m2e / 2;
                # k2 = -kb.(m1e + m1f) / 2: d/d theta_e -kb.m2e / 2, second derivative kb.m1e / 2
                cb = EI / l_vor[i]
                dk1 = 0.5 * (kbm2e + kbm2f) - kappa1_rest[i]
                dk2 = -0.5 * (kbm1e + kbm1f) - kappa2_rest[i]
                eb += 0.5 * cb * (dk1 * dk1 + dk2 * dk2)
                g1e = -0.5 * kbm1e
                g1f = -0.5 * kbm1f
                g2e = -0.5 * kbm2e
                g2f = -0.5 * kbm2f
                ge = cb * (dk1 * g1e + dk2 * g2e) - ct * mt
                gf = cb * (dk1 * g1f + dk2 * g2f) + ct * mt
                hee = cb * (g1e * g1e - dk1 * 0.5 * kbm2e + g2e * g2e + dk2 * 0.5 * kbm1e) + ct
                hff = cb * (g1f * g1f - dk1 * 0.5 * kbm2f + g2f * g2f + dk2 * 0.5 * kbm1f) + ct
                hef = cb * (g1f * g1e + g2f * g2e) - ct
            grad[4 * i - 1] += ge
            grad[4 * i + 3] += gf
            if want_hessian:
                pe = pos[4 * i - 1]
                pf = pos[4 * i + 3]
                if pe >= 0:
                    ab[BAND, pe] += hee
                if pf >= 0:
                    ab[BAND, pf] += hff
                if pe >= 0 and pf >= 0:
                    ab[BAND + pf - pe, pe] += hef
            continue
        if per_edge:
            _bend_edges_local_into(e, f, m1[i - 1], m2[i - 1], m1[i], m2[i], A4, gA, HA, gm, Hm, G6, H6, w6, M4, s,
                                   want_hessian)
            cb = 0.5 * EI / l_vor[i]     # the mean of the two edges' energies
            for r in range(4):
                dA[r] = A4[r] - kre[i, r]
                eb += 0.5 * cb * dA[r] * dA[r]
            for a in range(8):
                g8[a] = cb * (dA[0] * gA[0, a] + dA[1] * gA[1, a] + dA[2] * gA[2, a] + dA[3] * gA[3, a]) \
                    + ct * mt * gm[a]
            if want_hessian:
                for a in range(8):
                    for b in range(a + 1):
                        v = ct * (gm[a] * gm[b] + mt * Hm[a, b])
                        for r in range(4):
                            v += cb * (gA[r, a] * gA[r, b] + dA[r] * HA[r, a, b])
                        H8[a, b] = v
                        H8[b, a] = v
        else:
            k1, k2 = _bend_twist_local_into(e, f, m1, m2, i - 1, i, g1, g2, H1, H2, gm, Hm, s,
                                            want_hessian)
            cb = EI / l_vor[i]
            dk1 = k1 - kappa1_rest[i]
            dk2 = k2 - kappa2_rest[i]
            eb += 0.5 * cb * (dk1 * dk1 + dk2 * dk2)
            for a in range(8):
                g8[a] = cb * (dk1 * g1[a] + dk2 * g2[a]) + ct * mt * gm[a]
            if want_hessian:
                for a in range(8):
                    for b in range(a + 1):
                        v = cb * (g1[a] * g1[b] + dk1 * H1[a, b] + g2[a] * g2[b] + dk2 * H2[a, b]) \
                            + ct * (gm[a] * gm[b] + mt * Hm[a, b])
                        H8[a, b] = v
                        H8[b, a] = v
        if gauge and (om[i - 1, 0] != 0.0 or om[i - 1, 1] != 0.0 or om[i - 1, 2] != 0.0 or om[i, 0] != 0.0
                      or om[i, 1] != 0.0 or om[i, 2] != 0.0):
            _gauge(g8, H8, om, Ps, i - 1, i, want_hessian)
        _map_joint_sparse(g8, H8, g11, H11, tmp, want_hessian)
        for a in range(11):
            grad[4 * i - 4 + a] += g11[a]
        if want_hessian:
            _add_banded(ab, pos, 4 * i - 4, H11, 11)
    energies[0] = es
    energies[1] = eb
    energies[2] = et



@njit(cache=True)
def curvatures(x, theta, d1, d2, ref_twist, kappa1, kappa2, twist):
    """Integrated material curvatures kappa1, kappa2 [-] and twist [rad] at interior nodes (n_nodes,)."""
    n = x.shape[0]
    ne = n - 1
    m1 = np.empty((ne, 3))
    m2 = np.empty((ne, 3))
    material_frames(d1, d2, theta, m1, m2)
    kappa1[:] = 0.0
    kappa2[:] = 0.0
    twist[:] = 0.0
    for i in range(1, ne):
        e = x[i] - x[i - 1]
        f = x[i + 1] - x[i]
        te = e / np.sqrt(_dot(e, e))
        tf = f / np.sqrt(_dot(f, f))
        kb = 2.0 * _cross(te, tf) / (1.0 + _dot(te, tf))
        kappa1[i] = 0.5 * _dot(kb, m2[i - 1] + m2[i])
        kappa2[i] = -0.5 * _dot(kb, m1[i - 1] + m1[i])
        twist[i] = theta[i] - theta[i - 1] + ref_twist[i]


@njit(cache=True)
def edge_curvatures(x, theta, d1, d2, kappa):
    """Per-edge integrated material curvatures kappa (n_nodes, 4) [-] at interior nodes (zero rows at the ends):
    (kb . m2^{i-1}, -kb . m1^{i-1}, kb . m2^i, -kb . m1^i), the curvatures of the per-edge bending form."""
    n = x.shape[0]
    ne = n - 1
    m1 = np.empty((ne, 3))
    m2 = np.empty((ne, 3))
    material_frames(d1, d2, theta, m1, m2)
    kappa[:, :] = 0.0
    for i in range(1, ne):
        e = x[i] - x[i - 1]
        f = x[i + 1] - x[i]
        te = e / np.sqrt(_dot(e, e))
        tf = f / np.sqrt(_dot(f, f))
        kb = 2.0 * _cross(te, tf) / (1.0 + _dot(te, tf))
        kappa[i, 0] = _dot(kb, m2[i - 1])
        kappa[i, 1] = -_dot(kb, m1[i - 1])
        kappa[i, 2] = _dot(kb, m2[i])
        kappa[i, 3] = -_dot(kb, m1[i])


# ---------------------------------------------------------------------------------------------------------
# The compiled Newton solve: one skeleton for the dynamic, quasi-static and static steps. It lives in this
# module with the kernels it calls because numba's on-disk cache is invalidated per source file: a caller in
# another file would keep running stale copies of changed kernels.
#
# Every solve finds the free DOFs q_F (the constrained ones sit at their targets) with
#
#     r(q) = a M (q - q0) - b M u0 + grad E(q) - f_ext + grad W_moments(q) = 0,
#
# a, b >= 0 the step's weights: implicit Euler a = 1/dt^2 + c/dt, b = 1/dt (c the viscous rate); the
# quasi-static step a = eta/dt^2, b = 0; statics a = b = 0. r is the gradient of the merit
#
#     Phi(q) = E(q) - f_ext . q + a/2 sum M (q - q0)^2 - b sum M u0 (q - q0)
#
# (the incremental potential) when there are no end moments (their potential -M phi is multi-valued).
#
# One iteration: the Newton matrix (banded Hessian + a M on the diagonal) is factorised by a banded LDL^T
# (:func:`ldlt_band`, no pivoting: the matrix is symmetric and, away from buckling, positive definite), the
# update dq solves it, the update is capped (no nodal displacement above cap_x, no angle change above
# cap_theta), and a backtracking line search accepts alpha dq when Phi decreases by the Armijo amount or the
# largest residual decreases (halving alpha up to 12 times; the last trial is taken). An iterate is converged
# when its largest residual (torques divided by the mean rest edge length) is below tol, after at least
# min_updates updates.
#
# NumPy references: :func:`solvers.der.reference.ldlt_band_solve` and
# ``tests/der_reference_newton.py`` (the same iteration in NumPy/scipy); the tests compare them.


# status codes of newton_solve
CONVERGED = 0
NONFINITE_RESIDUAL = 1
SINGULAR = 2
NONFINITE_UPDATE = 3
STAGNATED = 4
MAX_ITER = 5
LINE_SEARCH_STEPS = 12
DYNAMIC_CHORD_RATIO = 1e6  # implicit Euler: the first update from the predictor takes the residual from ~1e5
# tol to 1e2-1e4 tol (measured on belt-meander), and the later ones reuse the first Newton matrix. On belt-meander
# (measured per step, side by side): 1e4: 2.39 updates; 1e6: 2.67 updates, 15-25 % less time in the Newton solve
# (one Hessian and one factorisation per step); always reusing it: 3.02 updates, slower again.
CHORD_REFRESH_RATIO = 0.1  # a chord step that leaves more than this fraction of the residual is followed by a
# fresh Newton step (the factorised matrix is too far from the iterate's: at an injection on belt-meander the chord
# steps contracted by 0.2-0.6 each and took 12 updates). Measured on belt-meander to 40 L_gb, side by side: 2.81
# updates per step without the refresh, 2.75 at 0.3, 2.70 at 0.1, 2.62 at 0.03 (more Hessians; 0.1 the fastest)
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
    col = np.empty(BAND + 1)   # column j before its division by the pivot
    for j in range(n):
        d = W[j, 0]
        if d == 0.0 or not np.isfinite(d):
            return False
        D[j] = d
        kmax = BAND if j + BAND < n else n - 1 - j
        for k in range(1, kmax + 1):
            col[k] = W[j, k]
            W[j, k] = col[k] / d
        # the update of the trailing columns j + m, A[j + k, j + m] -= L[j + k, j] A[j + m, j] (k >= m): the
        # inner loop runs along one column, W[j + m, 0 .. kmax - m], contiguous in memory
        for m in range(1, kmax + 1):
            cm = col[m]
            for k in range(m, kmax + 1):
                W[j + m, k - m] -= W[j, k] * cm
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
def evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, m_edges, m_axes,
             m_vals, m_scale, x, theta, d1, d2, t, rt, grad, ab, en, om, want_hessian, skip_fixed):
    """Frames transported from (d1_old, t_old, rt_old) to q, then the elastic energies en (3,), gradient
    grad (n_dofs,) and (if want_hessian) the lower band of the banded Hessian ab over the free DOFs, end
    moments included. x (n_nodes, 3) and theta (n_edges,) receive q's positions and angles. kre, skip_fixed: as
    in :func:`solvers.der._kernels.assemble`."""
    n = x.shape[0]
    for i in range(n):
        for k in range(3):
            x[i, k] = q[4 * i + k]
    for j in range(n - 1):
        theta[j] = q[4 * j + 3]
    update_frames(x, d1_old, t_old, rt_old, d1, d2, t, rt)
    assemble(x, theta, d1, d2, rt, t_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, grad, ab, en, om,
             want_hessian, skip_fixed)
    if m_edges.size:
        end_moments(x, m_edges, m_axes, m_vals, m_scale, grad, ab, pos, want_hessian)


@njit(cache=True)
def _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf, mass, om, extra):
    """rf over the free DOFs and its largest scaled entry (NaN if any entry is NaN). The forces on the angles
    other than the elastic ones (inertia, damping, applied torques: torques about the edges' tangents) act on
    the material frame, whose angle is theta - psi(x) (see _gauge), so they also enter the positions' residual
    through the holonomy gradients om (n_edges, 3); extra (n_dofs,) scratch."""
    ne = om.shape[0]
    for i in range(extra.size):
        extra[i] = 0.0
    for e in range(ne):
        if om[e, 0] == 0.0 and om[e, 1] == 0.0 and om[e, 2] == 0.0:
            continue
        k = 4 * e + 3
        n_e = a * mass[k] * (q[k] - q0[k]) - b * mass[k] * u0[k] - fext[k]
        for c in range(3):
            v = HOLONOMY_SIGN * n_e * om[e, c]
            extra[4 * e + c] -= v
            extra[4 * e + 4 + c] += v
    res = 0.0
    for k in range(free.size):
        i = free[k]
        r = a * M[k] * (q[i] - q0[i]) - b * M[k] * u0[i] + grad[i] - fext[i] + extra[i]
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
def newton_solve(q, q0, u0, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, free, is_theta,
                 mass, a, b, fext, m_edges, m_axes, m_vals, m_scale, force_tol, max_iter, min_updates, cap_theta,
                 chord_ratio, x, theta, d1, d2, t, rt, grad, ab, en, rf, dq, qt, L, D, M, sf):
    """Newton for r(q) = 0 (module docstring) from q (n_dofs,), modified in place, constrained DOFs already at
    their targets. free (n_free,) the free DOFs, pos (n_dofs,) their compressed index (-1 if fixed), is_theta
    (n_free,) bool, mass (n_dofs,) [kg, kg m^2]. The tolerance is force_tol [N], raised to the roundoff floor
    1e3 eps max(EA / min l_rest, a max m) (max |x0| + rod length), the larger of the elastic and the inertial
    stiffness (finer meshes or smaller steps could never converge below it); torques
    enter the residual divided by the mean rest edge length; the cap on nodal displacements is half the
    shortest rest edge. x .. en: work arrays of :func:`evaluate`, holding the state at q on return; rf, dq,
    M, sf (n_free,), qt (n_dofs,), L (n_free, BAND + 1), D (n_free,) scratch (L, D: the factors).
    chord_ratio [-] >= 0: an iterate whose residual is below chord_ratio tol is updated with the Newton matrix
    already factorised in this solve (a chord step: no new Hessian), kept only if it lowers the largest
    residual (else a fresh Newton step from the same iterate); trial iterates then get their gradient alone. A chord
    step that leaves more than CHORD_REFRESH_RATIO of the residual is followed by a fresh Newton step.
    chord_ratio = 0: full Newton, a Hessian with the gradient at every trial iterate whose predecessor's
    residual was above HESSIAN_FIRST_RATIO tol.
    kre: the bending form, as in :func:`assemble`.
    Returns (status, updates, residual): status one of CONVERGED, NONFINITE_RESIDUAL, SINGULAR,
    NONFINITE_UPDATE, STAGNATED, MAX_ITER; updates the Newton updates taken; residual the last largest
    scaled residual. With moments (m_edges non-empty) the line search uses the residual only."""
    nf = free.size
    use_energy = m_edges.size == 0
    # flags passed as np.bool_, not as literals: numba compiles a separate specialisation of a callee (and of its
    # whole call tree) for each literal True / False argument
    yes = np.bool_(True)
    om = np.empty((l_rest.size, 3))
    extra = np.empty(q.size)
    lmin = l_rest[0]
    ltot = 0.0
    for j in range(l_rest.size):
        ltot += l_rest[j]
        if l_rest[j] < lmin:
            lmin = l_rest[j]
    xmax = 0.0
    mmax = 0.0
    for i in range(q0.size):
        if i % 4 != 3:
            if abs(q0[i]) > xmax:
                xmax = abs(q0[i])
            if mass[i] > mmax:
                mmax = mass[i]
    tol = max(force_tol, 1e3 * np.finfo(np.float64).eps * max(EA / lmin, a * mmax) * (xmax + ltot))
    cap_x = 0.5 * lmin
    theta_scale = l_rest.size / ltot
    for k in range(nf):
        M[k] = mass[free[k]]
        sf[k] = theta_scale if is_theta[k] else 1.0
    evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, m_edges, m_axes, m_vals,
             m_scale, x, theta, d1, d2, t, rt, grad, ab, en, om, yes, yes)
    res = _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf, mass, om, extra)
    phi = _merit(q, q0, u0, free, M, a, b, fext, en)
    has_hessian = True
    factored = False
    stale = False  # the last chord step contracted the residual by less than CHORD_REFRESH_RATIO
    updates = 0
    while True:
        if not np.isfinite(res):
            return NONFINITE_RESIDUAL, updates, res
        if res < tol and updates >= min_updates:
            return CONVERGED, updates, res
        if updates >= max_iter:
            return MAX_ITER, updates, res
        chord = factored and not has_hessian and res < chord_ratio * tol and not stale
        if not chord:
            if not has_hessian:
                evaluate(q, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, m_edges, m_axes,
                         m_vals, m_scale, x, theta, d1, d2, t, rt, grad, ab, en, om, yes, yes)
                res = _residual(q, q0, u0, free, M, a, b, grad, fext, sf, rf, mass, om, extra)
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
            evaluate(qt, d1_old, t_old, rt_old, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, m_edges, m_axes,
                     m_vals, m_scale, x, theta, d1, d2, t, rt, grad, ab, en, om, want_h, yes)
            res_t = _residual(qt, q0, u0, free, M, a, b, grad, fext, sf, rf, mass, om, extra)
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
        stale = chord and res_t > CHORD_REFRESH_RATIO * res
        res = res_t
        phi = phi_t
        has_hessian = want_h
        if dqmax < 1e-14 * (1.0 + qmax):
            if np.isfinite(res) and res < tol and updates >= min_updates:
                return CONVERGED, updates, res
            return STAGNATED, updates, res


@njit(cache=True)
def predictor(q0, u0, h, fixed, target):
    """q0 + h u0 (n_dofs,) with the fixed DOFs (bool mask) at target: the start of an implicit step."""
    q = np.empty(q0.size)
    for i in range(q0.size):
        q[i] = target[i] if fixed[i] else q0[i] + h * u0[i]
    return q


@njit(cache=True)
def split_state(q, q0, h):
    """(x (n, 3), theta (n - 1,), v (n, 3), omega (n - 1,)) of q (4 n - 1,) and the velocity (q - q0) / h."""
    n = (q.size + 1) // 4
    x = np.empty((n, 3))
    v = np.empty((n, 3))
    theta = np.empty(n - 1)
    omega = np.empty(n - 1)
    for i in range(n):
        for k in range(3):
            x[i, k] = q[4 * i + k]
            v[i, k] = (q[4 * i + k] - q0[4 * i + k]) / h
    for j in range(n - 1):
        theta[j] = q[4 * j + 3]
        omega[j] = (q[4 * j + 3] - q0[4 * j + 3]) / h
    return x, theta, v, omega


@njit(cache=True)
def extrapolated_velocity(u0, u_prev):
    """The belt's Newton predictor velocity (n_dofs,) [m/s, rad/s]: u0 + (u0 - u_prev) = 2 u0 - u_prev, u0 the
    start velocities of this step and u_prev those of the previous one; u0 itself when u_prev has another size
    (no history: an empty array)."""
    if u_prev.size != u0.size:
        return u0
    w = np.empty(u0.size)
    for i in range(u0.size):
        w[i] = 2.0 * u0[i] - u_prev[i]
    return w


@njit(cache=True)
def pack_state(x, theta, v, omega):
    """(q, u) (4 n - 1,) of positions x, velocities v (n, 3) and angles theta, rates omega (n - 1,)."""
    n = x.shape[0]
    q = np.empty(4 * n - 1)
    u = np.empty(4 * n - 1)
    for i in range(n):
        for k in range(3):
            q[4 * i + k] = x[i, k]
            u[4 * i + k] = v[i, k]
    for j in range(n - 1):
        q[4 * j + 3] = theta[j]
        u[4 * j + 3] = omega[j]
    return q, u


@njit(cache=True)
def copy_frames(d1, d2, t, rt):
    """Copies of the frame arrays (d1, d2, tangent, reference twist) of a solve's work space."""
    return d1.copy(), d2.copy(), t.copy(), rt.copy()


# ---------------------------------------------------------------------------------------------------------
# The belt's compiled step (solvers.der.belt): constraints, predictor, Newton solve, contact corrector, commit
# and the contact update of one step in one call, with no Python per attempt or per Newton iteration. Here
# beside newton_solve for the reason given above (numba's per-file cache). The general Python path of
# BeltSimulation.advance (stepper.step with step cuts) is its reference; tests/test_der_perf_equivalence.py
# compares the two.

BELT_CONTACTS_GROWING = 6  # belt_step status: the contact set still grew after max_corrections correctors
# (the empty end-moment arrays are made inside the kernels: a global array would be a read-only constant, another
# type, hence another compiled specialisation of newton_solve and evaluate than the one called from Python)


@njit(cache=True)
def free_pattern(fixed):
    """(pos (n_dofs,) int64: compressed index of each free DOF, -1 if fixed; free (n_free,) int64 the free DOFs in
    increasing order; is_theta (n_free,) bool: whether each free DOF is an angle) of the bool mask fixed."""
    nd = fixed.size
    pos = np.empty(nd, dtype=np.int64)
    nf = 0
    for i in range(nd):
        if fixed[i]:
            pos[i] = -1
        else:
            pos[i] = nf
            nf += 1
    free = np.empty(nf, dtype=np.int64)
    is_theta = np.empty(nf, dtype=np.bool_)
    for i in range(nd):
        k = pos[i]
        if k >= 0:
            free[k] = i
            is_theta[k] = i % 4 == 3
    return pos, free, is_theta


@njit(cache=True)
def belt_constraints(state, x, theta, l_rest, n_inj, inj_dz, belt_dx, belt_dy, r0, frozen_s, fixed, value):
    """The constraints of one belt step into fixed, value (n_dofs,): the last n_inj nodes move down by inj_dz [m]
    and their edges but the last have theta = 0 (the injector); nodes in state 1 have z = r0 [m]; nodes in
    state 2 (stuck) move by belt_dx [m] along x and belt_dy [m] along y (the belt surface's lateral vibration);
    edges whose start is more than frozen_s [m] of rest arclength behind the last stuck node keep their angle."""
    n = x.shape[0]
    for i in range(n - n_inj, n):
        fixed[4 * i:4 * i + 3] = True
        value[4 * i] = x[i, 0]
        value[4 * i + 1] = x[i, 1]
        value[4 * i + 2] = x[i, 2] - inj_dz
        if i < n - 1:
            fixed[4 * i + 3] = True
            value[4 * i + 3] = 0.0
    ic = -1
    for i in range(n):
        if state[i] == 1:
            fixed[4 * i + 2] = True
            value[4 * i + 2] = r0
        elif state[i] == 2:
            fixed[4 * i:4 * i + 3] = True
            value[4 * i] = x[i, 0] + belt_dx
            value[4 * i + 1] = x[i, 1] + belt_dy
            value[4 * i + 2] = x[i, 2]
            ic = i
    s = 0.0
    for j in range(ic - 1, -1, -1):  # s: rest arclength from edge j's start to node ic
        s += l_rest[j]
        if s > frozen_s:
            fixed[4 * j + 3] = True
            value[4 * j + 3] = theta[j]


@njit(cache=True)
def new_contacts(state, x, r0, n_below):
    """The free nodes i < n_below at or below the belt contact height r0 [m] (z <= r0)."""
    count = 0
    for i in range(n_below):
        if state[i] == 0 and x[i, 2] <= r0:
            count += 1
    out = np.empty(count, dtype=np.int64)
    count = 0
    for i in range(n_below):
        if state[i] == 0 and x[i, 2] <= r0:
            out[count] = i
            count += 1
    return out


@njit(cache=True)
def belt_contacts(state, x, theta, v, d1, d2, tangent, ref_twist, l_rest, l_vor, k1r, k2r, twr, kre, node_mass,
                  EA, EI, GJ, belt_speed, lateral_speed, stick_speed, r0, gravity):
    """The frictionless belt's contact update at the end of a step, in place on state (n_nodes,) int8, x and v
    (n_nodes, 3): every node in state 1 (on the belt, z held) whose speed relative to the belt surface
    (belt_speed, lateral_speed) [m/s] is below stick_speed [m/s] sticks (state 2, velocity the belt's, z = r0
    [m]), and so does every node in state 1 before the last one that sticks (material order); then each node
    still in state 1 that the rod pulls up (the belt's reaction grad_z E + m g [N] < 0, the elastic gradient at
    the present state with the rest shape k1r .. kre, EA, EI, GJ as in :func:`assemble`) is freed (state 0)."""
    n = x.shape[0]
    top = -1
    for i in range(n):
        if state[i] == 1 and np.hypot(v[i, 0] - belt_speed, v[i, 1] - lateral_speed) < stick_speed:
            top = i
    for i in range(top + 1):
        if state[i] == 1:
            state[i] = 2
            v[i, 0] = belt_speed
            v[i, 1] = lateral_speed
            v[i, 2] = 0.0
            x[i, 2] = r0
    # the elastic gradient's z entries at the nodes in state 1: the edges and joints touching them (the same
    # sums, in the same order, as the full gradient)
    nd = 4 * n - 1
    pos = np.full(nd, -1, dtype=np.int64)
    count = 0
    for i in range(n):
        if state[i] == 1:
            pos[4 * i + 2] = count
            count += 1
    if count == 0:
        return
    q = np.empty(nd)
    for i in range(n):
        for k in range(3):
            q[4 * i + k] = x[i, k]
    for j in range(n - 1):
        q[4 * j + 3] = theta[j]
    ne = n - 1
    grad = np.empty(nd)
    evaluate(q, d1, tangent, ref_twist, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, np.empty(0, dtype=np.int64),
             np.empty((0, 3)), np.empty(0), 1.0, np.empty((n, 3)), np.empty(ne), np.empty((ne, 3)),
             np.empty((ne, 3)), np.empty((ne, 3)), np.empty(n), grad, np.zeros((1, 1)), np.empty(3),
             np.empty((ne, 3)), np.bool_(False), np.bool_(True))  # np.bool_: see newton_solve
    for i in range(n):
        if state[i] == 1 and grad[4 * i + 2] + node_mass[i] * gravity < 0.0:
            state[i] = 0


@njit(cache=True)
def belt_step(x, theta, v, omega, u_prev, d1, d2, tangent, ref_twist, l_rest, l_vor, k1r, k2r, twr, kre, mass,
              node_mass, EA, EI, GJ, twist, state, n_inj, inj_dz, belt_dx, belt_dy, r0, frozen_s, h, a, b, gravity,
              force_tol, max_iter, max_corrections, belt_speed, lateral_speed, stick_speed):
    """One implicit step of h [s] of the belt's rod (solvers.der.belt.BeltSimulation.advance, frictionless belt):
    the constraints of :func:`belt_constraints` (with twist False every angle held), the predictor q0 + h w
    (:func:`predictor`; w = :func:`extrapolated_velocity` of the start velocities u0 and u_prev (4 n_nodes - 1,)
    [m/s, rad/s], those at the start of the previous step, or an empty array for none), the Newton
    solve r(q) = a M (q - q0) - b M u0 + grad E(q) - f_g = 0 (:func:`newton_solve`; a [1/s^2], b [1/s]: implicit
    Euler a = 1/h^2 + c/h, b = 1/h; f_g the nodes' weights, node_mass [kg] times gravity [m/s^2]) and, while
    free nodes end at or below r0 (:func:`new_contacts`), the step again from the start with them in state 1, up
    to max_corrections times; then the commit (velocities (q - q0) / h, the frames at q) and the contact update
    of :func:`belt_contacts` (belt_speed, lateral_speed [m/s] at the end of the step, stick_speed [m/s]).
    The rod's state (x .. ref_twist) and the node states are read only; the rest shape and masses as in
    :func:`newton_solve`; GJ [N m^2] of the twist energy (0 with twist off).
    Returns (status, updates, corrections, u0, state, x, theta, v, omega, d1, d2, tangent, ref_twist): status
    CONVERGED, a newton_solve status of the attempt that failed, or BELT_CONTACTS_GROWING; updates the Newton
    updates over all attempts; corrections the corrector attempts; u0 (4 n_nodes - 1,) the start velocities; then
    the new node states and rod state (new arrays; on failure the start state's arrays)."""
    n = x.shape[0]
    ne = n - 1
    nd = 4 * n - 1
    st = state.copy()
    q0, u0 = pack_state(x, theta, v, omega)
    w_pred = extrapolated_velocity(u0, u_prev)
    fext = np.zeros(nd)
    for i in range(n):
        fext[4 * i + 2] -= node_mass[i] * gravity
    xw = np.empty((n, 3))
    thw = np.empty(ne)
    d1w = np.empty((ne, 3))
    d2w = np.empty((ne, 3))
    tw = np.empty((ne, 3))
    rtw = np.empty(n)
    grad = np.empty(nd)
    en = np.empty(3)
    qt = np.empty(nd)
    no_edges = np.empty(0, dtype=np.int64)
    no_axes = np.empty((0, 3))
    no_values = np.empty(0)
    updates = 0
    corrections = 0
    status = BELT_CONTACTS_GROWING
    q = q0
    for attempt in range(max_corrections + 1):
        fixed = np.zeros(nd, dtype=np.bool_)
        value = np.zeros(nd)
        belt_constraints(st, x, theta, l_rest, n_inj, inj_dz, belt_dx, belt_dy, r0, frozen_s, fixed, value)
        if not twist:
            for j in range(ne):
                if not fixed[4 * j + 3]:
                    value[4 * j + 3] = theta[j]
                    fixed[4 * j + 3] = True
        q = predictor(q0, w_pred, h, fixed, value)
        pos, free, is_theta = free_pattern(fixed)
        nf = free.size
        status, it, res = newton_solve(
            q, q0, u0, d1, tangent, ref_twist, l_rest, l_vor, k1r, k2r, twr, kre, EA, EI, GJ, pos, free, is_theta,
            mass, a, b, fext, no_edges, no_axes, no_values, 1.0, force_tol, max_iter, np.int64(1), 0.5,
            DYNAMIC_CHORD_RATIO, xw, thw, d1w, d2w, tw, rtw, grad, np.zeros((2 * BAND + 1, nf)), en, np.empty(nf),
            np.empty(nf), qt, np.zeros((nf, BAND + 1)), np.empty(nf), np.empty(nf), np.empty(nf))
        updates += it
        if status != CONVERGED:
            return status, updates, corrections, u0, state, x, theta, v, omega, d1, d2, tangent, ref_twist
        count = 0
        for i in range(n - n_inj):
            if st[i] == 0 and q[4 * i + 2] <= r0:
                st[i] = 1
                count += 1
        if count == 0:
            break
        corrections += 1
        status = BELT_CONTACTS_GROWING
    if status != CONVERGED:
        return status, updates, corrections, u0, state, x, theta, v, omega, d1, d2, tangent, ref_twist
    x1, th1, v1, om1 = split_state(q, q0, h)
    belt_contacts(st, x1, th1, v1, d1w, d2w, tw, rtw, l_rest, l_vor, k1r, k2r, twr, kre, node_mass, EA, EI, GJ,
                  belt_speed, lateral_speed, stick_speed, r0, gravity)
    return CONVERGED, updates, corrections, u0, st, x1, th1, v1, om1, d1w, d2w, tw, rtw
