"""numba kernels of the DER solver: frames, energies, gradient and banded Hessian.

All arrays are contiguous float64 (int64 for index maps). Shapes: x (n_nodes, 3), theta (n_edges,),
d1/d2/tangent (n_edges, 3), per-node quantities (n_nodes,) with the value at interior node i
(i = 1..n_nodes-2) describing the joint between edges i-1 and i.

Degree-of-freedom layout of the generalised coordinate q (size 4*n_nodes - 1):
    q[4i:4i+3] = x_i,   q[4j+3] = theta_j.
A bending/twisting stencil at interior node i touches q[4i-4 : 4i+7] (11 contiguous DOFs), so the
Hessian is banded with 10 sub- and 10 super-diagonals.

The NumPy references of every kernel are in :mod:`solvers.der.reference`; the tests compare them.
"""
from __future__ import annotations

import numpy as np
from numba import njit

BAND = 10  # half-bandwidth of the Hessian in the DOF layout above


@njit(cache=True)
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _outer(a, b):
    out = np.empty((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            out[i, j] = a[i] * b[j]
    return out


@njit(cache=True)
def _skew(a):
    """[a]_x with [a]_x b = a x b."""
    out = np.zeros((3, 3))
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    return out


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


@njit(cache=True)
def _rotate(u, axis, angle):
    """Rotate u about the unit vector axis by angle (right hand)."""
    c = np.cos(angle)
    s = np.sin(angle)
    axu = _cross(axis, u)
    return u * c + axu * s + axis * (_dot(axis, u) * (1.0 - c))


@njit(cache=True)
def _signed_angle(u, v, n):
    """Angle from u to v about the axis n."""
    w = _cross(u, v)
    return np.arctan2(_dot(n, w), _dot(u, v))


@njit(cache=True)
def update_frames(x, d1_old, t_old, ref_twist_old, d1, d2, tangent, ref_twist):
    """Time-parallel transport of the reference frame from the old tangents to the tangents of x.

    Writes d1, d2 (n_edges, 3), tangent (n_edges, 3) and the reference twist (n_nodes,) [rad],
    continued from ref_twist_old so that it does not jump by 2 pi.
    """
    ne = x.shape[0] - 1
    for j in range(ne):
        e = x[j + 1] - x[j]
        t = e / np.sqrt(_dot(e, e))
        u = _transport(d1_old[j], t_old[j], t)
        u = u - _dot(u, t) * t
        u = u / np.sqrt(_dot(u, u))
        tangent[j] = t
        d1[j] = u
        d2[j] = _cross(t, u)
    ref_twist[0] = 0.0
    ref_twist[ne] = 0.0
    for i in range(1, ne):
        u = _transport(d1[i - 1], tangent[i - 1], tangent[i])
        u = _rotate(u, tangent[i], ref_twist_old[i])
        ref_twist[i] = ref_twist_old[i] + _signed_angle(u, d1[i], tangent[i])


@njit(cache=True)
def material_frames(d1, d2, theta, m1, m2):
    """m1 = cos(theta) d1 + sin(theta) d2, m2 = -sin(theta) d1 + cos(theta) d2."""
    for j in range(d1.shape[0]):
        c = np.cos(theta[j])
        s = np.sin(theta[j])
        for k in range(3):
            m1[j, k] = c * d1[j, k] + s * d2[j, k]
            m2[j, k] = -s * d1[j, k] + c * d2[j, k]


@njit(cache=True)
def _bend_twist_local(e, f, m1e, m2e, m1f, m2f):
    """Curvatures k1, k2 and twist-free parts at one joint with their gradients and Hessians.

    Local variables are y = (e[0:3], f[0:3], theta_e, theta_f) (8 entries).
    Returns k1, k2, g1 (8,), g2 (8,), H1 (8, 8), H2 (8, 8), gm (8,), Hm (8, 8), where gm/Hm are the
    gradient/Hessian of the reference twist plus theta_f - theta_e.
    """
    ne = np.sqrt(_dot(e, e))
    nf = np.sqrt(_dot(f, f))
    te = e / ne
    tf = f / nf
    chi = 1.0 + _dot(te, tf)
    tt = (te + tf) / chi
    kb = 2.0 * _cross(te, tf) / chi
    td1 = (m1e + m1f) / chi
    td2 = (m2e + m2f) / chi
    k1 = 0.5 * _dot(kb, m2e + m2f)
    k2 = -0.5 * _dot(kb, m1e + m1f)

    g1 = np.zeros(8)
    g2 = np.zeros(8)
    g1[0:3] = (-k1 * tt + _cross(tf, td2)) / ne
    g1[3:6] = (-k1 * tt - _cross(te, td2)) / nf
    g2[0:3] = (-k2 * tt - _cross(tf, td1)) / ne
    g2[3:6] = (-k2 * tt + _cross(te, td1)) / nf
    g1[6] = -0.5 * _dot(kb, m1e)
    g1[7] = -0.5 * _dot(kb, m1f)
    g2[6] = -0.5 * _dot(kb, m2e)
    g2[7] = -0.5 * _dot(kb, m2f)

    eye = np.eye(3)
    ttt = _outer(tt, tt)
    tete = _outer(te, te)
    tftf = _outer(tf, tf)
    tetf = _outer(te, tf)
    tfc_d2 = _cross(tf, td2)
    tec_d2 = _cross(te, td2)
    tfc_d1 = _cross(tf, td1)
    tec_d1 = _cross(te, td1)
    ne2 = ne * ne
    nf2 = nf * nf
    nef = ne * nf

    H1 = np.zeros((8, 8))
    H2 = np.zeros((8, 8))
    A = (2.0 * k1 * ttt - _outer(tfc_d2, tt) - _outer(tt, tfc_d2)) / ne2 \
        - k1 / (chi * ne2) * (eye - tete) + (_outer(kb, m2e) + _outer(m2e, kb)) / (4.0 * ne2)
    B = (2.0 * k1 * ttt + _outer(tec_d2, tt) + _outer(tt, tec_d2)) / nf2 \
        - k1 / (chi * nf2) * (eye - tftf) + (_outer(kb, m2f) + _outer(m2f, kb)) / (4.0 * nf2)
    C = -k1 / (chi * nef) * (eye + tetf) \
        + (2.0 * k1 * ttt - _outer(tfc_d2, tt) + _outer(tt, tec_d2) - _skew(td2)) / nef
    H1[0:3, 0:3] = A
    H1[3:6, 3:6] = B
    H1[0:3, 3:6] = C
    H1[3:6, 0:3] = C.T
    A = (2.0 * k2 * ttt + _outer(tfc_d1, tt) + _outer(tt, tfc_d1)) / ne2 \
        - k2 / (chi * ne2) * (eye - tete) - (_outer(kb, m1e) + _outer(m1e, kb)) / (4.0 * ne2)
    B = (2.0 * k2 * ttt - _outer(tec_d1, tt) - _outer(tt, tec_d1)) / nf2 \
        - k2 / (chi * nf2) * (eye - tftf) - (_outer(kb, m1f) + _outer(m1f, kb)) / (4.0 * nf2)
    C = -k2 / (chi * nef) * (eye + tetf) \
        + (2.0 * k2 * ttt + _outer(tfc_d1, tt) - _outer(tt, tec_d1) + _skew(td1)) / nef
    H2[0:3, 0:3] = A
    H2[3:6, 3:6] = B
    H2[0:3, 3:6] = C
    H2[3:6, 0:3] = C.T
    H1[6, 6] = -0.5 * _dot(kb, m2e)
    H1[7, 7] = -0.5 * _dot(kb, m2f)
    H2[6, 6] = 0.5 * _dot(kb, m1e)
    H2[7, 7] = 0.5 * _dot(kb, m1f)
    v = (0.5 * _dot(kb, m1e) * tt - _cross(tf, m1e) / chi) / ne
    H1[0:3, 6] = v
    H1[6, 0:3] = v
    v = (0.5 * _dot(kb, m1f) * tt - _cross(tf, m1f) / chi) / ne
    H1[0:3, 7] = v
    H1[7, 0:3] = v
    v = (0.5 * _dot(kb, m1e) * tt + _cross(te, m1e) / chi) / nf
    H1[3:6, 6] = v
    H1[6, 3:6] = v
    v = (0.5 * _dot(kb, m1f) * tt + _cross(te, m1f) / chi) / nf
    H1[3:6, 7] = v
    H1[7, 3:6] = v
    v = (0.5 * _dot(kb, m2e) * tt - _cross(tf, m2e) / chi) / ne
    H2[0:3, 6] = v
    H2[6, 0:3] = v
    v = (0.5 * _dot(kb, m2f) * tt - _cross(tf, m2f) / chi) / ne
    H2[0:3, 7] = v
    H2[7, 0:3] = v
    v = (0.5 * _dot(kb, m2e) * tt + _cross(te, m2e) / chi) / nf
    H2[3:6, 6] = v
    H2[6, 3:6] = v
    v = (0.5 * _dot(kb, m2f) * tt + _cross(te, m2f) / chi) / nf
    H2[3:6, 7] = v
    H2[7, 3:6] = v

    gm = np.zeros(8)
    gm[0:3] = kb / (2.0 * ne)
    gm[3:6] = kb / (2.0 * nf)
    gm[6] = -1.0
    gm[7] = 1.0
    Hm = np.zeros((8, 8))
    Hm[0:3, 0:3] = -(_outer(kb, te + tt) + _outer(te + tt, kb)) / (4.0 * ne2)
    Hm[3:6, 3:6] = -(_outer(kb, tf + tt) + _outer(tf + tt, kb)) / (4.0 * nf2)
    C = (2.0 / chi * _skew(te) - _outer(kb, tt)) / (2.0 * nef)
    Hm[0:3, 3:6] = C
    Hm[3:6, 0:3] = C.T
    return k1, k2, g1, g2, H1, H2, gm, Hm


@njit(cache=True)
def _joint_map():
    """11 x 8 matrix mapping local (e, f, theta_e, theta_f) derivatives to q[4i-4 : 4i+7]."""
    T = np.zeros((11, 8))
    for k in range(3):
        T[k, k] = -1.0
        T[4 + k, k] = 1.0
        T[4 + k, 3 + k] = -1.0
        T[8 + k, 3 + k] = 1.0
    T[3, 6] = 1.0
    T[7, 7] = 1.0
    return T


@njit(cache=True)
def _add_banded(ab, pos, i0, Hl, m):
    """Add the m x m local block Hl at global offset i0 into the compressed banded matrix ab."""
    for a in range(m):
        pa = pos[i0 + a]
        if pa < 0:
            continue
        for b in range(m):
            pb = pos[i0 + b]
            if pb < 0:
                continue
            ab[BAND + pa - pb, pb] += Hl[a, b]


@njit(cache=True)
def assemble(x, theta, d1, d2, ref_twist, l_rest, l_vor, kappa1_rest, kappa2_rest, twist_rest,
             EA, EI, GJ, pos, grad, ab, energies, want_hessian):
    """Elastic energies, gradient (4 n_nodes - 1,) and banded Hessian (2*BAND+1, n_free).

    l_rest (n_edges,) [m] rest edge lengths; l_vor (n_nodes,) [m] Voronoi rest lengths (interior nodes);
    kappa1_rest, kappa2_rest (n_nodes,) [-] integrated rest curvatures; twist_rest (n_nodes,) [rad].
    EA [N], EI, GJ [N m^2]. pos (4 n_nodes - 1,) int64: compressed index of each free DOF, -1 if fixed.
    grad and ab are overwritten (ab only if want_hessian). energies (3,) <- (stretch, bend, twist) [J].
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
    for j in range(ne):
        e = x[j + 1] - x[j]
        le = np.sqrt(_dot(e, e))
        t = e / le
        strain = le / l_rest[j] - 1.0
        es += 0.5 * EA * l_rest[j] * strain * strain
        ge = EA * strain * t
        for k in range(3):
            grad[4 * j + k] -= ge[k]
            grad[4 * j + 4 + k] += ge[k]
        if want_hessian:
            K = EA / l_rest[j] * _outer(t, t) + EA * strain / le * (np.eye(3) - _outer(t, t))
            for a in range(3):
                for b in range(3):
                    Hs[a, b] = K[a, b]
                    Hs[4 + a, 4 + b] = K[a, b]
                    Hs[a, 4 + b] = -K[a, b]
                    Hs[4 + a, b] = -K[a, b]
            _add_banded(ab, pos, 4 * j, Hs, 7)
    # bending and twisting
    T = _joint_map()
    for i in range(1, ne):
        e = x[i] - x[i - 1]
        f = x[i + 1] - x[i]
        k1, k2, g1, g2, H1, H2, gm, Hm = _bend_twist_local(e, f, m1[i - 1], m2[i - 1], m1[i], m2[i])
        cb = EI / l_vor[i]
        dk1 = k1 - kappa1_rest[i]
        dk2 = k2 - kappa2_rest[i]
        eb += 0.5 * cb * (dk1 * dk1 + dk2 * dk2)
        g8 = cb * (dk1 * g1 + dk2 * g2)
        H8 = cb * (_outer(g1, g1) + dk1 * H1 + _outer(g2, g2) + dk2 * H2)
        if GJ > 0.0:
            ct = GJ / l_vor[i]
            mt = theta[i] - theta[i - 1] + ref_twist[i] - twist_rest[i]
            et += 0.5 * ct * mt * mt
            g8 = g8 + ct * mt * gm
            H8 = H8 + ct * (_outer(gm, gm) + mt * Hm)
        g11 = T @ g8
        for a in range(11):
            grad[4 * i - 4 + a] += g11[a]
        if want_hessian:
            H11 = T @ H8 @ T.T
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
