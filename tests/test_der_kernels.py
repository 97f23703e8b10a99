"""DER kernels: numba vs NumPy reference, and finite-difference checks of every gradient and Hessian.

The energy used for the finite differences is E(q) with the reference frame carried from the base
state by time-parallel transport, exactly as the Newton solver does.
Known property (checked, not hidden): the standard DER Hessian (Bergou 2010 / Jawed primer formulas)
omits second-order frame-transport terms proportional to the twisting moments dE/dtheta. It is exact
(to finite-difference precision) at states with dE/dtheta = 0, and its error elsewhere is bounded by the
twisting moment; Newton then converges linearly-fast instead of quadratically in the twist DOFs.
"""
import numpy as np
import pytest

from solvers.der import (Constraints, Environment, NewtonSettings, Rod, RodMaterial, elastic_hessian_banded,
                         solve_static)
from solvers.der import _kernels as K
from solvers.der import reference as R

MAT = RodMaterial(radius=1e-3, density=1000.0, young=1e6, poisson=0.5)


def _random_rod(seed, n=7):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(size=(n, 3)) * 0.3 + np.array([1.0, 0, 0]), axis=0) * 0.01
    rod = Rod(x, material=MAT)
    rod.theta = rng.normal(size=n - 1) * 0.5
    rod.l_rest = rod.l_rest * (1 + 0.1 * rng.normal(size=n - 1))
    rod._update_rest_derived()
    rod.kappa1_rest[1:-1] = rng.normal(size=n - 2) * 0.2
    rod.kappa2_rest[1:-1] = rng.normal(size=n - 2) * 0.2
    rod.twist_rest[1:-1] = rng.normal(size=n - 2) * 0.2
    return rod


def _energy_ref(rod, q):
    x, th = Rod.split(q)
    d1, d2, t, rt = R.update_frames(x, rod.d1, rod.tangent, rod.ref_twist)
    m = rod.material
    return R.energies(x, th, d1, d2, rt, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
                      rod.twist_rest, m.EA, m.EI, m.GJ).sum()


def _dense(ab, N):
    H = np.zeros((N, N))
    for j in range(N):
        for i in range(max(0, j - K.BAND), min(N, j + K.BAND + 1)):
            H[i, j] = ab[K.BAND + i - j, j]
    return H


def _fd_hessian(rod, q0, h=1e-7):
    N = q0.size
    cols = []
    for i in range(N):
        dq = np.zeros(N)
        dq[i] = h
        cols.append((elastic_hessian_banded(rod, q0 + dq)[0] - elastic_hessian_banded(rod, q0 - dq)[0]) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("seed", [0, 1])
def test_frames_and_curvatures_match_reference(seed):
    rod = _random_rod(seed)
    rng = np.random.default_rng(seed + 10)
    x = rod.x + 1e-3 * rng.normal(size=rod.x.shape)
    ne = rod.n_edges
    d1, d2, t, rt = np.empty((ne, 3)), np.empty((ne, 3)), np.empty((ne, 3)), np.empty(rod.n_nodes)
    K.update_frames(x, rod.d1, rod.tangent, rod.ref_twist, d1, d2, t, rt)
    r = R.update_frames(x, rod.d1, rod.tangent, rod.ref_twist)
    for a, b in zip((d1, d2, t, rt), r):
        np.testing.assert_allclose(a, b, atol=1e-13)
    k = np.zeros((3, rod.n_nodes))
    K.curvatures(x, rod.theta, d1, d2, rt, k[0], k[1], k[2])
    np.testing.assert_allclose(k, np.array(R.curvatures(x, rod.theta, d1, d2, rt)), atol=1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_gradient_hessian_energy_match_reference(seed):
    rod = _random_rod(seed)
    m = rod.material
    g, ab, _ = elastic_hessian_banded(rod)
    gr, Hr = R.gradient_hessian(rod.x, rod.theta, rod.d1, rod.d2, rod.ref_twist, rod.l_rest, rod.l_vor,
                                rod.kappa1_rest, rod.kappa2_rest, rod.twist_rest, m.EA, m.EI, m.GJ)
    scale = np.abs(Hr).max()
    np.testing.assert_allclose(g, gr, atol=1e-12 * np.abs(gr).max())
    np.testing.assert_allclose(_dense(ab, rod.n_dofs), Hr, atol=1e-12 * scale)
    en = R.energies(rod.x, rod.theta, rod.d1, rod.d2, rod.ref_twist, rod.l_rest, rod.l_vor, rod.kappa1_rest,
                    rod.kappa2_rest, rod.twist_rest, m.EA, m.EI, m.GJ)
    np.testing.assert_allclose(rod.elastic_energies(), en, rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_finite_difference(seed):
    """Central differences of the reference energy, h = 1e-7 m: relative error < 1e-6."""
    rod = _random_rod(seed)
    q0 = rod.q()
    g = elastic_hessian_banded(rod)[0]
    h = 1e-7
    gfd = np.empty_like(q0)
    for i in range(q0.size):
        dq = np.zeros_like(q0)
        dq[i] = h
        gfd[i] = (_energy_ref(rod, q0 + dq) - _energy_ref(rod, q0 - dq)) / (2 * h)
    assert np.max(np.abs(gfd - g)) < 1e-6 * np.max(np.abs(g))


@pytest.mark.parametrize("seed", [0, 1])
def test_hessian_finite_difference_at_twist_equilibrium(seed):
    """With dE/dtheta = 0 (theta relaxed, positions held) the Hessian is exact: relative error < 1e-6."""
    rod = _random_rod(seed)
    c = Constraints.for_rod(rod)
    for i in range(rod.n_nodes):
        c.fix_node(rod, i)
    rep = solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=NewtonSettings(force_tol=1e-13))
    assert rep.status == "converged"
    q0 = rod.q()
    g, ab, _ = elastic_hessian_banded(rod)
    assert np.abs(g[3::4]).max() < 1e-12
    H = _dense(ab, q0.size)
    Hfd = _fd_hessian(rod, q0)
    assert np.abs(Hfd - H).max() < 1e-6 * np.abs(H).max()


def test_hessian_finite_difference_general_state_error_scales_with_twisting_moment():
    """Away from twist equilibrium the omitted terms are O(dE/dtheta): the Hessian error shrinks in
    proportion when the twisting moment is scaled down, and stays a small fraction of |H|."""
    errs, moments = [], []
    for f in (1.0, 0.1):
        rod = _random_rod(3)
        c = Constraints.for_rod(rod)
        for i in range(rod.n_nodes):
            c.fix_node(rod, i)
        solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=NewtonSettings(force_tol=1e-13))
        rod.theta[2] += 0.2 * f  # a twisting moment proportional to f
        q0 = rod.q()
        g, ab, _ = elastic_hessian_banded(rod)
        H = _dense(ab, q0.size)
        errs.append(np.abs(_fd_hessian(rod, q0) - H).max() / np.abs(H).max())
        moments.append(np.abs(g[3::4]).max())
    assert errs[0] < 1e-2
    ratio = errs[0] / errs[1]
    assert 5.0 < ratio < 20.0, (errs, moments)
