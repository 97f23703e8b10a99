"""numba kernel for the hot loop: one pass that assembles the Newton residual and the banded Jacobian.

It computes exactly what :func:`solvers.whip.scheme.residual` and
:func:`solvers.whip.scheme.jacobian_band` compute with NumPy (tests/test_whip_scheme.py compares them),
but in a single loop that evaluates each trigonometric function once, writing straight into the
LAPACK ``gbsv`` layout (``2*kl + ku + 1 = 10`` rows, the band at rows 3..9). Plain float64 arrays in,
preallocated outputs, no checking (the caller checks).
"""
from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def assemble(th_new, F, th, th_old, grad_n, J, h, tau, tdiag, toff, tcorner, b, ab, r):
    """Fill r (3N,) with the residual and ab (10, 3N) with the Jacobian (gbsv storage, kl = ku = 3).

    th_new, th, th_old, grad_n, J, tdiag: (N,); F, b: (N, 2); toff: (N-1,). Cyclic corners are not
    included in ab, but they are in r (tcorner: the corner value of T, 0 unless case I). ab must be zero on entry outside the band rows it fills (rows 0..2 are LU workspace).
    """
    N = th_new.shape[0]
    t2 = tau * tau
    q = -t2 / h
    off = 3  # kl: gbsv keeps kl extra rows on top for the LU fill-in
    for k in range(N):
        a = th_new[k]
        o = th_old[k]
        m = 0.5 * (a + o)
        d = 0.5 * (a - o)
        if abs(d) < 1e-4:
            d2 = d * d
            sc = 1.0 - d2 / 6.0 + d2 * d2 / 120.0
            dsc = -d / 3.0 + d * d2 / 30.0
        else:
            sd = math.sin(d)
            sc = sd / d
            dsc = (d * math.cos(d) - sd) / (d * d)
        cm = math.cos(m)
        sm = math.sin(m)
        C = cm * sc
        S = sm * sc
        dC = 0.5 * (-sm * sc + cm * dsc)
        dS = 0.5 * (cm * sc + sm * dsc)
        f = F[k, 0]
        g = F[k, 1]
        w = t2 * h / J[k]
        # (T F)_k + b_k
        tfx = tdiag[k] * f + b[k, 0]
        tfy = tdiag[k] * g + b[k, 1]
        if k > 0:
            tfx += toff[k - 1] * F[k - 1, 0]
            tfy += toff[k - 1] * F[k - 1, 1]
        if k < N - 1:
            tfx += toff[k] * F[k + 1, 0]
            tfy += toff[k] * F[k + 1, 1]
        if tcorner != 0.0:
            if k == 0:
                tfx += tcorner * F[N - 1, 0]
                tfy += tcorner * F[N - 1, 1]
            elif k == N - 1:
                tfx += tcorner * F[0, 0]
                tfy += tcorner * F[0, 1]
        ca = math.cos(a)
        sa = math.sin(a)
        i = 3 * k
        r[i] = (a - 2.0 * th[k] + o) + t2 / J[k] * (grad_n[k] - h * (g * C - f * S))
        r[i + 1] = (ca - 2.0 * math.cos(th[k]) + math.cos(o)) + q * tfx
        r[i + 2] = (sa - 2.0 * math.sin(th[k]) + math.sin(o)) + q * tfy
        # Jacobian: ab[off + 3 + i - j, j] = A[i, j]
        ab[off + 3, i] = 1.0 - w * (g * dC - f * dS)
        ab[off + 2, i + 1] = w * S
        ab[off + 1, i + 2] = -w * C
        ab[off + 4, i] = -sa
        ab[off + 5, i] = ca
        ab[off + 3, i + 1] = q * tdiag[k]
        ab[off + 3, i + 2] = q * tdiag[k]
        if k < N - 1:
            ab[off + 0, i + 4] = q * toff[k]
            ab[off + 0, i + 5] = q * toff[k]
            ab[off + 6, i + 1] = q * toff[k]
            ab[off + 6, i + 2] = q * toff[k]


def warm_up() -> None:
    """Compile (or load from the cache) the kernel on a tiny problem."""
    n = 4
    z = np.zeros(n)
    assemble(z + 0.1, np.zeros((n, 2)), z, z, z, z + 1.0, 1.0, 0.5, z - 2.0, np.ones(n - 1), 0.0, np.zeros((n, 2)),
             np.zeros((10, 3 * n)), np.zeros(3 * n))
