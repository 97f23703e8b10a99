"""The stability matrix's invariant checks on synthetic outputs: each must be able to fail."""
import numpy as np

from coilbench.scene import load_scene
from coilbench.studies.stability import check_invariants, rod_belt_points


def _state(tmp_path, pos):
    np.savez(tmp_path / "final_state.npz", positions=pos, twist=np.zeros(len(pos) - 1))


def _belt_rod(dl, n):
    return np.c_[np.zeros(n), np.zeros(n), dl * np.arange(n)]


def test_belt_interior_stretch_above_one_percent_is_wrong(tmp_path):
    sc = load_scene("belt-meander")
    dl = sc["numerics.dl"]
    pos = _belt_rod(dl, 20)
    pos[10:, 2] += 0.02 * dl  # one interior edge stretched by 2 %
    _state(tmp_path, pos)
    bad = check_invariants(sc, {"metrics": {}}, tmp_path)
    assert len(bad) == 1 and bad[0].startswith("largest edge strain 0.02 > 1.45%")


def test_belt_end_edges_with_partial_rest_length_are_not_strain(tmp_path):
    sc = load_scene("belt-meander")
    dl = sc["numerics.dl"]
    pos = _belt_rod(dl, 20)
    pos[0, 2] += 0.5 * dl   # the first (cut) edge is half long
    pos[-1, 2] -= 0.7 * dl  # the nozzle edge is being injected
    _state(tmp_path, pos)
    assert check_invariants(sc, {"metrics": {}}, tmp_path) == []


def test_nan_state_and_energy_blow_up_are_wrong(tmp_path):
    sc = load_scene("belt-meander")
    pos = _belt_rod(sc["numerics.dl"], 10)
    pos[3, 0] = np.nan
    _state(tmp_path, pos)
    e = np.r_[np.ones(10), 1e3 * np.ones(10)]
    np.savez(tmp_path / "series.npz", energy_total=e)
    bad = check_invariants(sc, {"metrics": {}}, tmp_path)
    assert "final positions contain NaN/inf" in bad
    assert any(b.startswith("energy_total grew 1e+03x") for b in bad)


def test_belt_points_span_the_issue_ranges():
    pts = rod_belt_points("der")
    labels = " ".join(p.label for p in pts)
    for s in ("E = 0.05 MPa", "E = 30 MPa", "rho = 0.05 g/cm^3", "rho = 25 g/cm^3", "r0 = 0.7 mm", "r0 = 6 mm",
              "H_bar = 2", "H_bar = 121", "eps = 0.001", "eps = 0.999", "kappa_n_bar = 0", "kappa_n_bar = 2",
              "dt = preset/100", "dt = 10 x preset", "dl = L_gb/40", "dl = L_gb/2"):
        assert s in labels



def test_self_weight_strain_above_limit_is_refused_up_front():
    import pytest
    from coilbench.schema import ConfigError
    from solvers import scales
    sc = load_scene("belt-meander")
    # E such that rho g H / E = 12 % for the preset's rho and H (default limit 10 %); the softer rod's L_gb is
    # 1.1 cm, so dl is pinned below L_gb/2 (the check under test comes first, the dl check follows)
    e = sc["rod.density"] * scales.G_STANDARD * sc["deploy.height"] / 0.12
    with pytest.raises(ConfigError) as ei:
        load_scene("belt-meander", {"rod.young": e})
    msg = str(ei.value)
    assert msg.startswith("run.max_self_weight_strain: the rod would stretch rho g H / E = 12 %")
    assert "above the allowed 10 % [-]" in msg and "set run.max_self_weight_strain >= 0.12" in msg
    ok = load_scene("belt-meander", {"rod.young": e, "run.max_self_weight_strain": 0.15, "numerics.dl": 2.5e-3})
    assert ok.derived()["self_weight_strain"] == pytest.approx(0.12, rel=1e-12)


def test_belt_strain_limit_is_physical_strain_plus_one_percent(tmp_path):
    from solvers import scales
    sc0 = load_scene("belt-meander")
    e = sc0["rod.density"] * scales.G_STANDARD * sc0["deploy.height"] / 0.03   # 3 % self-weight strain
    sc = load_scene("belt-meander", {"rod.young": e, "numerics.dl": 2.5e-3})  # L_gb = 1.7 cm
    dl = sc["numerics.dl"]
    for stretch, n_bad in ((0.035, 0), (0.045, 1)):   # limit 4 %
        pos = _belt_rod(dl, 20)
        pos[10:, 2] += stretch * dl
        _state(tmp_path, pos)
        bad = check_invariants(sc, {"metrics": {}}, tmp_path)
        assert len(bad) == n_bad, (stretch, bad)
    # the paper's L_gb = 1.8 cm rod at H_bar = 28 (E = 0.18 MPa, rho = 1020 kg/m^3) is allowed by default
    lgb = scales.gravito_bending_length(1.6e-3, 0.18e6, 1020.0)
    sc2 = load_scene("belt-meander", {"rod.young": 0.18e6, "rod.density": 1020.0, "deploy.height": 28 * lgb,
                                      "numerics.dl": lgb / 6.6})
    assert 0.027 < sc2.derived()["self_weight_strain"] < 0.029
