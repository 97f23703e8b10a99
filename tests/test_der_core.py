"""DER core verification against closed forms (statics). Tolerances are stated per test.

Clamp convention (solvers.der.straight_rod(clamp_offset=True)): the clamped first edge straddles the
clamp point, so the free length is (n_edges - 1/2) dl; this makes the discrete cantilever O(dl^2).
"""
import numpy as np
import pytest
from scipy.linalg import eig_banded
from scipy.optimize import brentq

from solvers.der import (Constraints, DERParameterError, EndMoment, Environment, Loads, NewtonSettings, Rod,
                         RodMaterial, elastic_gradient, elastic_hessian_banded, solve_static, straight_rod)
from solvers.der import _kernels as K

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)
EI = MAT.EI


def _tol(L):
    return 1e-9 * EI / L ** 2


def _cantilever(n, L, *, g=0.0, tip_force=0.0, moment=None, load_steps=1):
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    loads = Loads()
    if tip_force:
        f = np.zeros((rod.n_nodes, 3))
        f[-1, 2] = -tip_force
        loads.force = f
    if moment is not None:
        loads.moments = [EndMoment(edge=rod.n_edges - 1, axis=np.array([0.0, -1.0, 0.0]), moment=moment)]
    rep = solve_static(rod, constraints=c, env=Environment(gravity=g), loads=loads, load_steps=load_steps,
                       settings=NewtonSettings(force_tol=_tol(L), max_iter=50))
    assert rep.status == "converged", rep.message
    return rod


def test_cantilever_tip_load_small_deflection_second_order_in_dl():
    """delta = P L^3 / (3 EI): error < 0.1 % at 40 segments, and error ratio ~4 when dl halves."""
    L, P = 0.01, 1e-6  # delta/L = 5e-6: geometric nonlinearity negligible
    theory = P * L ** 3 / (3 * EI)
    errs = []
    for n in (10, 20, 40):
        rod = _cantilever(n, L, tip_force=P)
        errs.append(abs(-rod.x[-1, 2] / theory - 1))
    assert errs[-1] < 1e-3
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), orders


def test_cantilever_own_weight_small_deflection():
    """delta = q L^4 / (8 EI), q = rho A g: error < 0.1 % at 40 segments, second order in dl."""
    L = 0.01
    theory = MAT.density * MAT.area * 9.81 * L ** 4 / (8 * EI)
    errs = []
    for n in (20, 40):
        rod = _cantilever(n, L, g=9.81)
        errs.append(abs(-rod.x[-1, 2] / theory - 1))
    assert errs[-1] < 1e-3
    assert 1.8 < np.log2(errs[0] / errs[1]) < 2.2


def test_end_moment_rolls_cantilever_into_full_circle():
    """M = 2 pi EI / L closes the rod into a circle: tip back at the clamp within 1 % of L at 40 segments,
    tip tangent back along +x (to O(dl)), uniform curvature (spread < 1e-6), closure error second order in dl."""
    L = 0.01
    gaps = []
    for n in (20, 40):
        rod = _cantilever(n, L, moment=2 * np.pi * EI / L, load_steps=10)
        gaps.append(np.linalg.norm(rod.x[-1]) / L)
        k1 = rod.curvatures()[0][1:-1]
        assert np.ptp(k1) < 1e-6 * np.abs(k1).mean()
    assert gaps[-1] < 0.01
    dl = rod.l_rest[0]
    assert rod.tangent[-1] @ np.array([1.0, 0, 0]) > np.cos(4 * np.pi * dl / L)  # last edge sits at s = L - dl/2
    assert 1.8 < np.log2(gaps[0] / gaps[1]) < 2.2


def _buckling_min_eigenvalue(n, L, P):
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n, material=MAT, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.fix_node(rod, 0)
    c.fix_node(rod, n, components=(1, 2))
    c.fix_edge(rod, 0)
    f = np.zeros((n + 1, 3))
    f[-1, 0] = -P
    rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0), loads=Loads(force=f),
                       settings=NewtonSettings(force_tol=_tol(L)))
    assert rep.status == "converged"
    _, ab, _ = elastic_hessian_banded(rod, fixed=c.fixed)
    return eig_banded(ab[K.BAND:], lower=True, eigvals_only=True, select="i", select_range=(0, 0))[0]


def test_euler_buckling_pinned_column():
    """Critical load of a pinned-pinned column = pi^2 EI / L^2 within 1 % (20 segments); the load where
    the smallest eigenvalue of the constrained banded Hessian crosses zero."""
    L = 0.1
    Pe = np.pi ** 2 * EI / L ** 2
    errs = []
    for n in (10, 20):
        Pc = brentq(lambda P: _buckling_min_eigenvalue(n, L, P), 0.5 * Pe, 1.5 * Pe, xtol=1e-9 * Pe)
        errs.append(abs(Pc / Pe - 1))
    assert errs[1] < 0.01
    assert errs[1] < errs[0]


def test_uniform_twist_torque():
    """Ends twisted by Phi: theta linear along the rod, torque = GJ Phi / L (L between the end edges'
    midpoints) to 1e-9 relative."""
    n, L, Phi = 12, 0.05, 1.3
    rod = straight_rod([0, 0, 0], [0.3, 0.4, 1.0], L, n, material=MAT)
    c = Constraints.for_rod(rod)
    for i in range(rod.n_nodes):
        c.fix_node(rod, i)
    c.fix_edge(rod, 0, 0.0)
    c.fix_edge(rod, n - 1, Phi)
    rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=NewtonSettings(force_tol=1e-14))
    assert rep.status == "converged"
    Lt = L * (n - 1) / n
    torque = elastic_gradient(rod)[4 * (n - 1) + 3]
    assert torque == pytest.approx(MAT.GJ * Phi / Lt, rel=1e-9)
    np.testing.assert_allclose(rod.theta, np.linspace(0, Phi, n), atol=1e-9)


def _rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    S = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * S + (1 - np.cos(angle)) * S @ S


def _curly_rod(seed=0, n=9):
    rng = np.random.default_rng(seed)
    x = np.cumsum(np.array([1.0, 0, 0]) + 0.5 * rng.normal(size=(n, 3)), axis=0) * 0.01
    rod = Rod(x, material=MAT)
    rod.theta = rng.normal(size=n - 1)
    return rod


def test_no_elastic_force_under_rigid_motion():
    """A rod at its rest shape, rigidly rotated and translated, has zero elastic force and torque
    (< 1e-9 of the force scale EI/dl^2), and the energy of any shape is invariant (1e-12 relative)."""
    rod = _curly_rod()
    rod.set_rest_to_current()
    R = _rotation([1, 2, 3], 0.9)
    moved = Rod(rod.x @ R.T + np.array([0.3, -1.0, 2.0]), material=MAT, d1=rod.d1 @ R.T, theta=rod.theta)
    for attr in ("l_rest", "kappa1_rest", "kappa2_rest", "twist_rest"):
        setattr(moved, attr, getattr(rod, attr).copy())
    moved._update_rest_derived()
    scale = EI / np.mean(rod.l_rest) ** 2
    assert np.abs(elastic_gradient(rod)).max() < 1e-9 * scale
    assert np.abs(elastic_gradient(moved)).max() < 1e-9 * scale
    # invariance of the energy of a stressed shape
    rod2 = _curly_rod(1)
    rod2.kappa1_rest[1:-1] = 0.1
    e0 = rod2.elastic_energies()
    moved2 = Rod(rod2.x @ R.T, material=MAT, d1=rod2.d1 @ R.T, theta=rod2.theta)
    moved2.kappa1_rest[:] = rod2.kappa1_rest
    np.testing.assert_allclose(moved2.elastic_energies(), e0, rtol=1e-12)
    g0, g1 = elastic_gradient(rod2), elastic_gradient(moved2)
    np.testing.assert_allclose(np.column_stack([g1[0::4], g1[1::4], g1[2::4]]),
                               np.column_stack([g0[0::4], g0[1::4], g0[2::4]]) @ R.T, atol=1e-10 * np.abs(g0).max())
    np.testing.assert_allclose(g1[3::4], g0[3::4], atol=1e-10 * np.abs(g0).max())


def test_natural_curvature_rest_shape_is_a_stress_free_circle_arc():
    """A rod with kappa_n relaxes, without gravity, to a planar arc of curvature kappa_n (1e-6)."""
    kn, L, n = 50.0, 0.05, 20
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n, material=RodMaterial(radius=1.6e-3, density=1180.0,
                       young=1.3e6, kappa_n=kn), d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    for frac in (0.25, 0.5, 0.75, 1.0):  # continuation in the rest curvature
        rod.set_natural_curvature(frac * kn)
        rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0),
                           settings=NewtonSettings(force_tol=_tol(L), max_iter=60))
        assert rep.status == "converged", rep.message
    # circle through the nodes: radius from three nodes
    a, b, cc = rod.x[1], rod.x[n // 2], rod.x[-1]
    R = np.linalg.norm(a - b) * np.linalg.norm(b - cc) * np.linalg.norm(cc - a) / (
        2 * np.linalg.norm(np.cross(b - a, cc - a)))
    dl = rod.l_rest[0]
    R_discrete = dl / (2 * np.sin(np.arctan(0.5 * 2 * np.tan(0.5 * kn * dl))))  # polygon inscribed radius
    assert R == pytest.approx(R_discrete, rel=1e-6)
    assert R == pytest.approx(1 / kn, rel=2e-3)
    assert np.abs(rod.x[:, 1]).max() < 1e-12  # planar; curvature along m1 = +z
    assert rod.x[-1, 2] > 0


def test_bad_parameters_are_refused_with_unit_and_range():
    with pytest.raises(DERParameterError, match=r"radius: must be a finite number in \(0, 1\] \[m\], got -1"):
        RodMaterial(radius=-1, density=1.0, young=1.0)
    with pytest.raises(DERParameterError, match=r"young: .* \[Pa\], got nan"):
        RodMaterial(radius=1e-3, density=1.0, young=float("nan"))
    with pytest.raises(DERParameterError, match=r"force_tol: .* \[N\], got 0"):
        NewtonSettings(force_tol=0)
    with pytest.raises(DERParameterError, match=r"x: must have shape \(n_nodes >= 3, 3\) \[m\]"):
        Rod(np.zeros((2, 3)), material=MAT)
    with pytest.raises(DERParameterError, match="zero-length edge at index 1"):
        Rod(np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0.0]]), material=MAT)
