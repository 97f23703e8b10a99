"""solvers.perversion: the heteroclinic orbit (BVP and shooting), its centreline, and the normal form.

Tolerances: first integrals 1e-8, F3(0) = T and lab force 1e-6, total twist 1e-10,
axial advance tau/lambda 1e-4, normal form 2 % for kappa <= 0.02 kappa_hat.
"""
import math

import numpy as np
import pytest

from solvers.perversion import (BVPOptions, OrbitStatus, PerversionInputError, RodParams, first_integrals,
                                reconstruct_centreline, shoot_orbit, solve_bvp_orbit)
from solvers.perversion import normal_form as nf

P = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)


@pytest.fixture(scope="module")
def orbits():
    """BVP orbits: direct solves at small kappa, and natural-parameter continuation up to kappa = 0.8."""
    out = {k: solve_bvp_orbit(P, kappa=k) for k in (0.01, 0.1, 0.3)}
    prev = out[0.3]
    for k in np.linspace(0.35, 0.8, 10):
        prev = solve_bvp_orbit(P, kappa=float(k), guess=prev)
        assert prev.ok, prev.message
    out[0.8] = prev
    out["A=0.5"] = solve_bvp_orbit(RodParams(kappa_hat=1.0, A=0.5, Gamma=0.75), kappa=0.1)
    out["Gamma=0.9,kh=2"] = solve_bvp_orbit(RodParams(kappa_hat=2.0, A=1.0, Gamma=0.9), T=4.0)
    return out


@pytest.fixture(scope="module")
def centrelines(orbits):
    return {k: reconstruct_centreline(o, n=4001) for k, o in orbits.items()}


KEYS = [0.01, 0.1, 0.3, 0.8, "A=0.5", "Gamma=0.9,kh=2"]


@pytest.mark.parametrize("key", KEYS)
def test_bvp_converges_to_the_heteroclinic(orbits, key):
    o = orbits[key]
    assert o.status is OrbitStatus.OK, o.message
    assert o.end_error() < 1e-6                 # |X(+-S) - X-+| (A.8 check 6)


@pytest.mark.parametrize("key", KEYS)
def test_first_integrals_constant_and_equal_to_helix_values(orbits, key):
    o = orbits[key]
    assert np.max(o.invariant_drift) < 1e-8
    # also between the mesh nodes, on the solver's interpolant
    s = np.linspace(-o.S, o.S, 20001)
    I = first_integrals(o.interp(s), o.p)
    assert np.max(np.abs(I - o.helix.invariants[:, None])) < 1e-8
    assert abs(o.helix.invariants[2]) < 1e-14    # I3 = 0 on the ellipse


@pytest.mark.parametrize("key", KEYS)
def test_centre_force_is_the_tension(orbits, key):
    o = orbits[key]
    assert abs(o.centre[2] - o.T) < 1e-6        # F3(0) = T from the quartic
    np.testing.assert_allclose(o.centre[[0, 1, 5]], 0.0, atol=1e-12)   # the R1 section


def test_centre_point_reference_values(orbits):
    # EQUATIONS.md A.8: kappa = 0.1 gives X(0) = (0, 0, 1.21777, 0.00847, 0.06617, 0); kappa = 0.3 gives
    # T = 0.992431 = F3(0); kappa = 0.8 has max kappa1 = 0.916
    np.testing.assert_allclose(orbits[0.1].centre, [0, 0, 1.21777, 0.00847, 0.06617, 0], atol=6e-6)
    assert orbits[0.3].centre[2] == pytest.approx(0.992431, abs=1e-6)
    assert np.max(orbits[0.8].X[3]) == pytest.approx(0.916, abs=5e-4)


@pytest.mark.parametrize("key", KEYS)
def test_lab_force_constant_with_magnitude_T(centrelines, orbits, key):
    c, o = centrelines[key], orbits[key]
    Fl = c.F_lab
    np.testing.assert_allclose(Fl[0], Fl[-1], atol=1e-6)
    np.testing.assert_allclose(Fl, np.tile([0.0, 0.0, o.T], (len(Fl), 1)), atol=1e-6)
    assert np.max(np.abs(np.linalg.norm(Fl, axis=1) - o.T)) < 1e-6
    # the frame stays orthonormal
    RtR = np.einsum("nji,njk->nik", c.R, c.R)
    assert np.max(np.abs(RtR - np.eye(3))) < 1e-8


@pytest.mark.parametrize("key", KEYS)
def test_total_twist_is_zero(orbits, key):
    # int kappa3 ds over the orbit; zero because the orbit is R1-symmetric (kappa3 odd), which the BVP imposes
    o = orbits[key]
    assert abs(o.total_twist()) < 1e-10
    assert np.max(np.abs(o.X[5])) > 0.9 * o.helix.tau      # ... and not because kappa3 vanishes


@pytest.mark.parametrize("key", KEYS)
def test_far_field_axial_advance_is_tau_over_lambda(centrelines, orbits, key):
    c, o = centrelines[key], orbits[key]
    h = o.helix
    far = np.abs(c.s) > 0.8 * o.S
    assert np.max(np.abs(c.axial_advance()[far] - h.tau / h.lam)) < 1e-4
    # from positions: the axial rise over one helical turn 2 pi/lambda at each end
    turn = 2 * math.pi / h.lam
    for sgn in (1, -1):
        s_end = sgn * o.S
        i_end = np.argmin(np.abs(c.s - s_end))
        i_turn = np.argmin(np.abs(c.s - (s_end - sgn * turn)))
        rise = (c.x[i_end, 2] - c.x[i_turn, 2]) / (c.s[i_end] - c.s[i_turn])
        assert abs(rise - h.tau / h.lam) < 1e-4
    # and the two ends have opposite handedness: the torsion kappa3 -> +-tau
    assert c.kappa[0, 2] == pytest.approx(h.tau, abs=1e-6) and c.kappa[-1, 2] == pytest.approx(-h.tau, abs=1e-6)


def test_half_length_truncation_does_not_change_the_orbit():
    a = solve_bvp_orbit(P, kappa=0.2, options=BVPOptions(S_factor=16))
    b = solve_bvp_orbit(P, kappa=0.2, options=BVPOptions(S_factor=36))
    np.testing.assert_allclose(a.centre, b.centre, atol=1e-9)


def test_scale_invariance():
    # (F, kappa, s) -> (l^2 F, l kappa, s/l) maps solutions to solutions (thesis 2.3)
    a = solve_bvp_orbit(P, kappa=0.25)
    b = solve_bvp_orbit(RodParams(kappa_hat=2.0, A=1.0, Gamma=0.75), kappa=0.5)
    np.testing.assert_allclose(b.centre, a.centre * [4, 4, 4, 2, 2, 2], atol=1e-9)
    s = np.linspace(0, 10, 11)
    np.testing.assert_allclose(b.interp(s / 2), 2 * a.interp(s) * [[2], [2], [2], [1], [1], [1]], atol=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("kappa", [0.1, 0.3])
def test_bvp_and_shooting_agree(orbits, kappa):
    sh = shoot_orbit(P, kappa=kappa)
    assert sh.status is OrbitStatus.OK, sh.message
    b = orbits[kappa]
    np.testing.assert_allclose(sh.centre, b.centre, atol=1e-7)
    s = np.linspace(-0.5 * sh.S, 0.5 * sh.S, 201)
    np.testing.assert_allclose(sh.interp(s), b.interp(s), atol=1e-7)
    assert np.max(sh.invariant_drift) < 1e-8


@pytest.mark.parametrize("kappa", [0.005, 0.01, 0.02])
def test_normal_form_profile_within_two_percent_near_onset(kappa):
    o = solve_bvp_orbit(P, kappa=kappa)
    assert nf.profile_error(o) < 0.02


def test_normal_form_error_vanishes_linearly_in_kappa():
    e = [nf.profile_error(solve_bvp_orbit(P, kappa=k)) for k in (0.005, 0.01, 0.02)]
    assert e[1] / e[0] == pytest.approx(2.0, rel=0.05)
    assert e[2] / e[1] == pytest.approx(2.0, rel=0.05)
    # an asymmetric section (A = 0.5) too
    assert nf.profile_error(solve_bvp_orbit(RodParams(kappa_hat=1.0, A=0.5, Gamma=0.75), kappa=0.01)) < 0.02


def test_normal_form_coefficients_and_quadrature():
    o = solve_bvp_orbit(P, kappa=0.005)
    c = nf.coefficients(o.T, P)
    assert c.x_inf == pytest.approx(o.helix.tau, rel=0.01)          # fixed points ~ the asymptotic torsions
    s = np.linspace(-50, 50, 101)
    # the tension form and the tau form of the profile agree to O(kappa)
    assert np.max(np.abs(nf.kappa3_profile_from_tension(s, o.T, P) - nf.kappa3_profile(s, o.helix))) < 0.01 * c.x_inf
    # beta -> 0 limit of the quadrature is the tanh
    x0 = nf.heteroclinic_profile_beta(s, psi=c.psi, alpha=c.alpha, beta=0.0)
    np.testing.assert_allclose(x0, -c.x_inf * np.tanh(0.5 * c.rho * s), atol=1e-9 * c.x_inf)
    xb = nf.heteroclinic_profile_beta(s, psi=c.psi, alpha=c.alpha, beta=1e-3)
    assert np.max(np.abs(xb - x0)) < 1e-3 * c.x_inf


def test_bad_orbit_input_is_rejected():
    with pytest.raises(PerversionInputError, match=r"T, kappa: give exactly one"):
        solve_bvp_orbit(P)
    with pytest.raises(PerversionInputError, match=r"T: must be a finite number in \(0, 1.33333\)"):
        solve_bvp_orbit(P, T=1.5)
    with pytest.raises(PerversionInputError, match=r"kappa: must be a finite number in \(0, 1\) \[1/L\], got 1.0"):
        shoot_orbit(P, kappa=1.0)
    with pytest.raises(PerversionInputError, match=r"S_factor: must be a finite number in \[6, 200\] \[-\], got 2"):
        BVPOptions(S_factor=2)
