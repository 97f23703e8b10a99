r"""The energy-conserving finite-difference scheme (Falk-Xu / Coleman-Xu, thesis 4.57-4.72, App. B).

The OCR of the thesis garbles the scheme; ``../shared/EQUATIONS.md`` B.6 marks its structure as a
reconstruction [R]. What follows is derived here from scratch and is what the code does. It keeps the
thesis's structure -- momentum balance in the differenced form (4.57-4.58) with the tridiagonal force
operator (B.6-B.13), the moment balance (4.59) with the discrete-gradient averages S and C (4.60-4.61),
an explicit (leapfrog) bending term, and the three-level discrete energy (4.71) -- and fixes the index
conventions so that the energy identity of Lemma 4.4.1 holds exactly.

Grid (scaled units, handle at s = 0, tip at s = L)
----------------------------------------------------
* ``h = L/N``, time step ``tau = nu*h`` (nu = 1/2 by default; nu >= 1/sqrt(2) is refused, the
  thesis's CFL limit).
* Nodes ``j = 0..N`` at ``s_j = j h`` carry positions ``X_j = (x_j, y_j)`` and lumped masses ``m_j``
  (half of each adjacent edge's mass ``h*delta(s_e)``).
* Edges ``e = 1..N`` (edge e joins nodes e-1 and e, midpoint ``s_e = (e - 1/2) h``) carry the angle
  ``theta_e``, the internal force ``F_e = (f_e, g_e)`` (the force exerted by the part of the rod beyond
  the edge on the part before it, as F in delta x_tt = F_s), and the rotational inertia
  ``J_e = h*delta(s_e)^2`` (scaled rho*I per length is delta^2).
* Inextensibility is exact: ``X_e - X_{e-1} = h u(theta_e)``, ``u = (cos, sin)`` (4.65-4.66, 4.69-4.70).
* Bending: energy ``V = sum_j k_j (theta_{j+1} - theta_j)^2 / 2`` over the interior nodes with
  ``k_j = delta(s_j)^2 / h``. A clamped handle angle (cases II, III: phi(0) = 0) adds the half cell
  ``[0, h/2]``: ``k_0 theta_1^2 / 2`` with ``k_0 = 2 delta(0)^2 / h`` (curvature ``theta_1/(h/2)``); the
  swivel (case IV) and the free tip add nothing (phi_s = 0 is natural). Case I closes the rod on itself
  through a seam joint between edge N and edge 1, ``k_N (theta_1 + 2 pi w - theta_N)^2 / 2``, w the
  winding number (phi(b) = phi(a) + 2 pi w). On a tapered rod delta(0) != delta(L): the seam joins two
  half cells in series, ``k_N = 2 d0^2 dL^2 / (h (d0^2 + dL^2))`` (this keeps the moment delta^2 phi_s
  continuous, Table 4.1, and the explicit step stable; the arithmetic mean made the thin side of the
  seam stiffer than the CFL bound allows and blew up within 20 steps on a 1.4 : 0.2 taper).

The scheme (superscripts are time levels)
-----------------------------------------
Momentum at every free node j (4.67-4.68 and 2.40-2.41)::

    m_j (X_j^{n+1} - 2 X_j^n + X_j^{n-1}) / tau^2 = F_{j+1}^n - F_j^n          (M)

with ``F_{N+1} = 0`` (free tip) and ``F_0`` the handle force: the given tension ``(a, 0)`` in case II,
an unknown reaction when the handle node is pinned (III, IV; then X_0 = 0 and (M) is not written
there), and ``F_0 = F_N`` in case I. Subtracting (M) at the two ends of edge e and using
inextensibility gives the local form (4.57-4.58): for each edge

    h (u(theta_e^{n+1}) - 2 u(theta_e^n) + u(theta_e^{n-1})) / tau^2 = (T F^n)_e + b_e     (M')

where T is the tridiagonal operator ``T_ee = -(1/m_e + 1/m_{e-1})``, ``T_{e,e+1} = T_{e+1,e} = 1/m_e``
(the thesis's matrix A of B.6, up to sign and the h^2 delta factors of its nodal masses), with the
term ``1/m_0`` dropped when node 0 is pinned, ``b_1 = F_0/m_0`` in case II, and T cyclic in case I.

Moment (4.59), with the bending term explicit at level n::

    J_e (theta_e^{n+1} - 2 theta_e^n + theta_e^{n-1}) / tau^2
        = -dV/dtheta_e(theta^n) + h [ g_e^n C_e - f_e^n S_e ]                  (R)

    C_e = (sin theta_e^{n+1} - sin theta_e^{n-1}) / (theta_e^{n+1} - theta_e^{n-1}) = cos(m) sinc(d)
    S_e = -(cos theta_e^{n+1} - cos theta_e^{n-1}) / (theta_e^{n+1} - theta_e^{n-1}) = sin(m) sinc(d)

with ``m = (theta^{n+1} + theta^{n-1})/2``, ``d = (theta^{n+1} - theta^{n-1})/2``, sinc(d) = sin(d)/d.
The product form has no 0/0: it tends to (cos, sin)(theta^{n-1}) as the two levels meet, which is the
thesis's special case of (4.60-4.61). Note the sign: the torque density is G cos phi - F sin phi, so it
is g C - f S (EQUATIONS.md B.6 prints f C - g S; with these S, C that would not conserve energy).

Energy identity (Lemma 4.4.1, derived)
---------------------------------------
Multiply (R) by ``(theta_e^{n+1} - theta_e^{n-1})/2`` and sum over e.

* Inertia: ``J/(2 tau^2) [(theta^{n+1} - theta^n)^2 - (theta^n - theta^{n-1})^2]``, a difference.
* Bending (leapfrog): ``dV/dtheta(theta^n) . (theta^{n+1} - theta^{n-1}) / 2 = V^{n+1/2} - V^{n-1/2}``
  with the mixed form ``V^{n+1/2} = sum_j k_j D_j^n D_j^{n+1} / 2`` (D = theta_{j+1} - theta_j): V is a
  quadratic form, so this is exact.
* Forces: by construction of S and C, ``h (g C - f S)(theta^{n+1} - theta^{n-1})
  = F_e . h (u(theta^{n+1}) - u(theta^{n-1})) = F_e . (Delta X_e^{n+1} - Delta X_e^{n-1})``.
  Summing by parts, with ``Q_j = X_j^{n+1} - X_j^{n-1}``::

      sum_e F_e . (Q_e - Q_{e-1}) = - sum_j (F_{j+1} - F_j) . Q_j + F_{N+1} . Q_N - F_0 . Q_0

  and by (M) ``(F_{j+1} - F_j) . Q_j = m_j/tau^2 [|X_j^{n+1} - X_j^n|^2 - |X_j^n - X_j^{n-1}|^2]``.

So, with the discrete energy (the thesis's 4.71 in these conventions)::

    E^{n+1/2} = sum_e J_e (theta_e^{n+1} - theta_e^n)^2 / (2 tau^2)
              + sum_j m_j |X_j^{n+1} - X_j^n|^2 / (2 tau^2) + V^{n+1/2}

we get ``E^{n+1/2} - E^{n-1/2} = -F_0 . (X_0^{n+1} - X_0^{n-1}) / 2``, exactly:

* cases III, IV: X_0 is pinned, the energy is conserved to the accuracy of the nonlinear solve;
* case II: ``E^{n+1/2} + a (x_0^{n+1} + x_0^n)/2`` is conserved (the handle work, thesis 4.10, 4.76);
* case I: nodes 0 and N are one node with ``X_N = X_0 + P``; the sum by parts closes if the period
  ``P = h sum_e u(theta_e)`` does not change. Summing (M') over a cyclic T gives
  ``sum_e u(theta^{n+1}) - 2 sum_e u(theta^n) + sum_e u(theta^{n-1}) = 0``, so P is constant once
  ``P^0 = P^1`` (the compatibility conditions 4.73-4.75). The initial data are projected to satisfy this
  (Coleman-Xu). A uniform force added to all edges leaves (M') unchanged: it is the Lagrange multiplier
  of the period constraint and is fixed by (R).

Discrete angular momentum ``L^{n+1/2} = sum_e J_e (theta^{n+1} - theta^n)/tau + sum_j m_j
X_j^n x X_j^{n+1} / tau`` is not conserved exactly by (R) (the thesis says the same of 4.77); its drift in
case IV is measured in the tests.

Solving one step: O(N), not O(N^2)
-----------------------------------
(M') and (R) are 3N equations in the 3N unknowns ``z = (theta_e^{n+1}, f_e^n, g_e^n)``. The thesis
eliminates the forces with the inverse of the tridiagonal matrix, which turns (R) into the semilinear
equation (B.30) with the dense kernel K_ij (the sums of B.25-B.27): O(N^2) per iteration, and a
fixed-point iteration that only converges for small h. Here the unknowns are kept together,
interleaved per edge, and Newton's method is applied: each row of (R) touches only (theta_e, f_e, g_e)
and each row of (M') touches theta_e and F_{e-1}, F_e, F_{e+1}, so the Jacobian is banded with three
sub- and three super-diagonals and each Newton iteration is one LAPACK ``gbsv`` band solve, O(N)
(the routine behind ``scipy.linalg.solve_banded``, called through ``scipy.linalg.get_lapack_funcs`` to
skip the wrapper's per-call checks). Case I adds two cyclic corner pairs, folded in by the Woodbury
identity with four extra right-hand sides, still O(N). The residual and the band are assembled by a
numba kernel (:mod:`._kernels`), checked against the NumPy reference :func:`residual` /
:func:`jacobian_band`. The Newton iteration starts from a quadratic extrapolation of theta and stops
when ``max |delta theta| < newton_tol`` [rad] (see :func:`newton_step`); with the default 1e-12 it
takes 2-3 iterations per step; the measured energy drift over the 3519 steps of the whip-crack preset
(N = 800) is 2e-9 relative (1e-12 with newton_tol = 1e-14, at 10 % more iterations).
Forces at known angle levels follow from (M') alone by the thesis's tridiagonal solve
(:func:`solve_forces`, ``scipy.linalg.solve_banded``), used for the first Newton guess and as a check
in the tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import get_lapack_funcs, solve_banded
from scipy.sparse import dia_matrix
from scipy.sparse.linalg import splu

CFL_LIMIT = 1.0 / math.sqrt(2.0)
CASES = ("I", "II", "III", "IV")


@dataclass(frozen=True, eq=False)
class Grid:
    """The discretised rod (all arrays float64, scaled units).

    case: 'I'..'IV'; n_edges N; h [R0/2]; tau [time unit].
    s_nodes (N+1,), s_edges (N,); delta_edges (N,) area ratio at edge midpoints;
    J (N,) rotational inertia per edge; mass (n_mass,) node masses (n_mass = N in case I, where
    node N is node 0, else N+1; in cases III, IV mass[0] is unused);
    k_int (N-1,) bending coefficients of the interior joints; k_handle clamp coefficient (0 if none);
    k_seam seam coefficient (case I); winding w (case I); tension a (case II) [scaled force];
    tdiag (N,), toff (N-1,) the force operator T; tcorner its cyclic corner (case I).
    """
    case: str
    n_edges: int
    h: float
    tau: float
    s_nodes: np.ndarray
    s_edges: np.ndarray
    delta_nodes: np.ndarray
    delta_edges: np.ndarray
    J: np.ndarray
    mass: np.ndarray
    k_int: np.ndarray
    k_handle: float
    k_seam: float
    winding: int
    tension: float
    tdiag: np.ndarray
    toff: np.ndarray
    tcorner: float


def build_grid(*, case: str, length: float, n_edges: int, courant: float, delta_nodes: np.ndarray,
               delta_edges: np.ndarray, winding: int = 1, tension: float = 0.0) -> Grid:
    """Assemble the grid arrays. Inputs are assumed valid (checked by :mod:`solvers.whip.simulate`)."""
    N = int(n_edges)
    h = length / N
    tau = courant * h
    s_nodes = np.arange(N + 1) * h
    s_edges = (np.arange(N) + 0.5) * h
    de = np.ascontiguousarray(delta_edges, dtype=float)
    dn = np.ascontiguousarray(delta_nodes, dtype=float)
    J = h * de * de
    em = h * de                                    # edge masses
    k_int = dn[1:-1] ** 2 / h
    if case == "I":
        mass = np.empty(N)
        mass[1:] = 0.5 * (em[:-1] + em[1:])
        mass[0] = 0.5 * (em[0] + em[-1])           # node 0 is node N
        k_handle = 0.0
        # the seam joins a half cell of stiffness delta(L)^2 to one of delta(0)^2: springs in series
        k_seam = 2.0 * dn[0] ** 2 * dn[-1] ** 2 / (h * (dn[0] ** 2 + dn[-1] ** 2))
        # T cyclic: node e (mod N) is the right end of edge e, node e-1 the left end
        right = np.r_[mass[1:], mass[0]]           # m_{e mod N}, e = 1..N
        left = mass                                # m_{e-1}
        tdiag = -(1.0 / right + 1.0 / left)
        toff = 1.0 / right[:-1]
        tcorner = 1.0 / mass[0]
    else:
        mass = np.empty(N + 1)
        mass[1:-1] = 0.5 * (em[:-1] + em[1:])
        mass[-1] = 0.5 * em[-1]
        mass[0] = 0.5 * em[0]
        k_handle = 2.0 * dn[0] ** 2 / h if case in ("II", "III") else 0.0
        k_seam = 0.0
        tdiag = -(1.0 / mass[1:] + 1.0 / mass[:-1])
        if case in ("III", "IV"):
            tdiag[0] = -1.0 / mass[1]              # node 0 pinned: no 1/m_0 term
        toff = 1.0 / mass[1:-1]
        tcorner = 0.0
    return Grid(case=case, n_edges=N, h=h, tau=tau, s_nodes=s_nodes, s_edges=s_edges,
                delta_nodes=dn, delta_edges=de, J=J, mass=mass, k_int=k_int, k_handle=k_handle,
                k_seam=k_seam, winding=int(winding), tension=float(tension), tdiag=tdiag, toff=toff,
                tcorner=tcorner)


# ------------------------------------------------------------------------------------------ pieces

def averages(th_new: np.ndarray, th_old: np.ndarray):
    """C, S of (4.60-4.61) and their derivatives with respect to theta^{n+1}.

    Returns (C, S, dC, dS), arrays of shape (N,). C = cos(m) sinc(d), S = sin(m) sinc(d).
    """
    m = 0.5 * (th_new + th_old)
    d = 0.5 * (th_new - th_old)
    sc = np.sinc(d / np.pi)                        # sin(d)/d
    small = np.abs(d) < 1e-4
    with np.errstate(invalid="ignore", divide="ignore"):
        dsc = np.where(small, -d / 3.0 + d ** 3 / 30.0, (d * np.cos(d) - np.sin(d)) / np.where(small, 1.0, d * d))
    cm, sm = np.cos(m), np.sin(m)
    C = cm * sc
    S = sm * sc
    dC = 0.5 * (-sm * sc + cm * dsc)
    dS = 0.5 * (cm * sc + sm * dsc)
    return C, S, dC, dS


def bending_gradient(g: Grid, th: np.ndarray) -> np.ndarray:
    """dV/dtheta (N,) at one time level."""
    D = np.diff(th)
    kd = g.k_int * D
    out = np.zeros_like(th)
    out[:-1] -= kd
    out[1:] += kd
    if g.k_handle:
        out[0] += g.k_handle * th[0]
    if g.case == "I":
        ds = th[0] + 2.0 * np.pi * g.winding - th[-1]
        out[0] += g.k_seam * ds
        out[-1] -= g.k_seam * ds
    return out


def bending_energy_mixed(g: Grid, th_a: np.ndarray, th_b: np.ndarray) -> float:
    """V^{n+1/2} = sum k D(th_a) D(th_b) / 2 (the leapfrog mixed form; V(th) when th_a = th_b)."""
    v = 0.5 * float(np.dot(g.k_int * np.diff(th_a), np.diff(th_b)))
    if g.k_handle:
        v += 0.5 * g.k_handle * th_a[0] * th_b[0]
    if g.case == "I":
        tw = 2.0 * np.pi * g.winding
        v += 0.5 * g.k_seam * (th_a[0] + tw - th_a[-1]) * (th_b[0] + tw - th_b[-1])
    return v


def apply_T(g: Grid, F: np.ndarray) -> np.ndarray:
    """(T F) for F of shape (N,) or (N, 2)."""
    out = g.tdiag[:, None] * F if F.ndim == 2 else g.tdiag * F
    out = np.array(out)
    off = g.toff[:, None] if F.ndim == 2 else g.toff
    out[:-1] += off * F[1:]
    out[1:] += off * F[:-1]
    if g.case == "I":
        out[0] += g.tcorner * F[-1]
        out[-1] += g.tcorner * F[0]
    return out


def force_rhs(g: Grid) -> np.ndarray:
    """b (N, 2): the known handle term of (M') (case II: F_0/m_0 on edge 1)."""
    b = np.zeros((g.n_edges, 2))
    if g.case == "II":
        b[0, 0] = g.tension / g.mass[0]
    return b


def solve_forces(g: Grid, th_new: np.ndarray, th: np.ndarray, th_old: np.ndarray) -> np.ndarray:
    """F^n (N, 2) from (M') alone, given three angle levels: the thesis's tridiagonal solve (B.14-B.15).

    Cases II-IV only (in case I, T is singular: the uniform part of F is set by the moment equation).
    """
    if g.case == "I":
        raise ValueError("solve_forces: case I has a singular force operator; use the coupled step")
    rhs = g.h / g.tau ** 2 * (np.stack([np.cos(th_new), np.sin(th_new)], 1)
                               - 2 * np.stack([np.cos(th), np.sin(th)], 1)
                               + np.stack([np.cos(th_old), np.sin(th_old)], 1)) - force_rhs(g)
    N = g.n_edges
    ab = np.zeros((3, N))
    ab[0, 1:] = g.toff
    ab[1] = g.tdiag
    ab[2, :-1] = g.toff
    return solve_banded((1, 1), ab, rhs)


def residual(g: Grid, th_new, F, th, th_old, grad_n, b):
    """The 3N residuals of (R) and (M'), scaled to radians, interleaved per edge (rot, mom_x, mom_y)."""
    C, S, _, _ = averages(th_new, th_old)
    t2 = g.tau ** 2
    rot = (th_new - 2 * th + th_old) + t2 / g.J * (grad_n - g.h * (F[:, 1] * C - F[:, 0] * S))
    TF = apply_T(g, F) + b
    mx = (np.cos(th_new) - 2 * np.cos(th) + np.cos(th_old)) - t2 / g.h * TF[:, 0]
    my = (np.sin(th_new) - 2 * np.sin(th) + np.sin(th_old)) - t2 / g.h * TF[:, 1]
    r = np.empty(3 * g.n_edges)
    r[0::3], r[1::3], r[2::3] = rot, mx, my
    return r


def jacobian_band(g: Grid, th_new, F, th_old) -> np.ndarray:
    """The Newton Jacobian of :func:`residual` in LAPACK band storage, shape (7, 3N), (l, u) = (3, 3).

    ``ab[3 + i - j, j] = A[i, j]``. In case I the two cyclic corner pairs are not included
    (see :func:`jacobian_sparse`).
    """
    N = g.n_edges
    C, S, dC, dS = averages(th_new, th_old)
    t2 = g.tau ** 2
    w = t2 * g.h / g.J
    ab = np.zeros((7, 3 * N))
    ab[3, 0::3] = 1.0 - w * (F[:, 1] * dC - F[:, 0] * dS)
    ab[2, 1::3] = w * S
    ab[1, 2::3] = -w * C
    ab[4, 0::3] = -np.sin(th_new)
    ab[5, 0::3] = np.cos(th_new)
    q = -t2 / g.h
    ab[3, 1::3] = q * g.tdiag
    ab[3, 2::3] = q * g.tdiag
    ab[0, 4::3] = q * g.toff
    ab[0, 5::3] = q * g.toff
    ab[6, 1:3 * (N - 1):3] = q * g.toff
    ab[6, 2:3 * (N - 1):3] = q * g.toff
    return ab


def jacobian_sparse(g: Grid, ab: np.ndarray):
    """The band plus the cyclic corners (case I), as a CSC matrix."""
    n = ab.shape[1]
    A = dia_matrix((ab, [3 - r for r in range(7)]), shape=(n, n)).tolil()
    q = -g.tau ** 2 / g.h * g.tcorner
    N = g.n_edges
    for c in (1, 2):
        A[c, 3 * (N - 1) + c] += q
        A[3 * (N - 1) + c, c] += q
    return A.tocsc()


_GBSV = get_lapack_funcs("gbsv", (np.zeros(1),))


def _corner_terms(g: Grid):
    """Case I: the four cyclic corner entries (row, column, value) of the Jacobian."""
    q = -g.tau ** 2 / g.h * g.tcorner
    c = 3 * (g.n_edges - 1)
    return ((1, c + 1, q), (c + 1, 1, q), (2, c + 2, q), (c + 2, 2, q))


def _solve(g: Grid, ab10: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve J dz = r with LAPACK gbsv on the band; case I adds the corners by Woodbury (4 extra RHS)."""
    if g.case != "I":
        _, _, x, info = _GBSV(3, 3, ab10, r, overwrite_ab=1, overwrite_b=1)
    else:
        n = r.shape[0]
        corners = _corner_terms(g)
        rhs = np.zeros((n, 5))
        rhs[:, 0] = r
        for k, (i, _, v) in enumerate(corners):
            rhs[i, k + 1] = v
        _, _, x, info = _GBSV(3, 3, ab10, rhs, overwrite_ab=1, overwrite_b=1)
        y, Z = x[:, 0], x[:, 1:]
        cols = [j for (_, j, _) in corners]
        small = np.eye(4) + Z[cols, :]
        x = y - Z @ np.linalg.solve(small, y[cols])
    if info != 0:
        return np.full(r.shape, np.nan)
    return x


def newton_step(g: Grid, th, th_old, F_guess, *, tol: float, max_iter: int, use_numba: bool = True,
                th_guess=None):
    """Solve (R), (M') for theta^{n+1} and F^n by Newton's method.

    th, th_old: theta^n, theta^{n-1} (N,); F_guess (N, 2); th_guess: first guess of theta^{n+1}
    (default 2 theta^n - theta^{n-1}). use_numba: assemble with the numba kernel (False: the NumPy
    reference :func:`residual` / :func:`jacobian_band`).

    Stopping rule: the iteration stops when the last correction max|delta theta| is below tol, or
    when the correction predicted for the next iteration from the observed quadratic rate,
    K e_k^2 with K = e_k / e_{k-1}^2, is below tol/10 and e_k < 1e-6 (so one solve is saved when
    the next correction would be at rounding level). Returns (th_new, F, iterations, converged,
    last max |delta theta| [rad]).
    """
    th_new = (2 * th - th_old) if th_guess is None else np.array(th_guess, dtype=float)
    F = np.ascontiguousarray(F_guess, dtype=float).copy()
    grad_n = bending_gradient(g, th)
    b = force_rhs(g)
    N = g.n_edges
    err = np.inf
    r = np.empty(3 * N)
    for it in range(1, max_iter + 1):
        ab10 = np.zeros((10, 3 * N), order="F")
        if use_numba:
            from ._kernels import assemble
            assemble(th_new, F, th, th_old, grad_n, g.J, g.h, g.tau, g.tdiag, g.toff, g.tcorner, b, ab10, r)
            rr = r.copy()
        else:
            rr = residual(g, th_new, F, th, th_old, grad_n, b)
            ab10[3:] = jacobian_band(g, th_new, F, th_old)
        dz = _solve(g, ab10, rr)
        dth = dz[0::3]
        th_new = th_new - dth
        F = F - dz.reshape(N, 3)[:, 1:]
        prev, err = err, float(np.max(np.abs(dth)))
        if not np.isfinite(err):
            return th_new, F, it, False, err
        if err < tol:
            return th_new, F, it, True, err
        if np.isfinite(prev) and err < 1e-6 and err < prev and (err / prev ** 2) * err * err < 0.1 * tol:
            return th_new, F, it, True, err
    return th_new, F, max_iter, False, err


def positions_from_angles(g: Grid, th: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Node positions (N+1, 2) from the angles and the handle node position x0 (2,)."""
    X = np.empty((g.n_edges + 1, 2))
    X[0] = x0
    X[1:, 0] = x0[0] + g.h * np.cumsum(np.cos(th))
    X[1:, 1] = x0[1] + g.h * np.cumsum(np.sin(th))
    return X


def handle_update(g: Grid, X0, X0_old, F) -> np.ndarray:
    """X_0^{n+1} from (M) at node 0 (cases I, II); zero for a pinned handle (III, IV)."""
    if g.case in ("III", "IV"):
        return np.zeros(2)
    if g.case == "I":
        net = F[0] - F[-1]
    else:
        net = F[0] - np.array([g.tension, 0.0])
    return 2 * X0 - X0_old + g.tau ** 2 * net / g.mass[0]


def energy_half(g: Grid, th_a, th_b, X_a, X_b) -> tuple[float, float, float, float]:
    """E^{n+1/2} from levels a = n, b = n+1: (total, rotational, translational, bending)."""
    t2 = g.tau ** 2
    rot = 0.5 * float(np.dot(g.J, (th_b - th_a) ** 2)) / t2
    dX = X_b - X_a
    if g.case == "I":
        dX = dX[:-1]                               # node N is node 0
    tr = 0.5 * float(np.dot(g.mass, np.sum(dX * dX, axis=1))) / t2
    if g.case in ("III", "IV"):
        tr = 0.5 * float(np.dot(g.mass[1:], np.sum(dX[1:] ** 2, axis=1))) / t2
    v = bending_energy_mixed(g, th_a, th_b)
    return rot + tr + v, rot, tr, v


def momenta_half(g: Grid, th_a, th_b, X_a, X_b) -> tuple[float, np.ndarray]:
    """Angular momentum about the origin and linear momentum (2,) at n+1/2."""
    m = g.mass
    Xa, Xb = X_a, X_b
    if g.case == "I":
        Xa, Xb = X_a[:-1], X_b[:-1]
    cross = Xa[:, 0] * Xb[:, 1] - Xa[:, 1] * Xb[:, 0]
    L = (float(np.dot(g.J, th_b - th_a)) + float(np.dot(m, cross))) / g.tau
    P = (m[:, None] * (Xb - Xa)).sum(axis=0) / g.tau
    if g.case in ("III", "IV"):
        P = (m[1:, None] * (Xb[1:] - Xa[1:])).sum(axis=0) / g.tau
        L = (float(np.dot(g.J, th_b - th_a)) + float(np.dot(m[1:], cross[1:]))) / g.tau
    return L, P
