"""The stability matrix's invariant checks (issue 10) on synthetic outputs: each must be able to fail."""
import numpy as np

from coilbench.scene import load_scene
from coilbench.stability import check_invariants, rod_belt_points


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
    assert len(bad) == 1 and bad[0].startswith("largest edge strain 0.02 > 1%")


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
