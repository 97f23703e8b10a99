"""Trace metrics: closed forms for sinusoids, trochoids, Lissajous loops, circles, and bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import j0

from coilbench.patterns.metrics import trace_metrics
from coilbench.patterns.synthetic import alternating_trace, sine_trace, trochoid_trace
from coilbench.schema import ConfigError

LGB = 0.033  # m


def _rigid(xy, angle, shift):
    c, s = math.cos(angle), math.sin(angle)
    return xy @ np.array([[c, s], [-s, c]]) + np.asarray(shift)


@pytest.mark.parametrize("A,lam", [(0.05, 9.0), (1.3, 10.4), (3.0, 12.0)])
def test_sine_amplitude_and_wavelength_by_fit_and_spectrum(A, lam):
    m = trace_metrics(sine_trace(amplitude=A, wavelength=lam, periods=8, lgb=LGB), LGB)
    # semi-amplitude (Eq. S3) and wavelength, 0.2 % by fit and 0.5 % by spectrum
    assert m["amplitude_bar"] == pytest.approx(A, rel=2e-3)
    assert m["wavelength_bar"] == pytest.approx(lam, rel=2e-3)
    assert m["amplitude_spec_bar"] == pytest.approx(A, rel=5e-3)
    assert m["wavelength_spec_bar"] == pytest.approx(lam, rel=5e-3)
    assert m["amplitude_pp_bar"] == pytest.approx(2 * A, rel=5e-3)
    assert m["loop_count"] == 0 and m["self_crossings"] == 0 and m["inversions"] == 0
    assert m["coil_radius_bar"] is None and m["coil_spacing_bar"] is None


def test_sine_with_position_noise():
    rng = np.random.default_rng(3)
    xy = sine_trace(amplitude=1.0, wavelength=10.0, periods=8, lgb=LGB)
    xy = xy + rng.normal(0, 0.01 * LGB, xy.shape)
    m = trace_metrics(xy, LGB)
    assert m["amplitude_bar"] == pytest.approx(1.0, rel=1e-2)
    assert m["wavelength_bar"] == pytest.approx(10.0, rel=1e-2)


def test_metrics_invariant_under_rigid_motion_and_units():
    xy = trochoid_trace(drift=0.6, radius=1.4, loops=6, lgb=LGB)
    a = trace_metrics(xy, LGB, steady_from=0.0)
    b = trace_metrics(_rigid(xy, 2.1, (0.3, -1.2)), LGB, steady_from=0.0)
    c = trace_metrics(xy * 10.0, LGB * 10.0, steady_from=0.0)  # same shape in other units
    for other in (b, c):
        for k, v in a.items():
            if isinstance(v, float):
                assert other[k] == pytest.approx(v, rel=1e-6, abs=1e-9), k
            else:
                assert other[k] == v, k


def test_meander_about_to_fold_sine_generated_curve():
    # theta(s) = Theta sin(2 pi s / l): the mean drift per unit length is J0(Theta), so the wavelength
    # along the drift is l J0(Theta) (exact); Theta = 1.9 rad runs backwards but does not cross itself
    Theta, ell, ds = 1.9, 12.0, 0.002
    s = np.arange(0, 10 * ell, ds)
    th = Theta * np.sin(2 * np.pi * s / ell)
    xy = np.column_stack([np.cumsum(np.cos(th)), np.cumsum(np.sin(th))]) * ds * LGB
    m = trace_metrics(xy, LGB)
    assert m["self_crossings"] == 0
    assert m["drift_ratio"] == pytest.approx(j0(Theta), rel=1e-2)
    assert m["wavelength_bar"] == pytest.approx(ell * j0(Theta), rel=1e-2)


@pytest.mark.parametrize("sense", [1, -1])
def test_trochoid_loops_count_side_and_spacing(sense):
    a, R, n = 0.5, 1.5, 8
    m = trace_metrics(trochoid_trace(drift=a, radius=R, loops=n, sense=sense, lgb=LGB), LGB, steady_from=0.0)
    assert m["loop_count"] == n
    assert (m["loops_left"], m["loops_right"]) == ((n, 0) if sense > 0 else (0, n))
    assert m["inversions"] == 0
    assert m["coil_spacing_bar"] == pytest.approx(2 * np.pi * a, rel=1e-3)
    assert m["loop_alternation"] == 0.0


def test_alternating_loops_reverse_at_every_loop():
    a, b, c, periods = 1.0, 1.0, 3.0, 5
    m = trace_metrics(alternating_trace(a=a, b=b, c=c, periods=periods, lgb=LGB), LGB, steady_from=0.0)
    assert m["loop_count"] == 2 * periods
    assert m["loops_left"] == m["loops_right"] == periods
    assert m["inversions"] == 2 * periods - 1
    assert m["loop_alternation"] == 1.0
    # reversals are half a period of arclength apart; the period's arclength by quadrature
    t = np.linspace(0, 2 * np.pi, 200001)
    speed = np.hypot(a + 2 * b * np.cos(2 * t), c * np.cos(t))
    period_len = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))
    assert m["inversion_length_bar"] == pytest.approx(period_len / 2, rel=1e-2)
    assert m["coil_spacing_bar"] == pytest.approx(np.pi * a, rel=2e-2)


@pytest.mark.parametrize("R", [1.0, 2.0])
def test_static_coil_radius(R):
    t = np.linspace(0, 2 * np.pi * 6, 6000)
    xy = np.column_stack([R * np.cos(t) + 0.002 * t, R * np.sin(t)]) * LGB
    m = trace_metrics(xy, LGB, steady_from=0.0)
    assert m["coil_radius_bar"] == pytest.approx(R, rel=5e-3)
    assert m["turns"] == pytest.approx(6.0, abs=0.1)
    assert m["drift_ratio"] < 0.01


def test_static_coil_with_reversals_counts_them():
    # contact point running back and forth along one circle, 2 coils between reversals, which happen
    # at tau = pi/2 + k pi: 6 of them for tau in [0, 6 pi]
    R, N = 1.5, 2.0
    tau = np.linspace(0, 6 * np.pi, 30000)
    tri = (2 / np.pi) * np.arcsin(0.995 * np.sin(tau))
    psi = np.pi * N * tri
    r = R + 0.15 * R * np.abs(np.sin(tau)) ** 40
    xy = np.column_stack([r * np.cos(psi), r * np.sin(psi)]) * LGB
    m = trace_metrics(xy, LGB, steady_from=0.0)
    assert m["inversion_source"] == "turning"
    assert m["inversions"] == 6
    assert m["inversion_length_bar"] == pytest.approx(2 * np.pi * R * N, rel=0.05)
    assert m["coil_radius_bar"] == pytest.approx(R, rel=0.02)


def test_stretched_coils_spacing_and_straight_gaps():
    ds, R, G, g, n = 0.005, 1.5, 6.0, 1.0, 5
    ell = 2 * np.pi * R
    sig = np.arange(int(ell / ds)) / int(ell / ds)
    loop = 2 * np.pi * sig - g * np.sin(2 * np.pi * sig)
    parts, base = [], 0.0
    for _ in range(n):
        parts += [np.full(int(G / ds), base), base + loop]
        base += 2 * np.pi
    parts.append(np.full(int(G / ds), base))
    th = np.concatenate(parts)
    xy = np.column_stack([np.cumsum(np.cos(th)), np.cumsum(np.sin(th))]) * ds * LGB
    chord = float(np.sum(np.cos(loop)) * ds)  # how far one loop advances along the line
    # the loop's ends are straight too (curvature 2 pi (1 - g cos 2 pi sigma)/ell vanishes for g = 1):
    # the stretch may extend into the loops by the length over which |kappa| < 0.2 (the default
    # straight_kappa_bar) and |theta| < 15 deg
    kap = np.gradient(loop, ds)
    tail = ds * int(np.argmax(~((np.abs(kap) < 0.2) & (np.abs(loop) < np.radians(15)))))
    m = trace_metrics(xy, LGB, steady_from=0.0)
    assert m["loop_count"] == n and m["loops_left"] == n
    assert m["coil_spacing_bar"] == pytest.approx(G + chord, rel=1e-2)
    assert G - 0.3 < m["straight_gap_bar"] <= G + 2 * tail + 0.05
    assert m["amplitude_bar"] is None and m["wavelength_bar"] is None


def test_straight_line():
    x = np.linspace(0, 50, 2000)
    m = trace_metrics(np.column_stack([x, 0.1 * x]) * LGB, LGB)
    assert m["excursion_bar"] < 1e-6
    assert m["loop_count"] == 0 and m["self_crossings"] == 0
    assert m["drift_ratio"] == pytest.approx(1.0, rel=1e-6)
    assert m["wavelength_bar"] is None
    assert all(not (isinstance(v, float) and math.isnan(v)) for v in m.values())


@pytest.mark.parametrize("trace,lgb,match", [
    (np.zeros((5, 3)), LGB, r"trace_xy: must be an \(n, 2\) array \[m\], got shape \(5, 3\)"),
    (np.zeros((1, 2)), LGB, r"trace_xy: must have at least 2 points \[m\], got 1"),
    (np.array([[0, 0], [np.nan, 1.0]]), LGB, r"trace_xy: must be finite \[m\], got \[nan, 1.0\] at row 1"),
    (np.zeros((4, 2)), LGB, r"trace_xy: must have a positive length \[m\]"),
    (np.array([[0, 0], [1.0, 0]]), 0.0, r"lgb: must be a finite number in \(0, inf\) \[m\], got 0.0"),
    (np.array([[0, 0], [1.0, 0]]), float("inf"), r"lgb: must be a finite number in \(0, inf\) \[m\], got inf"),
])
def test_bad_input(trace, lgb, match):
    with pytest.raises(ConfigError, match=match):
        trace_metrics(trace, lgb)


def test_bad_steady_from():
    with pytest.raises(ConfigError, match=r"steady_from: must be a finite number in \[0, 1\) \[-\], got 1.0"):
        trace_metrics(np.array([[0, 0], [1.0, 0]]), LGB, steady_from=1.0)
