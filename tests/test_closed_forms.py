"""solvers.closed_forms: each closed form checked against the equations it solves, independently of its derivation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.closed_forms import LocalizedHelix, cantilever_tip_deflection

CASE = dict(length=100.0, bending=1.345, twisting=0.789, slack=3.0, rotation=27 * 2 * math.pi)


def _centreline(h, s):
    """Integrate the tangent t = (sin th cos psi, sin th sin psi, cos th), psi' = M / (B (1 + cos th)) (the
    conserved axial moment of the heavy-top analogy), by the trapezoidal rule on the grid s [m]."""
    th = h.envelope(s)
    dpsi = h.moment / (h.B * (1.0 + np.cos(th)))
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (dpsi[1:] + dpsi[:-1]) * np.diff(s))])
    t = np.stack([np.sin(th) * np.cos(psi), np.sin(th) * np.sin(psi), np.cos(th)], axis=1)
    x = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (t[1:] + t[:-1]) * np.diff(s)[:, None], axis=0)])
    return x, t, th, psi


def test_localized_helix_meets_its_two_end_conditions():
    h = LocalizedHelix(**CASE)
    # the published case: end tension 0.390 (the value quoted beside PyElastica's example)
    assert h.tension == pytest.approx(0.390, abs=5e-4)
    s = np.linspace(-0.5 * h.L, 0.5 * h.L, 400001)
    slack = np.trapezoid(h.one_minus_cos(s), s)
    assert slack == pytest.approx(h.D, rel=1e-6)  # the buckle decays within the rod: sech^2(a L / 4) ~ 1e-23
    th = h.envelope(s)
    # Euler angles (theta, psi, phi) of the material frame: the end turns about the axis by psi + phi, and the
    # twist density is phi' + psi' cos theta = M / C, so R = M L / C + integral of psi' (1 - cos theta)
    dpsi = h.moment / (h.B * (1.0 + np.cos(th)))
    rotation = h.moment * h.L / h.C + np.trapezoid(dpsi * (1.0 - np.cos(th)), s)
    assert rotation == pytest.approx(h.R, rel=1e-6)


def test_localized_helix_is_a_kirchhoff_equilibrium():
    """Bending energy integral B |t'|^2 / 2 = T (1 - cos th) and the lateral displacement rho from the integrated
    centreline, both by finite differences and quadrature, not from the formulas being tested."""
    h = LocalizedHelix(**CASE)
    s = np.linspace(-0.5 * h.L, 0.5 * h.L, 1000001)
    x, t, th, psi = _centreline(h, s)
    dt = np.gradient(t, s, axis=0)
    k2 = np.sum(dt ** 2, axis=1)
    inner = np.abs(s) <= 25.0   # the ends of the line lie on the axis within rho(L/2) ~ 3e-5 rho(0)
    np.testing.assert_allclose(0.5 * h.B * k2[inner], h.tension * (1 - np.cos(th[inner])), rtol=1e-4, atol=1e-10)
    # the axis: the line through the far ends (the rod is straight there); distance from it
    axis_p, axis_d = x[0], (x[-1] - x[0]) / np.linalg.norm(x[-1] - x[0])
    rel = x - axis_p
    rho = np.linalg.norm(rel - np.outer(rel @ axis_d, axis_d), axis=1)
    np.testing.assert_allclose(rho[inner], h.lateral(s[inner]), rtol=2e-3, atol=1e-4 * h.lateral(0.0))
    assert h.lateral(0.0) == pytest.approx(np.max(rho), rel=1e-3)


def test_localized_helix_refuses_what_has_no_solution():
    with pytest.raises(ValueError, match="rotation: no localized helix"):
        LocalizedHelix(**{**CASE, "rotation": 1e4})
    with pytest.raises(ValueError, match="slack: must be smaller than length"):
        LocalizedHelix(**{**CASE, "slack": 200.0})
    with pytest.raises(ValueError, match="bending: must be a finite number > 0"):
        LocalizedHelix(**{**CASE, "bending": -1.0})


def test_cantilever_closed_forms():
    EI, L = 2.0, 0.5
    assert cantilever_tip_deflection(load="gravity", length=L, EI=EI, weight_per_length=3.0) == pytest.approx(
        3.0 * L ** 4 / 16.0, rel=1e-15)
    assert cantilever_tip_deflection(load="tip-force", length=L, EI=EI, tip_force=0.1) == pytest.approx(
        0.1 * L ** 3 / 6.0, rel=1e-15)
    # a quarter circle: M = (pi / 2) EI / L rolls the rod into an arc of radius R = 2 L / pi, deflection R
    M = 0.5 * math.pi * EI / L
    assert cantilever_tip_deflection(load="end-moment", length=L, EI=EI, end_moment=M) == pytest.approx(
        -2 * L / math.pi, rel=1e-12)
    with pytest.raises(ValueError, match="load: must be"):
        cantilever_tip_deflection(load="wind", length=L, EI=EI)
