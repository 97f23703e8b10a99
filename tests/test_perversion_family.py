"""solvers.perversion: natural-parameter continuation of the perversion family in the tension."""
import numpy as np
import pytest

from solvers.perversion import (ContinuationOptions, FamilyStatus, PerversionInputError, RodParams, continue_family,
                                contact_limit)

P = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)


@pytest.fixture(scope="module")
def family():
    return continue_family(P, ContinuationOptions(T_start_fraction=0.999, T_stop_fraction=0.3, n_orbits=12))


def test_family_covers_the_range_and_conserves_invariants(family):
    assert family.status is FamilyStatus.OK, family.message
    assert len(family.orbits) == 12
    assert family.T[0] == pytest.approx(0.999 * P.T_c, rel=1e-12)
    assert family.T[-1] == pytest.approx(0.3 * P.T_c, rel=1e-10)
    assert np.all(np.diff(family.T) < 0) and np.all(np.diff(family.kappa) > 0)
    assert np.max(family.max_invariant_drift) < 1e-8
    for o in family.orbits:
        assert o.ok
        assert abs(o.centre[2] - o.T) < 1e-6
        assert o.end_error() < 1e-6
    # natural-parameter continuation never had to cut a step: no sign of a fold
    assert family.n_halvings == 0


def test_family_orbits_match_direct_solves(family):
    from solvers.perversion import solve_bvp_orbit
    o = family.orbits[3]
    d = solve_bvp_orbit(P, T=o.T)
    np.testing.assert_allclose(o.centre, d.centre, atol=1e-8)


def test_continuation_stops_at_self_contact():
    D = 2.0
    fam = continue_family(P, ContinuationOptions(T_stop_fraction=0.05, n_orbits=10, diameter=D))
    lim = contact_limit(P, D)
    assert fam.contact == lim
    # the orbit's own curvature reaches 2/D before its asymptotic helices touch (T_min(D) = 0.195 T_c)
    assert fam.status is FamilyStatus.LOCAL_CONTACT, fam.message
    assert all(o.max_curvature() < 2.0 / D for o in fam.orbits)
    assert lim.T_min < fam.T_local_contact < fam.T[-1]
    from solvers.perversion import solve_bvp_orbit
    prev = fam.orbits[-1]
    near = solve_bvp_orbit(P, T=fam.T_local_contact, guess=prev)
    assert near.max_curvature() == pytest.approx(2.0 / D, abs=1e-4)


def test_bad_continuation_options():
    with pytest.raises(PerversionInputError, match=r"T_stop_fraction: must be a finite number in \(0, 0.9\) \[-\], "
                                                   r"got 0.95"):
        ContinuationOptions(T_start_fraction=0.9, T_stop_fraction=0.95)
    with pytest.raises(PerversionInputError, match=r"T_start_fraction: must be a finite number in \(0, 1\) \[-\], got 1.0"):
        ContinuationOptions(T_start_fraction=1.0)
    with pytest.raises(PerversionInputError, match=r"n_orbits: must be a finite number in \[2, 10000\] \[-\], got 1"):
        ContinuationOptions(n_orbits=1)


def test_family_for_A_2_gets_past_the_old_twist_bound():
    """A = 2, Gamma = 2/3: the first orbit at 0.999 T_c converges
    only from the tanh guess with kappa2 slaved (A.8's guess stalls), and below 0.27 T_c max |kappa3| exceeds 1.5 tau
    on a smooth family (the old validation rejected that as 'not the monotone perversion' and the family stalled)."""
    p = RodParams(kappa_hat=1.0, A=2.0, Gamma=2.0 / 3.0)
    fam = continue_family(p, ContinuationOptions(T_start_fraction=0.999, T_stop_fraction=0.25, n_orbits=5))
    assert fam.status is FamilyStatus.OK, fam.message
    r = np.array([np.max(np.abs(o.X[5])) / o.helix.tau for o in fam.orbits])
    assert r[0] == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.diff(r) > 0) and r[-1] > 1.5, r
    for o in fam.orbits:   # A.8 checks 1, 2, 6
        assert np.max(o.invariant_drift) < 1e-8 and o.end_error() < 1e-6
        assert abs(o.centre[2] - o.T) < 1e-6
