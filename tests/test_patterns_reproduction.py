"""The reproductions' trace measurements (coilbench.patterns.reproduction) and the circle fit, on synthetic
traces with known answers."""
import numpy as np
import pytest

from coilbench.patterns.reproduction import coil_analysis, meander_analysis
from solvers.closed_forms import coil_radius_eq3

LGB = 0.033


def _circles(radius_bar, lengths_bar, ds_bar=0.15):
    """Consecutive tangent circular arcs of radius radius_bar L_gb, turning alternately left and right,
    each lengths_bar[i] L_gb long; returned in metres."""
    pts = [np.zeros(2)]
    heading = 0.0
    for k, L in enumerate(lengths_bar):
        sign = 1.0 if k % 2 == 0 else -1.0
        for _ in range(int(round(L / ds_bar))):
            heading += sign * ds_bar / radius_bar
            pts.append(pts[-1] + ds_bar * np.array([np.cos(heading), np.sin(heading)]))
    return np.array(pts) * LGB


def test_eq3_closed_forms():
    assert coil_radius_eq3(0.0)[0] == pytest.approx(2.0, rel=1e-12)  # kappa_C^3 = 1/8
    k = 1 / coil_radius_eq3(0.69)[0]
    assert k * (k - 0.69) ** 2 == pytest.approx(0.125, rel=1e-10) and k > 0.69


def test_coil_radius_and_inversions_of_synthetic_coils():
    tr = _circles(1.3, [40.0])
    c = coil_analysis(tr, LGB)
    assert c["coil_radius_bar"] == pytest.approx(1.3, rel=1e-3)
    assert c["inversions"] == 0
    tr = _circles(1.0, [25.0, 30.0, 30.0, 20.0])
    c = coil_analysis(tr, LGB)
    assert c["inversions"] == 3
    np.testing.assert_allclose(c["inversion_s_bar"], [25.0, 55.0, 85.0], atol=0.5)
    assert c["inversion_length_bar"] == pytest.approx(30.0, abs=0.5)
    assert c["coil_radius_bar"] == pytest.approx(1.0, rel=0.05)  # the reversals themselves blur 1 L_gb


def test_meander_amplitude_and_wavelength_of_a_sinusoid():
    x = np.linspace(0, 100, 4001)
    tr = np.c_[x, 0.8 * np.sin(2 * np.pi * x / 9.5)] * LGB
    m = meander_analysis(tr, LGB, last_bar=60.0)
    assert m["amplitude_bar"] == pytest.approx(0.8, rel=2e-3)
    assert m["wavelength_bar"] == pytest.approx(9.5, rel=2e-3)
    assert m["amplitude_halves_bar"][0] == pytest.approx(0.8, rel=2e-3)


def test_circle_fit_full_circle_with_noise_and_partial_arc():
    from coilbench.patterns.metrics import circle_fit
    rng = np.random.default_rng(1)
    phi = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    pts = np.c_[0.4 + 1.3 * np.cos(phi), -0.7 + 1.3 * np.sin(phi)] + 1e-3 * rng.standard_normal((200, 2))
    (xc, yc), r, rms = circle_fit(pts, geometric=True)
    assert r == pytest.approx(1.3, rel=1e-3)
    assert (xc, yc) == pytest.approx((0.4, -0.7), abs=1e-3)
    assert rms == pytest.approx(1e-3, rel=0.2)
    phi = np.linspace(0.2, 0.2 + np.pi / 2, 15)  # a quarter arc, exact: the algebraic fit alone is biased here
    (xc, yc), r, rms = circle_fit(np.c_[2.0 + 0.8 * np.cos(phi), 1.0 + 0.8 * np.sin(phi)], geometric=True)
    assert r == pytest.approx(0.8, rel=1e-10) and (xc, yc) == pytest.approx((2.0, 1.0), abs=1e-10)
    with pytest.raises(ValueError, match="points: must have shape"):
        circle_fit(np.zeros((2, 2)))


def test_loop_definitions_agree_on_a_circular_coil():
    from coilbench.patterns.reproduction import loop_analysis
    la = loop_analysis(_circles(1.3, [60.0]), LGB)
    assert la["R"]["loop_fit"]["n_loops"] == 6  # (60 - 10) / (2 pi 1.3) = 6.1 loops after the heel
    for name in ("mean_abs_curvature", "median_abs_curvature", "loop_turn", "loop_fit", "loop_half_extent"):
        assert la["R"][name]["value"] == pytest.approx(1.3, rel=3e-3), name  # vertices on R (1 + ds^2/24 R^2)
    assert la["R"]["first_loop_after_inversion"]["value"] is None


def _twisting_coil(a, b, sign, ds_bar=0.1, length_bar=60.0, v=0.02):
    """A coil whose curvature follows |k| = a + b tw with the coiling-sense twist tw = -0.4 + 1.2 s/length
    (L_gb units), turning in the sense sign; its series: deposition time t_i = i dl / v, heel twist
    -sign * tw at time t."""
    dl = ds_bar * LGB
    n = int(round(length_bar / ds_bar)) + 1
    t_node = np.arange(n) * dl / v
    tw = lambda t: -0.4 + 1.2 * t * v / (length_bar * LGB)
    heading = np.concatenate([[0.0], np.cumsum(sign * (a + b * tw(t_node[1:-1] - 0.5 * dl / v)) * ds_bar)])
    pts = np.concatenate([[np.zeros(2)], np.cumsum(ds_bar * np.c_[np.cos(heading), np.sin(heading)], axis=0)])
    ts = np.arange(0.1, t_node[-1] + 0.1, 0.1)
    series = {"t": ts, "deposited_m": (np.floor(ts * v / dl + 1e-9) + 1) * dl, "heel_twist_bar": -sign * tw(ts)}
    return pts * LGB, series, dl


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_zero_twist_radius_of_a_coil_loosening_with_twist(sign):
    """The zero-twist extrapolation recovers 1/a and the slope b, for either coiling sense (mirror invariant)."""
    from coilbench.patterns.reproduction import loop_analysis
    tr, series, dl = _twisting_coil(1.0, -0.3, sign)
    la = loop_analysis(tr, LGB, series, dl)
    z = la["R"]["zero_twist"]
    assert z["value"] == pytest.approx(1.0, rel=5e-3)
    assert z["slope"] == pytest.approx(-0.3, rel=2e-2)
    assert not z["extrapolated"]
    lp = la["loops"]
    assert all(x["sign"] == sign for x in lp)
    assert lp[0]["twist_coil_bar"] < lp[-1]["twist_coil_bar"]  # the twist grows along the trace
    assert lp[0]["R_turn_bar"] < lp[-1]["R_turn_bar"]  # and the loops widen


def test_deposition_times():
    from coilbench.patterns.reproduction import deposition_times
    series = {"t": np.array([0.1, 0.2, 0.3, 0.4]), "deposited_m": np.array([0.01, 0.01, 0.03, 0.04])}
    np.testing.assert_array_equal(deposition_times(5, series, 0.01), [0.1, 0.3, 0.3, 0.4, np.nan])
