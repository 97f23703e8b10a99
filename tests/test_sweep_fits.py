"""Fits of the coiling study's constants, on synthetic data with known constants and known noise.

Each fit must recover its constants, and its reported standard error must be calibrated: over many
noise realisations the spread of the estimates matches the mean reported error (within 25 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from coilbench import fits
from solvers import closed_forms

RNG = np.random.default_rng(20140513)


def _calibrated(make, fit, key, true, n_rep=300):
    est, err = [], []
    for _ in range(n_rep):
        r = fit(*make())
        assert r.status is fits.FitStatus.OK, r.message
        est.append(r.values[key])
        err.append(r.stderr[key])
    est, err = np.array(est), np.array(err)
    # unbiased within 4 standard errors of the mean, and the reported error matches the scatter
    assert abs(est.mean() - true) < 4 * est.std() / np.sqrt(n_rep), (key, est.mean(), true)
    assert est.std() / err.mean() == pytest.approx(1.0, abs=0.25), (key, est.std(), err.mean())
    return est, err


def test_onset_wavelength_recovers_d1_and_beta_with_calibrated_errors():
    h = np.array([8.0, 15, 20, 33, 45, 61, 90, 121])

    def make():
        return h, 1.22 * np.log(h) + 7.14 + RNG.normal(0, 0.03, h.size)
    _calibrated(make, fits.fit_onset_wavelength, "D1", 1.22)
    _calibrated(make, fits.fit_onset_wavelength, "beta", 7.14)
    # exact data: exact constants, zero error
    r = fits.fit_onset_wavelength(h, 1.22 * np.log(h) + 7.14)
    assert r["D1"] == pytest.approx(1.22, abs=1e-12) and r["beta"] == pytest.approx(7.14, abs=1e-12)
    assert r.stderr["D1"] < 1e-10


def test_onset_wavelength_from_the_papers_own_values():
    # EQUATIONS.md C.3: Eq. 6 gives lambda_0 = 10.44, 11.41, 12.16, 12.99 at H_bar = 15, 33, 61, 121
    r = fits.fit_onset_wavelength([15, 33, 61, 121], [10.44, 11.41, 12.16, 12.99])
    assert r["D1"] == pytest.approx(1.22, abs=0.01) and r["beta"] == pytest.approx(7.14, abs=0.03)


def test_decay_exponent_recovers_a_with_calibrated_errors():
    e = np.array([0.02, 0.04, 0.06, 0.1, 0.15, 0.2, 0.3, 0.38])

    def make():
        return e, 3.0 * e ** -0.49 * np.exp(RNG.normal(0, 0.05, e.size))
    _calibrated(make, fits.fit_decay_exponent, "a", 0.49)


def test_amplitude_and_wavelength_fits_recover_eq4_eq5():
    e = np.linspace(0.04, 0.4, 8)
    a0 = 3.26
    r = fits.fit_amplitude(e, a0 * np.sqrt(e))
    assert r["A0"] == pytest.approx(a0, rel=1e-12)
    rp = fits.fit_amplitude(e, a0 * e ** 0.5 * np.exp(RNG.normal(0, 0.02, e.size)), free_exponent=True)
    assert abs(rp["p"] - 0.5) < 4 * rp.stderr["p"]
    w = fits.fit_wavelength(e, a0 * (-2.48 * e + 3.20), a0=a0)
    assert w["C1"] == pytest.approx(-2.48, rel=1e-12) and w["C2"] == pytest.approx(3.20, rel=1e-12)
    assert w["lambda0"] == pytest.approx(a0 * 3.20, rel=1e-12)

    def make():
        return e, a0 * np.sqrt(e) + RNG.normal(0, 0.05, e.size)
    _calibrated(make, fits.fit_amplitude, "A0", a0)


def test_curvature_threshold_recovers_b1_b2_kappa_c_with_calibrated_errors():
    # H_bar = 15 constants of the paper, with lambda_0(0) = 10.62 (the value (B1, B2, kappa_c) imply)
    b1, b2, l00 = 1.76, 11.2, 10.62
    kc = (b2 - l00) / b1 ** 2
    k = np.linspace(0.0, 0.6, 13)

    def make():
        return k, np.where(k < kc, l00, -b1 ** 2 * k + b2) + RNG.normal(0, 0.02, k.size)
    for key, true in (("kappa_c", kc), ("B1", b1), ("B2", b2)):
        _calibrated(make, fits.fit_curvature_threshold, key, true, n_rep=100)
    r = fits.fit_curvature_threshold(k, np.where(k < kc, l00, -b1 ** 2 * k + b2))
    assert r["kappa_c"] == pytest.approx(kc, abs=1e-6)
    # Eq. 8 holds by construction
    assert r["kappa_c"] == pytest.approx((r["B2"] - r["lambda0_0"]) / r["B1"] ** 2, rel=1e-12)


def test_curvature_threshold_refuses_data_without_a_threshold():
    k = np.linspace(0, 0.5, 8)
    r = fits.fit_curvature_threshold(k, 10 + 2 * k)
    assert r.status is fits.FitStatus.FAILED and "does not decrease" in r.message
    assert fits.fit_curvature_threshold(k[:3], k[:3]).status is fits.FitStatus.TOO_FEW_POINTS


def test_slope_through_origin():
    h = np.array([10.0, 20, 40, 80])
    r = fits.fit_slope(h, 0.7 * h + RNG.normal(0, 0.1, 4))
    assert abs(r["m"] - 0.7) < 4 * r.stderr["m"]
    r2 = fits.fit_slope(h, 0.7 * h + 3.0, through_origin=False)
    assert r2["m"] == pytest.approx(0.7) and r2["c"] == pytest.approx(3.0)


def test_phase_boundaries_and_lines_through_the_origin():
    cuts = [(0.3, "meandering"), (0.45, "stretched coiling"), (0.6, "alternating loops"),
            (0.95, "translated coiling"), (2.0, "static coiling")]

    def label(e):
        for hi, name in cuts:
            if e < hi:
                return name
    eps = np.linspace(0.025, 0.975, 39)
    b = fits.phase_boundaries(eps, [label(x) for x in eps])
    assert [(x.lower, x.upper) for x in b] == list(zip(fits.PATTERN_ORDER[1:], fits.PATTERN_ORDER[2:]))
    for x, (hi, _) in zip(b, cuts):
        assert abs(x.eps - hi) <= x.half_width + 1e-12 and x.half_width == pytest.approx(0.0125)
        assert not x.overlap
    # multistability: both patterns over a range -> overlap flagged
    ov = fits.phase_boundaries([0.1, 0.2, 0.3, 0.25, 0.35], ["meandering"] * 3 + ["stretched coiling"] * 2)
    assert ov[0].overlap and ov[0].eps == pytest.approx(0.275) and ov[0].half_width == pytest.approx(0.025)
    # (v, vb) diagram of a pattern that depends on eps only: the lines pass through the origin
    v, vb, lab = [], [], []
    for vv in (0.01, 0.02, 0.03, 0.045):
        for k in range(21):
            v.append(vv)
            vb.append(vv * k / 20)
            lab.append(label(1 - k / 20) if k < 20 else "straight")
    lines = fits.boundary_lines(v, vb, lab)
    ln = lines[("meandering", "stretched coiling")]
    # the cut at eps = 0.3 falls between the grid points 0.25 and 0.30: midpoint 0.275 on every line
    assert ln["c"] == pytest.approx(0.0, abs=1e-12) and ln["eps_b"] == pytest.approx(0.275, abs=1e-9)


def test_closed_forms_match_the_checked_values():
    # EQUATIONS.md C.2: R_C(0) = 2; R_n = 10, 5, 3, 2, 1 -> 1.758, 1.559, 1.345, 1.140, 0.764
    assert closed_forms.coil_radius_eq3(0.0)[0] == pytest.approx(2.0, rel=1e-12)
    got = closed_forms.coil_radius_eq3(1 / np.array([10.0, 5, 3, 2, 1]))
    assert got == pytest.approx([1.758, 1.559, 1.345, 1.140, 0.764], abs=6e-4)
    # C.3: f(0+) = pi; least-squares line on (0, 0.5] has slope -2.49, intercept 3.21 (+-0.02)
    assert closed_forms.f_eps(1e-6) == pytest.approx(np.pi, rel=1e-5)
    e = np.linspace(1e-6, 0.5, 4001)
    s, c = np.polyfit(e, closed_forms.f_eps(e), 1)
    assert s == pytest.approx(-2.49, abs=0.02) and c == pytest.approx(3.21, abs=0.02)
    assert closed_forms.wavelength_eq6(0.0, [15, 33, 61, 121]) == pytest.approx([10.44, 11.41, 12.16, 12.99], abs=0.006)


def test_bad_input_is_refused_naming_the_argument():
    with pytest.raises(ValueError, match=r"fit_onset_wavelength: h_bar must be > 0 \[-\]"):
        fits.fit_onset_wavelength([0, 1, 2], [1, 2, 3])
    with pytest.raises(ValueError, match=r"fit_decay_exponent: tau must have the same length"):
        fits.fit_decay_exponent([0.1, 0.2], [1.0])
    with pytest.raises(ValueError, match=r"fit_slope: y must be finite"):
        fits.fit_slope([1, 2], [1, float("nan")])
    assert fits.fit_onset_wavelength([15, 33], [10, 11]).status is fits.FitStatus.TOO_FEW_POINTS
