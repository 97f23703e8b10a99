"""Dimensionless groups (solvers/scales.py) against the coiling study's quoted values."""
import pytest

from solvers import scales


def test_gravito_bending_length_paper_rods():
    # Jawed et al.: 3.3 cm and 1.8 cm (EQUATIONS.md C.1, 1 %)
    assert scales.gravito_bending_length(1.6e-3, 1.3e6, 1180.0) == pytest.approx(0.0330, rel=0.01)
    assert scales.gravito_bending_length(1.6e-3, 0.18e6, 1020.0) == pytest.approx(0.0179, rel=0.01)


def test_inverse_maps_round_trip():
    lgb = 0.05
    e = scales.young_for_lgb(lgb, 2e-3, 1000.0)
    assert scales.gravito_bending_length(2e-3, e, 1000.0) == pytest.approx(lgb, rel=1e-12)
    assert scales.speed_mismatch(0.02, scales.belt_speed_for_epsilon(0.3, 0.02)) == pytest.approx(0.3)


def test_derived_groups_keys():
    d = scales.derived_groups(radius=1.6e-3, young=1.3e6, density=1180.0, height=0.5, speed=0.023,
                              belt_speed=0.02, kappa_n=20.9)
    assert set(d) == {"Lgb_m", "H_bar", "epsilon", "kappa_n_bar", "self_weight_strain"}
    assert d["H_bar"] == pytest.approx(15.15, rel=0.01)
    assert d["kappa_n_bar"] == pytest.approx(0.69, rel=0.01)
