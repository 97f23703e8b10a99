"""solvers.perversion: self-contact limits and spring laws."""
import math

import numpy as np
import pytest

from solvers.perversion import (PerversionInputError, RodParams, contact_curve, contact_limit, critical_diameter,
                                helix_allowed, helix_from_kappa, optimal_helix, rhs, upper_branch_tau)
from solvers.perversion import springs
from solvers.perversion.contact import XI_MAX, contact_residuals
from solvers.perversion.system import generic_rhs

P = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)


def test_contact_curve_solves_the_contact_equations():
    xi = np.linspace(math.pi + 1e-3, 2 * math.pi - 1e-3, 200)
    for D in (0.5, 1.0, 2.3):
        k, t = contact_curve(xi, D)
        r1, r2 = contact_residuals(k, t, xi, D)
        assert np.max(np.abs(r1)) < 1e-12 / D ** 2 and np.max(np.abs(r2)) < 1e-12 / D ** 2
    # limits: xi -> pi+ gives kappa = 2/D, tau = 0; xi -> 2 pi- a flat coil (kappa, tau -> 0)
    k, t = contact_curve(np.array([math.pi + 1e-7, 2 * math.pi - 1e-9]), 1.0)
    assert k[0] == pytest.approx(2.0, abs=1e-6) and t[0] == pytest.approx(0.0, abs=1e-3)
    assert k[1] < 1e-3 and t[1] < 1e-6


def test_contact_curve_maximum_and_optimal_helix():
    # EQUATIONS.md A.12: max kappa D = 2.14554 with tau D = 1 at tan xi = xi (xi = 4.49341)
    k, t = contact_curve(XI_MAX, 1.0)
    assert XI_MAX == pytest.approx(4.49341, abs=1e-5)
    assert k == pytest.approx(2.14554, abs=1e-5) and t == pytest.approx(1.0, abs=1e-9)
    xs = np.linspace(math.pi + 1e-6, 2 * math.pi - 1e-6, 100001)
    assert np.max(contact_curve(xs, 1.0)[0]) <= k + 1e-12
    o = optimal_helix()
    assert o.kappa_D == pytest.approx(2.0, abs=1e-12)
    assert o.pitch_over_radius == pytest.approx(2.512, abs=5e-4)      # Maritan et al.'s optimal helix
    assert o.xi == pytest.approx(5.27887, abs=1e-5) and o.tau_D == pytest.approx(0.79961, abs=1e-5)


def test_critical_diameter_D0():
    D0 = critical_diameter(P)
    assert D0 == pytest.approx(2.24, abs=1e-3 + 0.0002)      # thesis Fig. 3.7: "D0 ~ 2.24"
    # at D0 the optimal helix lies on the ellipse and is the self-contact limit
    lim = contact_limit(P, D0)
    assert lim.by == "optimal helix"
    assert lim.kappa_max == pytest.approx(2.0 / D0, rel=1e-9)
    o = optimal_helix()
    assert lim.tau_at == pytest.approx(o.tau_D / D0, rel=1e-9)


@pytest.mark.parametrize("D", [0.3, 1.0, 2.0, 2.5, 3.5])
def test_contact_limit_is_the_boundary_of_the_allowed_helices(D):
    lim = contact_limit(P, D)
    below = lim.kappa_max * (1 - 1e-6)
    above = lim.kappa_max * (1 + 1e-6)
    h = helix_from_kappa(below, P)
    assert helix_allowed(h.kappa, h.tau, D)
    if above < P.kappa_hat:
        h2 = helix_from_kappa(above, P)
        assert not helix_allowed(h2.kappa, h2.tau, D)
    # every ellipse helix with smaller kappa is allowed
    for k in np.linspace(1e-3, below, 40):
        h = helix_from_kappa(k, P)
        assert helix_allowed(h.kappa, h.tau, D)
    expected_by = "local bound" if D > critical_diameter(P) else "contact curve"
    assert lim.by == expected_by
    # T_min is the tension of the limiting helix
    assert lim.T_min == pytest.approx(helix_from_kappa(lim.kappa_max, P).T, rel=1e-10)
    # the upper contact branch is monotone in kappa below the corner
    ks = np.linspace(0.01, 1.99, 30) / D
    assert np.all(np.diff(upper_branch_tau(ks, D)) > 0)


def test_thinner_rods_reach_lower_tensions():
    Ts = [contact_limit(P, D).T_min for D in (3.0, 2.0, 1.0, 0.3, 0.1)]
    assert np.all(np.diff(Ts) < 0)


# ----------------------------------------------------------------------------- springs

@pytest.mark.parametrize("Gamma", [2 / 3, 0.75, 1.0])
def test_perversion_spring_law_matches_the_helices_and_reaches_T_c(Gamma):
    kh, EI1 = 30.0, 2e-3         # 1/m, N m^2
    p = RodParams(kappa_hat=kh, A=1.0, Gamma=Gamma)
    for k in np.linspace(0.02, 0.98, 9) * kh:
        h = helix_from_kappa(k, p)              # scaled units with L = 1 m: T [1/m^2] * EI1 = T [N]
        d = h.tau / h.lam
        assert springs.perversion_spring_tension(d, kappa_hat=kh, Gamma=Gamma, EI1=EI1) == pytest.approx(
            h.T * EI1, rel=1e-10)
        assert springs.perversion_kappa_from_d(d, kappa_hat=kh, Gamma=Gamma) == pytest.approx(k, rel=1e-10)
    # T(1) = T_c = kappa_hat^2 EI1 / Gamma, and T(0) = 0
    assert springs.perversion_spring_tension(1.0, kappa_hat=kh, Gamma=Gamma, EI1=EI1) == pytest.approx(
        kh ** 2 * EI1 / Gamma, rel=1e-13)
    assert springs.perversion_spring_tension(0.0, kappa_hat=kh, Gamma=Gamma, EI1=EI1) == 0.0
    # Hooke constant and the cubic departure: T - h d ~ 2 (1 - Gamma) h d^3
    hk = springs.perversion_hooke_constant(kappa_hat=kh, Gamma=Gamma, EI1=EI1)
    assert hk == pytest.approx(Gamma * kh ** 2 * EI1)
    for d in (1e-2, 2e-2):
        T = springs.perversion_spring_tension(d, kappa_hat=kh, Gamma=Gamma, EI1=EI1)
        assert (T - hk * d) == pytest.approx(2 * (1 - Gamma) * hk * d ** 3, rel=10 * d ** 2 + 1e-6)
        assert springs.perversion_spring_cubic(d, kappa_hat=kh, Gamma=Gamma, EI1=EI1) == pytest.approx(T, rel=1e-3)


def test_helical_spring_law():
    kh, tau0, EI1 = 20.0, 8.0, 1e-3
    d0 = springs.helical_spring_rest_fraction(kappa_hat=kh, tau0=tau0)
    assert springs.helical_spring_tension(d0, kappa_hat=kh, tau0=tau0, EI1=EI1) == pytest.approx(0.0, abs=1e-12)
    # the law is the axial tension of the fixed points of the intrinsically helical rod (Gamma drops out)
    for k in np.linspace(0.2, 0.95, 6) * kh:
        X, T = springs.helical_fixed_point(k, kappa_hat=kh, tau0=tau0)
        for G in (0.7, 1.0):
            res = generic_rhs(X, kappa_u=[kh, 0.0, tau0], stiffness=[1.0, 1.0, G])
            assert np.max(np.abs(res)) < 1e-10
        d = tau0 / math.hypot(k, tau0)
        assert springs.helical_spring_tension(d, kappa_hat=kh, tau0=tau0, EI1=EI1) == pytest.approx(T * EI1, rel=1e-12)
    # Hooke constant by central differences at d0
    hk = springs.helical_hooke_constant(kappa_hat=kh, tau0=tau0, EI1=EI1)
    e = 1e-6
    fd = (springs.helical_spring_tension(d0 + e, kappa_hat=kh, tau0=tau0, EI1=EI1)
          - springs.helical_spring_tension(d0 + 1e-12, kappa_hat=kh, tau0=tau0, EI1=EI1)) / (e - 1e-12)
    assert fd == pytest.approx(hk, rel=1e-4)
    # stiffer than the perversion spring of the same curvature, and T -> inf as d -> 1
    assert hk > springs.perversion_hooke_constant(kappa_hat=kh, Gamma=1.0, EI1=EI1)
    assert springs.helical_spring_tension(1 - 1e-10, kappa_hat=kh, tau0=tau0, EI1=EI1) > 1e3 * hk


def test_rhs_of_the_untwisted_case_agrees_with_generic_rhs_at_helices():
    h = helix_from_kappa(0.4, P)
    np.testing.assert_allclose(rhs(h.X_minus, P), generic_rhs(h.X_minus, kappa_u=[1, 0, 0], stiffness=[1, 1, 0.75]),
                               atol=1e-15)


@pytest.mark.parametrize("call, match", [
    (lambda: springs.perversion_spring_tension(1.2, kappa_hat=1.0, Gamma=0.75, EI1=1.0),
     r"d: must be a finite number in \[0, 1\] \[-\], got 1.2"),
    (lambda: springs.perversion_spring_tension(0.5, kappa_hat=1.0, Gamma=1.5, EI1=1.0),
     r"Gamma: must be a finite number in \(0, 1\] \[-\], got 1.5"),
    (lambda: springs.perversion_spring_tension(0.5, kappa_hat=1.0, Gamma=0.75, EI1=-1.0),
     r"EI1: must be a finite number in \(0, inf\) \[N m\^2\], got -1.0"),
    (lambda: contact_limit(P, 0.0), r"D: must be a finite number in \(0, inf\) \[L\], got 0.0"),
    (lambda: contact_curve(3.0, 1.0), r"xi: must be a finite number in \(3.14159, 6.28319\) \[rad\], got 3.0"),
])
def test_bad_input_is_rejected(call, match):
    with pytest.raises(PerversionInputError, match=match):
        call()
