"""The discrete scheme piece by piece: discrete-gradient averages, numba kernel vs NumPy reference,
Jacobian vs finite differences, the cyclic (Woodbury) solve vs a sparse direct solve, forces from the
tridiagonal solve, and the exact discrete energy identity."""
import numpy as np
import pytest
from scipy.sparse import dia_matrix
from scipy.sparse.linalg import spsolve

from solvers.whip import Numerics, Rod, TravellingLoop, exact_loop, scheme, simulate
from solvers.whip._kernels import assemble


def _grid(case, N=40, L=80.0, taper=0.3):
    rod = Rod(length=L, taper=taper)
    h = L / N
    return scheme.build_grid(case=case, length=L, n_edges=N, courant=0.5,
                             delta_nodes=rod.delta_at(np.arange(N + 1) * h),
                             delta_edges=rod.delta_at((np.arange(N) + 0.5) * h), tension=0.7 if case == "II" else 0.0)


def _state(g, seed=0):
    rng = np.random.default_rng(seed)
    ex = exact_loop(g.s_edges, 0.0, speed=0.5, gamma=6.0, center=0.5 * g.s_edges[-1])["phi"]
    th_old = ex + 1e-2 * rng.standard_normal(g.n_edges)
    th = ex + 1e-2 * rng.standard_normal(g.n_edges)
    th_new = th + 3e-2 * rng.standard_normal(g.n_edges)
    F = rng.standard_normal((g.n_edges, 2))
    return th_new, F, th, th_old


def test_averages_are_exact_discrete_gradients():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-7, 7, 1000), rng.uniform(-7, 7, 1000)
    b[:10] = a[:10]                        # equal levels: the limits cos, sin
    b[10:20] = a[10:20] + 1e-9
    C, S, dC, dS = scheme.averages(a, b)
    m = np.abs(a - b) > 1e-6
    np.testing.assert_allclose((C * (a - b))[m], (np.sin(a) - np.sin(b))[m], rtol=0, atol=1e-14)
    np.testing.assert_allclose((S * (a - b))[m], -(np.cos(a) - np.cos(b))[m], rtol=0, atol=1e-14)
    np.testing.assert_allclose(C[:10], np.cos(a[:10]), atol=1e-15)
    np.testing.assert_allclose(S[:10], np.sin(a[:10]), atol=1e-15)
    # derivatives by central differences
    e = 1e-6
    Cp, Sp, _, _ = scheme.averages(a + e, b)
    Cm, Sm, _, _ = scheme.averages(a - e, b)
    np.testing.assert_allclose(dC, (Cp - Cm) / (2 * e), atol=1e-8)
    np.testing.assert_allclose(dS, (Sp - Sm) / (2 * e), atol=1e-8)


@pytest.mark.parametrize("case", ["I", "II", "III", "IV"])
def test_numba_kernel_matches_numpy_reference(case):
    g = _grid(case)
    th_new, F, th, th_old = _state(g)
    grad = scheme.bending_gradient(g, th)
    b = scheme.force_rhs(g)
    ab10 = np.zeros((10, 3 * g.n_edges), order="F")
    r = np.empty(3 * g.n_edges)
    assemble(th_new, F, th, th_old, grad, g.J, g.h, g.tau, g.tdiag, g.toff, g.tcorner, b, ab10, r)
    np.testing.assert_allclose(r, scheme.residual(g, th_new, F, th, th_old, grad, b), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(ab10[3:], scheme.jacobian_band(g, th_new, F, th_old), rtol=1e-13, atol=1e-15)
    assert np.all(ab10[:3] == 0)


@pytest.mark.parametrize("case", ["I", "II", "III", "IV"])
def test_jacobian_matches_finite_differences(case):
    g = _grid(case, N=12)
    th_new, F, th, th_old = _state(g, seed=3)
    grad = scheme.bending_gradient(g, th)
    b = scheme.force_rhs(g)
    ab = scheme.jacobian_band(g, th_new, F, th_old)
    A = (scheme.jacobian_sparse(g, ab) if case == "I" else
         dia_matrix((ab, [3 - r for r in range(7)]), shape=(3 * g.n_edges,) * 2)).toarray()
    z = np.empty(3 * g.n_edges)
    z[0::3], z[1::3], z[2::3] = th_new, F[:, 0], F[:, 1]

    def res(z):
        return scheme.residual(g, z[0::3], np.stack([z[1::3], z[2::3]], 1), th, th_old, grad, b)
    e = 1e-7
    fd = np.empty_like(A)
    for j in range(z.size):
        dz = np.zeros_like(z)
        dz[j] = e
        fd[:, j] = (res(z + dz) - res(z - dz)) / (2 * e)
    np.testing.assert_allclose(A, fd, atol=1e-7 * max(1.0, np.abs(A).max()))


@pytest.mark.parametrize("case", ["I", "III"])
def test_banded_and_woodbury_solve_match_sparse_direct(case):
    g = _grid(case, N=30)
    th_new, F, th, th_old = _state(g, seed=5)
    ab = scheme.jacobian_band(g, th_new, F, th_old)
    n = 3 * g.n_edges
    A = scheme.jacobian_sparse(g, ab) if case == "I" else dia_matrix((ab, [3 - r for r in range(7)]), shape=(n, n)).tocsc()
    r = np.random.default_rng(7).standard_normal(n)
    ab10 = np.zeros((10, n), order="F")
    ab10[3:] = ab
    x = scheme._solve(g, ab10, r.copy())
    np.testing.assert_allclose(x, spsolve(A, r), rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("case", ["II", "III", "IV"])
def test_newton_forces_equal_the_tridiagonal_force_solve(case):
    """After a converged step, F^n solves (4.57-4.58) at the new angles (the thesis's B.14-B.15)."""
    g = _grid(case, N=60)
    ex = lambda t: exact_loop(g.s_edges, t, speed=0.5, gamma=6.0, center=40.0)["phi"]
    th_old, th = ex(0.0), ex(g.tau)
    th_new, F, its, ok, _ = scheme.newton_step(g, th, th_old, np.zeros((g.n_edges, 2)), tol=1e-13, max_iter=30)
    assert ok
    np.testing.assert_allclose(F, scheme.solve_forces(g, th_new, th, th_old), rtol=1e-8, atol=1e-10)
    th2, F2, _, ok2, _ = scheme.newton_step(g, th, th_old, np.zeros((g.n_edges, 2)), tol=1e-13, max_iter=30,
                                            use_numba=False)
    assert ok2
    np.testing.assert_allclose(th2, th_new, atol=1e-12)


@pytest.mark.parametrize("case", ["I", "II", "III", "IV"])
def test_discrete_energy_identity(case):
    """E^{n+1/2} - E^{n-1/2} = -F_0 . (X_0^{n+1} - X_0^{n-1})/2 exactly (Lemma 4.4.1 as derived in
    solvers.whip.scheme): the energy (+ handle work in case II) is conserved to the Newton tolerance."""
    run = simulate(rod=Rod(length=120.0, taper=0.4), case=case, duration=60.0, handle_tension=0.05 if case == "II" else 0.0,
                   initial=TravellingLoop(speed=0.5, gamma=5.0, center=60.0), numerics=Numerics(n_segments=120), n_frames=0)
    assert run.status.value == "ok"
    e = run["energy"] + run["handle_work"]
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-11
    if case == "II":
        assert np.ptp(run["energy"]) / run["energy"][0] > 1e-4     # the handle does work: E alone changes


@pytest.mark.parametrize("case", ["I", "III", "IV"])
def test_bending_gradient_matches_finite_differences_of_the_energy(case):
    g = _grid(case, N=16)
    th = _state(g, seed=9)[2]
    V = lambda t: scheme.bending_energy_mixed(g, t, t)
    e = 1e-6
    fd = np.array([(V(th + e * np.eye(g.n_edges)[k]) - V(th - e * np.eye(g.n_edges)[k])) / (2 * e)
                   for k in range(g.n_edges)])
    np.testing.assert_allclose(scheme.bending_gradient(g, th), fd, rtol=1e-7, atol=1e-8)
