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
            k = K._bend_twist_local_into(e, f, *frames, *out, np.empty((18, 3)), want_hessian)
            np.testing.assert_allclose(k, ref[:2], rtol=1e-12, atol=1e-12 * np.abs(ref[:2]).max())
            for idx, r in ((0, ref[2]), (1, ref[3]), (4, ref[6])):  # g1, g2, gm
                np.testing.assert_allclose(out[idx], r, rtol=0, atol=1e-12 * np.abs(r).max())
            for idx, r in ((2, ref[4]), (3, ref[5]), (5, ref[7])):  # H1, H2, Hm: written only when wanted
                if want_hessian:
                    np.testing.assert_allclose(out[idx], r, rtol=0, atol=1e-12 * np.abs(r).max())
                else:
                    assert np.all(np.isnan(out[idx]))


def test_banded_solve_bitwise_equal_to_scipy_solve_banded():
    from scipy.linalg import solve_banded
    from solvers.der import stepper as S
    rod = _random_rod(4, n=30)
    fixed = np.zeros(rod.n_dofs, dtype=bool)
    fixed[:7] = True
    for n_free_target in (None, 1):
        fx = fixed.copy()
        if n_free_target == 1:
            fx[:] = True
            fx[10] = False
        g, ab, free = elastic_hessian_banded(rod, fixed=fx)
        ab[K.BAND] += 1e3 * np.abs(ab).max()  # well conditioned
        rhs = np.random.default_rng(5).normal(size=free.size)
        ref = solve_banded((K.BAND, K.BAND), ab.copy(), rhs.copy(), overwrite_ab=True, check_finite=False)
        w = S._Work(rod, fx)
        w.ab[:] = ab
        np.testing.assert_array_equal(S._solve_band(w, rhs.copy()), ref)
    # a singular matrix is reported the way scipy reports it (the Newton loop turns it into a FAILED step)
    w = S._Work(rod, fixed)
    w.ab[:] = 0.0
    with pytest.raises(np.linalg.LinAlgError, match="singular matrix"):
        S._solve_band(w, np.ones(w.free.size))


def test_newton_helpers_bitwise_equal_to_numpy_expressions():
    """K.dynamic_residual and K.capped_update against the NumPy expressions of the reference Newton loop."""
    from solvers.der import stepper as S
    rng = np.random.default_rng(7)
    n = 83
    fixed = rng.random(n) < 0.2
    free = np.flatnonzero(~fixed)
    is_theta = (free % 4) == 3
    q, q0, u0, M, grad, fext = (rng.normal(size=n) for _ in range(6))
    sf = np.where(is_theta, 37.5, 1.0)
    c, dt = 3.0, 7e-3
    rf = np.empty(free.size)
    res = K.dynamic_residual(q, free, q0[free], u0[free], M[free], c, dt, dt ** 2, grad, fext[free], sf, rf)
    r = M * (q - q0 - dt * u0) / dt ** 2 + c * M * (q - q0) / dt + grad - fext
    np.testing.assert_array_equal(rf, r[free])
    assert res == float(np.max(np.abs(r[free] * sf)))
    grad_nan = grad.copy()
    grad_nan[free[5]] = np.nan
    assert np.isnan(K.dynamic_residual(q, free, q0[free], u0[free], M[free], c, dt, dt ** 2, grad_nan, fext[free],
                                       sf, rf))
    for scale in (1e-3, 1.0, 10.0):  # trust region inactive, active on angles, active on positions
        dq = scale * rng.normal(size=free.size)
        dq[is_theta] *= 0.4
        q_ref, dq_ref = q.copy(), dq.copy()
        dq_ref *= S._step_cap(dq_ref, free, cap_x=0.8, cap_theta=0.5)
        q_ref[free] += dq_ref
        q_new, dq_new = q.copy(), dq.copy()
        finite, stagnated = K.capped_update(q_new, free, dq_new, np.flatnonzero(~is_theta), np.flatnonzero(is_theta),
                                            0.8, 0.5)
        np.testing.assert_array_equal(q_new, q_ref)
        np.testing.assert_array_equal(dq_new, dq_ref)
        assert finite and stagnated == bool(np.max(np.abs(dq_ref)) < 1e-14 * (1.0 + np.max(np.abs(q_ref))))
    dq = np.zeros(free.size)
    assert K.capped_update(q.copy(), free, dq, np.flatnonzero(~is_theta), np.flatnonzero(is_theta), 0.8, 0.5) \
        == (True, True)
    dq[3] = np.inf
    assert K.capped_update(q.copy(), free, dq, np.flatnonzero(~is_theta), np.flatnonzero(is_theta), 0.8, 0.5)[0] \
        is False
