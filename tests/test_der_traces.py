"""Trace measurements of solvers.der.traces on synthetic traces with known answers."""
import numpy as np
import pytest

from solvers.der.traces import coil_analysis, eq3_coil_radius_bar, meander_analysis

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
    assert eq3_coil_radius_bar(0.0) == pytest.approx(2.0, rel=1e-12)  # kappa_C^3 = 1/8
    k = 1 / eq3_coil_radius_bar(0.69)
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
