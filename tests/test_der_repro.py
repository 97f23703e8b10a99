"""Reduced-size reproductions of the coiling study with the DER backend (slow; run by CI).

Full-size versions: tools/der_belt_repro.py (numbers in the report).
"""
import pytest

from coilbench.backends.der import run_belt
from coilbench.scene import load_scene


@pytest.mark.slow
def test_static_coiling_radius_of_a_straight_rod_is_two_lgb():
    """Fig. 2C / Eq. 3 at kappa_n = 0: R_C = 2 L_gb (within 10 %), no inversions. Reduced size: H_bar = 15
    as in the paper, but dl = L_gb/3.3 and 25 L_gb deposited (measured 1.950; full size dl = L_gb/6.6,
    40 L_gb gives 1.944)."""
    over = {"numerics.dl": 0.01}
    sc = load_scene("belt-static", over)
    lgb = sc.derived()["Lgb_m"]
    sc = sc.with_overrides({**over, "run.duration": (25 * lgb + sc["deploy.height"]) / sc["deploy.speed"]})
    res = run_belt(sc)
    assert res.status.value == "ok", res.message
    from coilbench.analysis import trace_analysis
    m = trace_analysis(res.trace, lgb)   # what the runner's analysis step reports
    assert m["pattern"] == "static coiling"
    assert m["coil_radius_bar"] == pytest.approx(2.0, rel=0.10)
    assert m["inversions"] == 0


@pytest.mark.slow
def test_curved_rod_coiling_inverts_periodically():
    """Fig. 2D/E: a naturally curved rod (kappa_n_bar = 0.69) coiling at vb = 0 reverses its coiling
    direction periodically, the heel twist swinging between about +-theta'_c. Reduced size: H_bar = 7.6
    (H = 25 cm, inversions every ~18 L_gb), dl = L_gb/3.3, 45 L_gb deposited. Asserted: at least two
    inversions of the trace curvature, the heel twist reaching both signs beyond 0.5/L_gb, and the
    deposition not stalled by a lifted arch (>= 40 L_gb of trace)."""
    from coilbench.patterns.reproduction import coil_analysis
    over = {"numerics.dl": 0.01, "deploy.height": 0.25}
    sc = load_scene("belt-static-curved", over)
    lgb = sc.derived()["Lgb_m"]
    sc = sc.with_overrides({**over, "run.duration": (45 * lgb + sc["deploy.height"]) / sc["deploy.speed"]})
    res = run_belt(sc)
    assert res.status.value == "ok", res.message
    c = coil_analysis(res.trace, lgb, res.series)
    assert c["deposited_bar"] >= 40.0
    assert c["inversions"] >= 2, c
    ht = res.series["heel_twist_bar"]
    assert ht.max() > 0.5 and ht.min() < -0.5


@pytest.mark.slow
def test_meandering_wavelength_and_amplitude_at_eps_0_3():
    """Fig. 4C/D at one point: eps = 0.3, H_bar = 15.2. The wavelength of the steady meander matches
    A0 f(eps) (Eq. S12, A0 = lambda0/C2, lambda0 = 1.22 ln H_bar + 7.14) within 5 % (the issue's
    tolerance) and the semi-amplitude A0 eps^0.5 within 10 %, with at least two maxima in the window.
    Reduced size: dl = L_gb/3.3, 80 L_gb deposited, measured on the last 40 L_gb (measured here with the
    smooth initial perturbation: lambda = 8.16 vs 8.11, A = 1.86 vs 1.79, 4 maxima; full size, 134 L_gb:
    8.30 and 1.85). A 50 L_gb run measured on its last 25 L_gb was too short: its wavelength depended on
    the start-up (8.03 with per-node initial noise, 8.57 with the smooth perturbation)."""
    import math

    from solvers import scales
    from coilbench.patterns.reproduction import meander_analysis
    over = {"numerics.dl": 0.01, "belt.speed": scales.belt_speed_for_epsilon(0.3, 0.023)}
    sc = load_scene("belt-meander", over)
    d = sc.derived()
    lgb = d["Lgb_m"]
    sc = sc.with_overrides({**over, "run.duration": (80 * lgb + sc["deploy.height"]) / sc["deploy.speed"]})
    res = run_belt(sc)
    assert res.status.value == "ok", res.message
    m = meander_analysis(res.trace, lgb, last_bar=40.0)
    eps = d["epsilon"]
    A0 = (1.22 * math.log(d["H_bar"]) + 7.14) / 3.20
    f = 3 * math.pi * (1 - eps) * math.sqrt(eps) / math.sqrt(-1 + 6 * eps - 3 * eps ** 2
                                                             + math.sqrt(1 + 6 * eps - 3 * eps ** 2))
    assert m["wavelength_bar"] == pytest.approx(A0 * f, rel=0.05), m
    assert m["amplitude_bar"] == pytest.approx(A0 * math.sqrt(eps), rel=0.10), m
    assert m["n_maxima"] >= 2, m  # two successive maxima at least (the wavelength is their distance)
