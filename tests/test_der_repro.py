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
    m = res.metrics
    assert res.status.value == "ok", res.message
    assert m["pattern"] == "static coiling"
    assert m["coil_radius_bar"] == pytest.approx(2.0, rel=0.10)
    assert m["inversions"] == 0
