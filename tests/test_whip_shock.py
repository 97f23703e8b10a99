"""Shock envelope of a supersonic path (thesis 4.80-4.91, with the instantaneous speed; EQUATIONS.md B.8)."""
import numpy as np
import pytest

from solvers.whip import WhipInputError
from solvers.whip.shock import mach_angle, shock_fronts


def test_straight_path_gives_the_mach_cone():
    v0, vs, t = 2.5, 1.0, 2.0
    te = np.linspace(0.0, t, 401)
    fronts = shock_fronts(te, np.stack([v0 * te, 0 * te], 1), t, vs)
    assert len(fronts) == 2                                  # upper and lower branch
    mu = mach_angle(v0, vs)
    assert np.sin(mu) == pytest.approx(vs / v0)
    for fr in fronts:
        d = fr[:-1] - np.array([v0 * t, 0.0])                # from the object's current position
        ang = np.arctan2(np.abs(d[:, 1]), -d[:, 0])
        np.testing.assert_allclose(ang, mu, atol=1e-12)
        # (4.84) pointwise
        s = te[:-1]
        np.testing.assert_allclose(fr[:-1, 0], v0 * s + vs ** 2 * (t - s) / v0, atol=1e-12)
        np.testing.assert_allclose(np.abs(fr[:-1, 1]), vs * (t - s) * np.sqrt(1 - vs ** 2 / v0 ** 2), atol=1e-12)


@pytest.mark.parametrize("path", ["circle", "accelerating"])
def test_envelope_is_tangent_to_the_emitted_circles(path):
    """Each front point z(s) lies on the circle emitted at s, and |z - x(s')| - v_s (t - s') is stationary
    at s' = s: the defining property of the envelope (it would fail with the mean speed of 4.89 as OCR'd)."""
    te = np.linspace(0.0, 3.0, 30001)
    if path == "circle":
        om, R = 1.0, 3.0
        x = np.stack([R * np.cos(om * te), R * np.sin(om * te)], 1)
        v = np.stack([-R * om * np.sin(om * te), R * om * np.cos(om * te)], 1)
    else:
        x = np.stack([0.6 * te ** 2, 0.2 * te], 1)
        v = np.stack([1.2 * te, 0.2 + 0 * te], 1)
    vs, t = 1.5, 3.0
    fronts = shock_fronts(te, x, t, vs, velocity=v)
    assert fronts
    sup = np.nonzero(np.hypot(v[:, 0], v[:, 1]) > vs)[0]
    for fr in fronts:
        idx = sup[:len(fr)] if len(fr) == len(sup) else None
        assert idx is not None
        for k in range(50, len(idx) - 50, max(1, len(idx) // 20)):
            i = idx[k]
            if t - te[i] < 0.3:          # keep the finite-difference error (~ g''' dt^2) below 1e-7
                continue
            z = fr[k]
            assert np.hypot(*(z - x[i])) == pytest.approx(vs * (t - te[i]), rel=1e-12)
            g = lambda j: np.hypot(*(z - x[j])) - vs * (t - te[j])
            dg = (g(i + 1) - g(i - 1)) / (te[i + 1] - te[i - 1])
            assert abs(dg) < 1e-6


def test_mean_speed_form_of_4_89_is_not_an_envelope():
    """With cos(beta) = v_s (t - s) / (distance travelled over [s, t]) (the OCR'd 4.89), the point is not
    stationary on the family of circles of an accelerating source; with the instantaneous speed it is."""
    te = np.linspace(0.0, 3.0, 30001)
    x = np.stack([0.6 * te ** 2, 0 * te], 1)
    vs, t, i = 1.0, 3.0, 15000                   # emission at s = 1.5, speed 1.8
    spd = 1.2 * te
    dist = 0.6 * (t ** 2 - te[i] ** 2)
    r = vs * (t - te[i])
    for cb, stationary in ((vs / spd[i], True), (r / dist, False)):
        z = x[i] + r * np.array([cb, np.sqrt(1 - cb * cb)])
        g = lambda j: np.hypot(*(z - x[j])) - vs * (t - te[j])
        dg = (g(i + 1) - g(i - 1)) / (te[i + 1] - te[i - 1])
        assert (abs(dg) < 1e-6) == stationary, dg


def test_subsonic_path_has_no_front_and_bad_input_is_refused():
    te = np.linspace(0, 1, 11)
    assert shock_fronts(te, np.stack([0.5 * te, 0 * te], 1), 1.0, 1.0) == []
    with pytest.raises(WhipInputError, match=r"sound_speed: must be a finite number in \(0, inf\)"):
        shock_fronts(te, np.stack([te, te], 1), 1.0, -1.0)
    with pytest.raises(WhipInputError, match=r"path: must be an array \(k, 2\)"):
        shock_fronts(te, np.zeros((11, 3)), 1.0, 1.0)
    with pytest.raises(WhipInputError, match=r"speed: must be .*supersonic"):
        mach_angle(0.5, 1.0)
