"""Centreline x(s) and director frame R(s) = [d1 d2 d3] of a computed orbit.

R' = R Omega(kappa) (Omega(kappa) v = kappa x v, in body components) and x' = R e3 = d3, integrated with
``scipy.integrate.solve_ivp`` from the centre s = 0 in both directions, with kappa(s) from the orbit's
interpolant. At the centre R = I: the force there is F = (0, 0, T) in the body frame, so the lab force is
R F = T e3 at s = 0 and, being constant, everywhere; e3 is the axis of both asymptotic helices.

Units: s, x [L]. Shapes: s (n,), x (n, 3), R (n, 3, 3) with R[i][:, j] = d_{j+1} in lab components.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .orbit import PerversionOrbit
from .system import check_number, rhs


@dataclass(frozen=True, kw_only=True)
class Centreline:
    """s: (n,) arclength [L]; x: (n, 3) positions [L]; R: (n, 3, 3) director frames; F_lab: (n, 3) lab-frame
    force [E I1/L^2] (constant in exact arithmetic); kappa: (n, 3) body twist vector [1/L]."""
    s: np.ndarray
    x: np.ndarray
    R: np.ndarray
    F_lab: np.ndarray
    kappa: np.ndarray

    @property
    def directors(self) -> np.ndarray:
        """(n, 3, 3): directors[i, j] = d_{j+1}(s_i) in lab components (the recorder layout)."""
        return np.transpose(self.R, (0, 2, 1))

    def axial_advance(self) -> np.ndarray:
        """(n,) d3.e3 = dx3/ds [-]: tau/lambda in the asymptotic helices."""
        return self.R[:, 2, 2]


def _hat(k):
    return np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


def reconstruct_centreline(orbit: PerversionOrbit, *, s_max: float | None = None, n: int = 2001,
                           rtol: float = 1e-11, atol: float = 1e-12) -> Centreline:
    """Integrate the frame and the centreline of ``orbit`` on [-s_max, s_max] (default the whole orbit).

    s_max [L] in (0, orbit.S]; n output points (odd, so that s = 0 is one of them) >= 3.
    """
    if orbit.interp is None or not np.isfinite(orbit.S):
        raise ValueError(f"orbit: has no solution to reconstruct (status {orbit.status.value}: {orbit.message})")
    s_max = orbit.S if s_max is None else check_number("s_max", s_max, "L", 0.0, orbit.S)
    n = int(check_number("n", n, "-", 3.0, 1e7, lo_open=False))
    if n % 2 == 0:
        n += 1
    half = np.linspace(0.0, s_max, n // 2 + 1)
    s_out = np.concatenate([-half[:0:-1], half])

    def f(s, y):
        R = y[:9].reshape(3, 3)
        k = orbit.interp(np.array([s]))[3:, 0]
        dR = R @ _hat(k)
        return np.concatenate([dR.ravel(), R[:, 2]])

    y0 = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    out = []
    for sign in (1.0, -1.0):
        sol = solve_ivp(f, (0.0, sign * s_max), y0, t_eval=sign * half, rtol=rtol, atol=atol, method="DOP853")
        if not sol.success:
            raise RuntimeError(f"frame integration failed: {sol.message}")
        out.append(sol.y)
    Yp, Ym = out
    Y = np.concatenate([Ym[:, :0:-1], Yp], axis=1)
    R = Y[:9].T.reshape(-1, 3, 3)
    x = Y[9:].T
    X = orbit.interp(s_out)
    F_lab = np.einsum("nij,jn->ni", R, X[:3])
    return Centreline(s=s_out, x=x, R=R, F_lab=F_lab, kappa=X[3:].T.copy())


def reconstruct_centreline_anchored(orbit: PerversionOrbit, *, n: int = 2001, per_turn: int = 128) -> Centreline:
    """The centreline and frame of ``orbit`` on [-S, S], anchored to the conserved lab force (for long orbits).

    Integrating R' = R Omega(kappa) over the whole orbit (:func:`reconstruct_centreline`) accumulates the BVP's
    curvature error: at T = 1e-3 T_c (2400 turns over [-S, S], S = 10/rho_slow, tol 1e-6) the helix axis ends
    tilted by 0.06 rad. Here the axis is exact instead: F_lab = T e3 gives d_i . e3 = F_i/|F| (the body
    components b = F/|F| of e3), so R = Rz(psi) P with P the rows (u, b x u, b), u the unit body vector along
    e2 - (e2.b) b, and only the azimuth psi is integrated: psi' = kappa.b - u'.(b x u) (checked against
    :func:`reconstruct_centreline` on short orbits). x = int R e3 ds (cumulative Simpson) on a grid of
    ``per_turn`` points per 2 pi/|kappa|, then sampled at n points (odd; s = 0 one of them). The frame at s = 0 is
    a rotation about e3 of the identity (not the identity itself).
    """
    if orbit.interp is None or not np.isfinite(orbit.S):
        raise ValueError(f"orbit: has no solution to reconstruct (status {orbit.status.value}: {orbit.message})")
    n = int(check_number("n", n, "-", 3.0, 1e7, lo_open=False))
    if n % 2 == 0:
        n += 1
    S = orbit.S
    kmax = float(max(np.max(np.linalg.norm(orbit.X[3:], axis=0)), 1e-12))
    q = max(1, int(math.ceil(per_turn * S * kmax / math.pi / (n - 1))))
    m = (n - 1) * q + 1       # the fine grid contains the n output points
    s = np.linspace(-S, S, m)
    X = orbit.interp(s)
    F, k = X[:3], X[3:]
    b = F / np.linalg.norm(F, axis=0)
    u = np.array([0.0, 1.0, 0.0])[:, None] - b[1][None, :] * b
    u /= np.linalg.norm(u, axis=0)
    w = np.cross(b.T, u.T).T
    db = rhs(X, orbit.p)[:3] / np.linalg.norm(F, axis=0)   # b' = F'/|F| (|F| is a first integral)
    v = np.array([0.0, 1.0, 0.0])[:, None] - b[1][None, :] * b
    dv = -(db[1][None, :] * b + b[1][None, :] * db)
    nv = np.linalg.norm(v, axis=0)
    du = dv / nv - v * np.sum(v * dv, axis=0) / nv ** 3
    dpsi = np.sum(k * b, axis=0) + np.sum(du * w, axis=0)
    psi = _cumtrapz(dpsi, s)
    psi -= np.interp(0.0, s, psi)
    c, sn = np.cos(psi), np.sin(psi)
    # R = Rz(psi) P, P = rows (u, w, b): R[:, :, j] = Rz (u_j, w_j, b_j)
    Pj = np.stack([u, w, b], axis=0)            # (3 rows, 3 body comps, m)
    R = np.empty((m, 3, 3))
    R[:, 0, :] = (c * Pj[0] - sn * Pj[1]).T
    R[:, 1, :] = (sn * Pj[0] + c * Pj[1]).T
    R[:, 2, :] = Pj[2].T
    d3 = R[:, :, 2]
    x = np.stack([_cumtrapz(d3[:, i], s) for i in range(3)], axis=1)
    x -= np.array([np.interp(0.0, s, x[:, i]) for i in range(3)])
    s_out, x_out, R_out, Xo = s[::q], x[::q], R[::q], X[:, ::q]
    F_lab = np.einsum("nij,jn->ni", R_out, Xo[:3])
    return Centreline(s=s_out, x=x_out, R=R_out, F_lab=F_lab, kappa=Xo[3:].T.copy())


def _cumtrapz(y, s):
    """Cumulative integral of y over the uniform grid s, from s[0] (Simpson, fourth order)."""
    from scipy.integrate import cumulative_simpson
    return cumulative_simpson(y, x=s, initial=0.0)
