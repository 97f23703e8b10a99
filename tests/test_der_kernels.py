"""DER kernels: numba vs NumPy reference, and finite-difference checks of every gradient and Hessian.

The energy used for the finite differences is E(q) with the reference frame carried from the base
state by time-parallel transport, exactly as the Newton solver does. The gradient and Hessian include the
frame-transport (holonomy) terms, so they are exact also off the base state and at large twisting moments.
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


def _twisted_rod(seed, twist):
    """A random rod with its angles relaxed at fixed positions, then theta_2 turned by twist [rad]: a twisting
    moment of about GJ twist / l_vor at the joints of edge 2."""
    rod = _random_rod(seed)
    c = Constraints.for_rod(rod)
    for i in range(rod.n_nodes):
        c.fix_node(rod, i)
    solve_static(rod, constraints=c, env=Environment(gravity=0.0), settings=NewtonSettings(force_tol=1e-13))
    rod.theta[2] += twist
    return rod


def _off_base(rod, seed, size=1e-3):
    """q with the positions moved off the base state by about size [m] (the frames are carried from the base)."""
    q = rod.q()
    pos = np.flatnonzero(np.arange(q.size) % 4 != 3)
    q[pos] += size * np.random.default_rng(seed).normal(size=pos.size)
    return q


@pytest.mark.parametrize("off", [False, True])
def test_exact_gradient_and_hessian_at_large_twisting_moment(off):
    """At a twist of 1 rad at one joint (twisting moment ~ GJ / l_vor), at the base state and 1 mm off it: the
    gradient matches central differences of the energy and the Hessian central differences of the gradient
    to 1e-7 relative (measured 1e-10); the Hessian is symmetric. Without the holonomy terms the Hessian's
    error here was 7.7e-4 relative (at the base state), the skew part of the finite-difference Jacobian."""
    rod = _twisted_rod(3, 1.0)
    q = _off_base(rod, 4) if off else rod.q()
    g, ab, _ = elastic_hessian_banded(rod, q)
    m = rod.material
    assert np.abs(g[3::4]).max() > 0.3 * m.GJ / rod.l_vor[1:-1].max()  # a large twisting moment
    h = 1e-7
    E = np.eye(q.size)
    gfd = np.array([(_energy_ref(rod, q + h * E[i]) - _energy_ref(rod, q - h * E[i])) / (2 * h) for i in range(q.size)])
    assert np.abs(gfd - g).max() < 1e-7 * np.abs(g).max()
    H = _dense(ab, q.size)
    Hfd = _fd_hessian(rod, q)
    assert np.abs(Hfd - H).max() < 1e-7 * np.abs(H).max()
    assert np.abs(Hfd - Hfd.T).max() < 1e-7 * np.abs(H).max()


def test_kernel_matches_reference_off_base():
    """Kernel gradient and Hessian against reference.gradient_hessian with the holonomy terms (t_base)."""
    rod = _twisted_rod(1, 0.7)
    q = _off_base(rod, 2)
    g, ab, _ = elastic_hessian_banded(rod, q)
    x, th = Rod.split(q)
    d1, d2, t, rt = R.update_frames(x, rod.d1, rod.tangent, rod.ref_twist)
    m = rod.material
    gr, Hr = R.gradient_hessian(x, th, d1, d2, rt, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
                                rod.twist_rest, m.EA, m.EI, m.GJ, t_base=rod.tangent)
    np.testing.assert_allclose(g, gr, atol=1e-12 * np.abs(gr).max())
    np.testing.assert_allclose(_dense(ab, rod.n_dofs), Hr, atol=1e-12 * np.abs(Hr).max())
    # and the holonomy terms are not negligible there
    gs, Hs = R.gradient_hessian(x, th, d1, d2, rt, rod.l_rest, rod.l_vor, rod.kappa1_rest, rod.kappa2_rest,
                                rod.twist_rest, m.EA, m.EI, m.GJ)
    assert np.abs(Hs - Hr).max() > 1e-5 * np.abs(Hr).max()


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_joint_kernel_matches_numpy_reference(seed):
    """The allocation-free joint kernel against reference._joint (curvatures, gradients, Hessians), and the
    Hessians are left untouched when not wanted."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        e, f = rng.normal(size=3), rng.normal(size=3)
        frames = [rng.normal(size=3) for _ in range(4)]
        ref = R._joint(e, f, *frames)  # k1, k2, g1, g2, H1, H2, gm, Hm
        for want_hessian in (True, False):
            out = [np.full(8, np.nan), np.full(8, np.nan), np.full((8, 8), np.nan), np.full((8, 8), np.nan),
                   np.full(8, np.nan), np.full((8, 8), np.nan)]
            m1, m2 = np.array([frames[0], frames[2]]), np.array([frames[1], frames[3]])  # edges e, f: rows 0, 1
            k = K._bend_twist_local_into(e, f, m1, m2, 0, 1, *out, np.empty((18, 3)), want_hessian)
            np.testing.assert_allclose(k, ref[:2], rtol=1e-12, atol=1e-12 * np.abs(ref[:2]).max())
            for idx, r in ((0, ref[2]), (1, ref[3]), (4, ref[6])):  # g1, g2, gm
                np.testing.assert_allclose(out[idx], r, rtol=0, atol=1e-12 * np.abs(r).max())
            for idx, r in ((2, ref[4]), (3, ref[5]), (5, ref[7])):  # H1, H2, Hm: written only when wanted
                if want_hessian:
                    np.testing.assert_allclose(out[idx], r, rtol=0, atol=1e-12 * np.abs(r).max())
                else:
                    assert np.all(np.isnan(out[idx]))


def test_banded_ldlt_matches_dense_solve():
    """_kernels.ldlt_band / ldlt_band_solve against reference.ldlt_band_solve on the Newton matrices of a rod
    (positive definite with the mass term, and indefinite: the bare Hessian of a twisted rod), down to one
    free DOF; a zero pivot is reported."""
    rod = _random_rod(4, n=30)
    rng = np.random.default_rng(5)
    for free_count in (None, 1):
        fixed = np.zeros(rod.n_dofs, dtype=bool)
        fixed[:7] = True
        if free_count == 1:
            fixed[:] = True
            fixed[10] = False
        for shift in (1e3, 0.0):
            g, ab, free = elastic_hessian_banded(rod, fixed=fixed)
            ab[K.BAND] += shift * np.abs(ab).max()
            rhs = rng.normal(size=free.size)
            L, D, out = np.zeros((free.size, K.BAND + 1)), np.zeros(free.size), np.zeros(free.size)
            assert K.ldlt_band(ab, free.size, L, D)
            K.ldlt_band_solve(L, D, free.size, rhs, out)
            ref = R.ldlt_band_solve(ab, rhs)
            assert np.abs(out - ref).max() < 1e-9 * np.abs(ref).max(), (shift, free_count)
    assert not K.ldlt_band(np.zeros((2 * K.BAND + 1, 4)), 4, np.zeros((4, K.BAND + 1)), np.zeros(4))


def test_end_moment_kernel_matches_reference():
    rod = _random_rod(6, n=9)
    rng = np.random.default_rng(8)
    edges = np.array([0, 3, 7], dtype=np.int64)
    axes = rng.normal(size=(3, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    vals = rng.normal(size=3)
    pos = np.arange(rod.n_dofs, dtype=np.int64)
    g = np.zeros(rod.n_dofs)
    ab = np.zeros((2 * K.BAND + 1, rod.n_dofs))
    K.end_moments(rod.x, edges, axes, vals, 0.7, g, ab, pos, True)
    K.mirror_band(ab)
    gr, Hr = np.zeros(rod.n_dofs), np.zeros((rod.n_dofs, rod.n_dofs))
    for j, a, v in zip(edges, axes, vals):
        gj, Hj = R.end_moment(rod.x, j, a, 0.7 * v)
        gr += gj
        Hr += Hj
    np.testing.assert_allclose(g, gr, atol=1e-12 * np.abs(gr).max())
    np.testing.assert_allclose(_dense(ab, rod.n_dofs), Hr, atol=1e-12 * np.abs(Hr).max())
    # the reference moment's gradient and Hessian against finite differences of the angle
    x0 = rod.x.copy()
    for j, a, v in zip(edges, axes, vals):
        gj, Hj = R.end_moment(x0, j, a, v)
        q0 = rod.q()
        for i in range(4 * j, 4 * j + 7):
            if i % 4 == 3:
                continue
            dq = np.zeros_like(q0)
            dq[i] = 1e-7
            gp = R.end_moment(Rod.split(q0 + dq)[0], j, a, v)[0]
            gm = R.end_moment(Rod.split(q0 - dq)[0], j, a, v)[0]
            np.testing.assert_allclose((gp - gm) / 2e-7, Hj[:, i], atol=1e-6 * np.abs(Hj).max())


def test_extrapolated_velocity_matches_numpy():
    """_kernels.extrapolated_velocity (the belt's predictor velocity) against NumPy's 2 u0 - u_prev, bit for bit;
    without a history of the same size (an empty or a shorter u_prev) it is u0."""
    rng = np.random.default_rng(11)
    u0, u_prev = rng.normal(size=27), rng.normal(size=27)
    np.testing.assert_array_equal(K.extrapolated_velocity(u0, u_prev), 2.0 * u0 - u_prev)
    for other in (np.zeros(0), u_prev[:23]):
        np.testing.assert_array_equal(K.extrapolated_velocity(u0, other), u0)
