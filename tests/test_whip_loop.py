"""The exact travelling loop and the tapering laws (thesis 4.16-4.56), and the unit converters."""
import math

import numpy as np
import pytest

from solvers.whip import PhysicalUnits, exact_loop, loop_energy, loop_energy_from_tension, loop_tension
from solvers.whip.loop import fixed_tension_quartic, speed_fixed_height, stopping_delta


@pytest.mark.parametrize("c,gam,delta", [(0.5, 4.0, 1.0), (0.3, 10.0, 0.7), (0.8, 2.5, 1.3)])
def test_exact_loop_solves_the_scaled_equations(c, gam, delta):
    """Residuals of (2.40-2.42) and of x' = cos phi, y' = sin phi by central differences: O(dx^2)."""
    s0, t0 = 0.0, 0.3
    res = []
    for d in (1e-2, 5e-3):
        s = np.linspace(-3 * gam, 3 * gam, 41)
        f = lambda ss, tt: exact_loop(ss, tt, speed=c, gamma=gam, center=s0, delta=delta)
        e, sp, sm, tp, tm = f(s, t0), f(s + d, t0), f(s - d, t0), f(s, t0 + d), f(s, t0 - d)
        tt = lambda k: (tp[k] - 2 * e[k] + tm[k]) / d ** 2
        ds = lambda k: (sp[k] - sm[k]) / (2 * d)
        phi_s = lambda q: (f(s + d + q, t0)["phi"] - f(s - d + q, t0)["phi"]) / (2 * d)
        r1 = delta * tt("x") - ds("F")
        r2 = delta * tt("y") - ds("G")
        r3 = delta ** 2 * tt("phi") - delta ** 2 * (phi_s(d) - phi_s(-d)) / (2 * d) \
            - (e["G"] * np.cos(e["phi"]) - e["F"] * np.sin(e["phi"]))
        r4 = ds("x") - np.cos(e["phi"])
        r5 = ds("y") - np.sin(e["phi"])
        res.append(max(np.abs(r).max() for r in (r1, r2, r3, r4, r5)))
    assert res[1] < 1e-5
    assert res[1] < res[0] / 3.0      # shrinks like d^2


def test_top_of_loop_moves_at_2c():
    c, gam = 0.4, 5.0
    s = np.linspace(-20, 20, 4001)
    e = exact_loop(s, 0.0, speed=c, gamma=gam, center=0.0)
    sp = np.hypot(e["vx"], e["vy"])
    i = int(np.argmax(sp))
    assert sp[i] == pytest.approx(2 * c, rel=1e-9)
    assert e["phi"][i] == pytest.approx(math.pi, abs=1e-2)     # at the top (phi = pi)
    assert e["y"][i] == pytest.approx(2 * gam, rel=1e-6)        # loop height 2 gamma


@pytest.mark.parametrize("c,gam,delta", [(0.5, 40.0, 1.0), (0.2, 3.0, 0.6), (0.9, 7.0, 1.0)])
def test_energy_forms_agree(c, gam, delta):
    """(4.28) equals the quadrature of the energy density (4.2) and the tension form (4.27 with c^4)."""
    H = loop_energy(c, gam, delta)
    s = np.linspace(-40 * gam, 40 * gam, 400001)
    e = exact_loop(s, 0.0, speed=c, gamma=gam, center=0.0, delta=delta)
    phi_s = np.gradient(e["phi"], s)
    dens = 0.5 * (delta ** 2 * phi_s ** 2 * (1 + c * c) + delta * (e["vx"] ** 2 + e["vy"] ** 2))
    assert np.trapezoid(dens, s) == pytest.approx(H, rel=1e-6)
    a = loop_tension(c, gam, delta)
    assert loop_energy_from_tension(c, a, delta) == pytest.approx(H, rel=1e-12)
    assert gam ** 2 == pytest.approx(delta ** 2 * (c * c - 1) / (delta * c * c - a), rel=1e-12)   # (4.23)


def test_fixed_height_speed_law():
    c, gam = 0.5, 4.0
    H = loop_energy(c, gam)
    assert speed_fixed_height(1.0, H, gam) == pytest.approx(c, rel=1e-12)
    ds = stopping_delta(H, gam)
    assert speed_fixed_height(ds, H, gam) == pytest.approx(0.0, abs=1e-6)
    d = np.linspace(0.05, 0.99, 50)
    assert np.all(np.diff(speed_fixed_height(d, H, gam)) < 0)   # thinner rod, faster loop


def test_fixed_tension_quartic_factorises_at_delta_equal_a():
    """(4.48): at delta = a, f = (gamma^2 - a)(4 a gamma^2 - H gamma + 8 a^2)/(4a)."""
    H, a = 7.3, 0.6
    g = np.linspace(0.1, 5, 30)
    lhs = fixed_tension_quartic(g, a, H, a)
    rhs = (g ** 2 - a) * (4 * a * g ** 2 - H * g + 8 * a ** 2) / (4 * a)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


def test_units_for_the_thesis_whip():
    u = PhysicalUnits(radius=0.01)
    assert u.sound_speed_m_s == pytest.approx(220.0, rel=1e-12)
    assert u.to_scaled_length(2.0) == pytest.approx(400.0)
    assert u.to_scaled_time(0.02) == pytest.approx(880.0)
    assert u.force_n == pytest.approx(4.84e7 * math.pi * 1e-4)
    assert u.to_scaled_force(80e3) == pytest.approx(5.26, rel=2e-3)
    for f, g in ((u.to_scaled_length, u.to_metres), (u.to_scaled_time, u.to_seconds),
                 (u.to_scaled_speed, u.to_m_s), (u.to_scaled_force, u.to_newtons)):
        assert g(f(1.2345)) == pytest.approx(1.2345, rel=1e-14)
    assert u.energy_j == pytest.approx(u.force_n * 0.005)
