"""solvers.perversion: the static system, its first integrals and symmetries, helices and linearisation."""
import math

import numpy as np
import pytest

from solvers.perversion import (R1, R2, PerversionInputError, RodParams, first_integrals, generic_rhs,
                                helix_from_kappa, helix_from_tension, jacobian, kappa_from_tension, linearise, rhs,
                                straight_rod_eigenvalues, straight_rod_state, tension_from_kappa)
from solvers.perversion.helix import quartic, tau_from_kappa
from solvers.perversion.system import S12

P = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)
PARAMS = [P, RodParams(kappa_hat=2.0, A=0.5, Gamma=0.9), RodParams(kappa_hat=0.7, A=1.7, Gamma=2 / 3)]


def _random_states(n, seed=0):
    return np.random.default_rng(seed).normal(size=(6, n))


@pytest.mark.parametrize("p", PARAMS)
def test_rhs_matches_cross_product_reference(p):
    X = _random_states(20)
    for x in X.T:
        ref = generic_rhs(x, kappa_u=[p.kappa_hat, 0, 0], stiffness=[1.0, p.A, p.Gamma])
        np.testing.assert_allclose(rhs(x, p), ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("p", PARAMS)
def test_jacobian_matches_central_differences(p):
    X = _random_states(5, seed=1)
    J = jacobian(X, p)
    h = 1e-6
    for m in range(X.shape[1]):
        Jfd = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            Jfd[:, j] = (rhs(X[:, m] + e, p) - rhs(X[:, m] - e, p)) / (2 * h)
        np.testing.assert_allclose(J[:, :, m], Jfd, rtol=1e-8, atol=1e-8)
        np.testing.assert_array_equal(jacobian(X[:, m], p), J[:, :, m])


@pytest.mark.parametrize("p", PARAMS)
def test_first_integrals_have_zero_derivative_along_the_flow(p):
    X = _random_states(50, seed=2)
    f = rhs(X, p)
    h = 1e-6
    for k in range(3):
        grad = np.empty_like(X)
        for j in range(6):
            e = np.zeros((6, 1))
            e[j] = h
            grad[j] = (first_integrals(X + e, p)[k] - first_integrals(X - e, p)[k]) / (2 * h)
        dI = np.sum(grad * f, axis=0)
        assert np.max(np.abs(dI)) < 1e-7, f"I{k + 1} not conserved"


def test_hamiltonian_with_kappa1_minus_kappa_hat_is_not_conserved():
    # EQUATIONS A.2: (kappa1 - kappa_hat)^2 in I1 would differ by -2 kappa_hat kappa1, which is not constant
    X = _random_states(10, seed=3)
    wrong_grad = np.zeros_like(X)
    wrong_grad[3] = -2 * P.kappa_hat
    assert np.max(np.abs(np.sum(wrong_grad * rhs(X, P), axis=0))) > 1e-3


@pytest.mark.parametrize("R", [R1, R2])
def test_reversing_symmetries_map_solutions_to_solutions(R):
    # X(-s) = R X(s) is a solution iff R g(X) = -g(R X)
    X = _random_states(30, seed=4)
    for p in PARAMS:
        np.testing.assert_allclose(R @ rhs(X, p), -rhs(R @ X, p), atol=1e-13)
        # I1, I2 are invariant under both; I3 = F.M is odd under R1 (hence I3 = 0 on an R1-symmetric orbit)
        sign = np.array([1.0, 1.0, -1.0 if R is R1 else 1.0])[:, None]
        np.testing.assert_allclose(first_integrals(R @ X, p), sign * first_integrals(X, p), atol=1e-12)
    # their product is an ordinary symmetry
    for p in PARAMS:
        np.testing.assert_allclose(S12 @ rhs(X, p), rhs(S12 @ X, p), atol=1e-13)


@pytest.mark.parametrize("p", PARAMS)
@pytest.mark.parametrize("frac", [0.01, 0.3, 0.7, 0.99])
def test_helices_are_fixed_points_on_the_ellipse_with_tension_from_the_quartic(p, frac):
    kappa = frac * p.kappa_hat
    h = helix_from_kappa(kappa, p)
    for X in (h.X_plus, h.X_minus):
        assert np.max(np.abs(rhs(X, p))) < 1e-14 * max(1, p.kappa_hat ** 3)
    assert abs(p.Gamma * h.tau ** 2 + h.kappa * (h.kappa - p.kappa_hat)) < 1e-14       # ellipse (3.31)
    assert abs(quartic(h.kappa, h.T, p)) < 1e-13 * p.kappa_hat ** 4                     # quartic (3.33)
    # invariants on the ellipse (A.5)
    I = h.invariants
    kh, G = p.kappa_hat, p.Gamma
    assert I[0] == pytest.approx(2 * (kh - kappa) ** 2 / G + 3 * kh * kappa - 2 * kappa ** 2, rel=1e-13)
    assert I[1] == pytest.approx(h.T ** 2, rel=1e-13)
    assert abs(I[2]) < 1e-14
    np.testing.assert_allclose(first_integrals(h.X_plus, p), I, atol=1e-14)
    # the lab-frame force F = gamma tau (kappa d1 + tau d3) along the helix axis has magnitude T
    assert np.linalg.norm(h.force_at_infinity(-1)) == pytest.approx(h.T, rel=1e-13)
    np.testing.assert_allclose(h.force_at_infinity(-1), h.X_minus[:3], rtol=1e-14)
    np.testing.assert_allclose(h.moment_at_infinity(+1), [kappa - kh, 0, p.Gamma * h.tau], rtol=1e-14)


@pytest.mark.parametrize("p", PARAMS)
def test_kappa_from_tension_inverts_the_quartic_and_is_monotone(p):
    T = np.linspace(0.001, 0.999, 37) * p.T_c
    k = np.array([kappa_from_tension(t, p) for t in T])
    assert np.all(np.diff(k) < 0)
    # brentq solves the quartic to rounding; T(kappa) ~ sqrt(kappa_hat - kappa) near the ring makes the round trip
    # in T ill-conditioned there (dT/dkappa unbounded), hence the looser check on T itself
    assert np.max(np.abs([quartic(kk, t, p) for kk, t in zip(k, T)])) < 1e-14 * p.kappa_hat ** 4
    np.testing.assert_allclose(tension_from_kappa(k, p), T, rtol=1e-9)
    h = helix_from_tension(T[5], p)
    assert h.T == pytest.approx(T[5], rel=1e-12)
    # near onset: T_c - T ~ kappa_hat (4 - 3 Gamma) kappa / (2 Gamma), error O(kappa^2)
    kap = 1e-5 * p.kappa_hat
    lhs = p.T_c - tension_from_kappa(kap, p)
    assert lhs == pytest.approx(p.kappa_hat * (4 - 3 * p.Gamma) * kap / (2 * p.Gamma), rel=1e-4)
    # tau has its maximum kappa_hat/(2 sqrt(Gamma)) at kappa = kappa_hat/2
    assert tau_from_kappa(0.5 * p.kappa_hat, p) == pytest.approx(p.kappa_hat / (2 * math.sqrt(p.Gamma)), rel=1e-14)


def test_critical_tension():
    for p in PARAMS:
        assert p.T_c == pytest.approx(p.kappa_hat ** 2 / p.Gamma)
        assert tension_from_kappa(1e-12 * p.kappa_hat, p) == pytest.approx(p.T_c, rel=1e-10)
        assert tension_from_kappa(p.kappa_hat, p) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("p", PARAMS)
@pytest.mark.parametrize("Pfrac", [0.3, 0.99, 1.01, 2.0])
def test_straight_rod_eigenvalues_closed_form(p, Pfrac):
    Pt = Pfrac * p.T_c
    lin = linearise(straight_rod_state(Pt), p)
    exact = straight_rod_eigenvalues(Pt, p)
    key = lambda z: (round(z.real, 9), round(z.imag, 9))  # noqa: E731
    np.testing.assert_allclose(sorted(lin.eigenvalues, key=key), sorted(exact, key=key), atol=1e-9)
    # below T_c: one hyperbolic pair (from the (F2, kappa1) block) and an oscillatory pair; above: two real pairs
    n = 1 if Pfrac < 1 else 2
    assert lin.n_unstable == n and lin.n_stable == n


@pytest.mark.parametrize("kappa, expected", [
    (0.01, [0.156, 1.125]), (0.05, [0.394, 0.980]), (0.1, [0.702 + 0.204j]), (0.3, [0.670 + 0.630j])])
def test_helix_eigenvalues_match_the_reference_numbers(kappa, expected):
    # EQUATIONS.md A.7 (A = 1, Gamma = 0.75, kappa_hat = 1), quoted to 3 decimals
    h = helix_from_kappa(kappa, P)
    for X in (h.X_plus, h.X_minus):
        lin = linearise(X, P)
        assert (lin.n_unstable, lin.n_stable, lin.n_centre) == (2, 2, 2)
        w = lin.eigenvalues
        np.testing.assert_allclose(np.sort(np.abs(w.real))[:2], 0, atol=1e-12)   # the double zero
        up = w[w.real > 1e-9]
        for e in expected:
            assert np.min(np.abs(up - e)) < 1.5e-3 or np.min(np.abs(up - np.conj(e))) < 1.5e-3
        # the left eigenvectors annihilate the stable eigenspace (projection conditions)
        assert np.max(np.abs(lin.left_unstable @ lin.stable_basis)) < 1e-10


@pytest.mark.parametrize("kw, match", [
    (dict(Gamma=0.0), r"Gamma: must be a finite number in \(0, 1\] \[-\], got 0.0"),
    (dict(Gamma=1.2), r"Gamma: must be a finite number in \(0, 1\] \[-\], got 1.2"),
    (dict(A=0.0), r"A: must be a finite number in \(0, 1000\] \[-\], got 0.0"),
    (dict(A=-1.0), r"A: must be .* got -1.0"),
    (dict(kappa_hat=-1.0), r"kappa_hat: must be a finite number in \(0, inf\) \[1/L\], got -1.0"),
    (dict(kappa_hat=float("nan")), r"kappa_hat: must be .* got nan"),
])
def test_bad_rod_parameters_are_rejected(kw, match):
    with pytest.raises(PerversionInputError, match=match):
        RodParams(**kw)


@pytest.mark.parametrize("T", [0.0, -0.1, 4 / 3, 2.0])
def test_tension_outside_zero_to_T_c_is_rejected(T):
    with pytest.raises(PerversionInputError, match=r"T: must be a finite number in \(0, 1.33333\) "
                                                   r"\[E I1/L\^2\], got " + repr(T)):
        kappa_from_tension(T, P)
    assert issubclass(PerversionInputError, ValueError)
