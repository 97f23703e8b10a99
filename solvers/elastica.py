"""Converged continuum references for rod verification (scipy only).

hanging_cantilever_tip: the planar extensible, unshearable Kirchhoff rod clamped horizontally and hanging
under its own weight, as a boundary-value problem in the rest arclength s (scipy.integrate.solve_bvp):

    theta' = M / EI,  M' = -(1 + eps) q (L - s) cos(theta),  eps = q (L - s) sin(theta) / EA,
    x' = (1 + eps) cos(theta),  z' = -(1 + eps) sin(theta),
    theta(0) = 0, M(L) = 0, x(0) = z(0) = 0,  q = rho A g,

with theta the tangent angle below the horizontal. Valid for any L / L_gb (large deflections included).
"""
from __future__ import annotations

import math

import numpy as np


def hanging_cantilever_tip(*, length: float, radius: float, young: float, density: float,
                           g: float = 9.81, tol: float = 1e-10) -> np.ndarray:
    """(x, z) [m] of the free end. length [m], radius [m], young [Pa], density [kg/m^3], g [m/s^2]."""
    from scipy.integrate import solve_bvp

    area = math.pi * radius ** 2
    EI = young * math.pi * radius ** 4 / 4
    EA = young * area
    q = density * area * g
    L = length

    def f(s, y):
        th, m, x, z = y
        eps = q * (L - s) * np.sin(th) / EA
        return np.vstack([m / EI, -(1 + eps) * q * (L - s) * np.cos(th), (1 + eps) * np.cos(th),
                          -(1 + eps) * np.sin(th)])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    s = np.linspace(0, L, 4001)
    # initial guess: a bend near the clamp over the bending boundary-layer length, then a vertical hang;
    # for short (stiff) rods the guess is the small-deflection shape
    ell = min(L, math.sqrt(EI / (q * L)))
    th0 = 0.5 * math.pi * (1 - np.exp(-s / ell)) if L > 3 * ell else q * (L ** 3 - (L - s) ** 3) / (6 * EI)
    ds = s[1] - s[0]
    y0 = np.vstack([th0, q * (L - s) ** 2 / 2 * np.cos(th0), np.cumsum(np.cos(th0)) * ds,
                    -np.cumsum(np.sin(th0)) * ds])
    sol = solve_bvp(f, bc, s, y0, tol=tol, max_nodes=400000)
    if not sol.success:
        raise RuntimeError(f"hanging-cantilever reference BVP failed: {sol.message}")
    end = sol.sol(L)
    return np.array([end[2], end[3]])
