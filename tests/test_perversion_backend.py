"""coilbench: the 'perversion' scene kind, its schema checks, and the perversion backend."""
import json

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.record import NullRecorder
from coilbench.scene import load_scene
from coilbench.schema import ConfigError
from coilbench.schema.perversion import critical_tension

# a short family (near T_c, where the orbits are cheap) keeps the test fast
FAST = {"perversion.n_orbits": 4, "perversion.n_nodes": 201, "perversion.T_stop_fraction": 0.5}


def test_presets_load_and_T_c():
    for name in ("perversion", "perversion-family"):
        sc = load_scene(name)
        assert sc.kind == "perversion" and sc.backend == "perversion"
    sc = load_scene("perversion")
    # T_c = kappa_hat^2 E I1 / Gamma with E I1 = E pi r^4 / 4, Gamma = 1/(1 + nu)
    EI1 = 1.3e6 * np.pi * 2.5e-3 ** 4 / 4
    assert critical_tension(sc) == pytest.approx(200.0 ** 2 * EI1 * (1 + 1 / 3), rel=1e-12)


@pytest.mark.parametrize("over, match", [
    ({"perversion.Gamma": 1.5}, r"perversion.Gamma: must be a finite number in \(0, 1\] \[-\], got 1.5"),
    ({"perversion.Gamma": 0.0}, r"perversion.Gamma: must be a finite number in \(0, 1\] \[-\], got 0.0"),
    ({"perversion.A": 0.0}, r"perversion.A: must be a finite number in \(0, 1000\] \[-\], got 0.0"),
    ({"perversion.A": -2.0}, r"perversion.A: must be .* got -2.0"),
    ({"perversion.tension": 5.0}, r"perversion.tension: must be in \(0, T_c\) = \(0, 2.12712\) \[N\] .* got 5.0"),
    ({"perversion.tension": -1.0}, r"perversion.tension: must be a finite number in \(0, 1000000000000\] \[N\], got -1.0"),
    ({"perversion.tension_fraction": 1.0}, r"perversion.tension_fraction: must be a finite number in \(0, 1\)"),
    ({"perversion.tension_fraction": 0.05}, r"perversion.tension_fraction: must be above the self-contact limit "
                                            r"T_min = 0.0912\d* T_c"),
    ({"rod.kappa_n": 0.0}, r"rod.kappa_n: must be > 0 \[1/m\] for a perversion scene"),
    ({"rod.poisson": -0.2}, r"rod.poisson: must be in \[0, 0.5\] \[-\] when perversion.Gamma is unset"),
    ({"perversion.T_stop_fraction": 0.9999}, r"perversion.T_stop_fraction: must be < perversion.T_start_fraction"),
    ({"perversion.method": "newton"}, r"perversion.method: must be one of 'bvp', 'shooting'"),
])
def test_bad_scene_input_is_rejected(over, match):
    with pytest.raises(ConfigError, match=match):
        load_scene("perversion", over)


def test_cli_bad_input_exit_code_2(capsys, tmp_path):
    rc = main(["run", "perversion", "--backend", "perversion", "--set", "perversion.Gamma=2", "--out",
               str(tmp_path / "x")])
    assert rc == 2
    assert "perversion.Gamma: must be" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


class _ListRecorder(NullRecorder):
    def __init__(self):
        self.rods, self.scal = [], []

    def wants(self, step):
        return True

    def rod(self, step, t, positions, directors=None, name="rod"):
        self.rods.append((step, positions, directors, name))

    def scalars(self, step, t, name_prefix, values):
        self.scal.append((step, values))


def test_backend_run_metrics_and_files(tmp_path):
    from coilbench.backends import perversion as be
    sc = load_scene("perversion", FAST)
    rec = _ListRecorder()
    res = be.run(sc, tmp_path, recorder=rec)
    assert res.status.value == "ok", res.message
    m = res.metrics
    Tc = critical_tension(sc)
    assert m["T_c"] == pytest.approx(Tc, rel=1e-12)
    assert m["T"] == pytest.approx(0.6 * Tc, rel=1e-10)
    assert m["n_orbits"] == 4
    assert m["invariant_drift_max"] < 1e-8
    assert abs(m["total_twist"]) < 1e-10
    assert m["F3_centre_error"] < 1e-6 * Tc and m["lab_force_error"] < 1e-6 * Tc
    assert m["axial_advance_error"] < 1e-4
    # the spring law gives back the tension of the orbit (d = end_to_end_fraction)
    assert m["spring_law_T"] == pytest.approx(m["T"], rel=1e-9)
    # asymptotic helix on the ellipse, in SI: Gamma tau^2 + kappa (kappa - kappa_hat) = 0
    assert 0.75 * m["tau_inf"] ** 2 + m["kappa_inf"] * (m["kappa_inf"] - 200.0) == pytest.approx(0.0, abs=1e-6)
    assert m["T_min_contact"] == pytest.approx(0.091272 * Tc, rel=1e-4)   # D kappa_hat = 1: contact curve
    pos = res.positions
    assert pos.shape == (201, 3) and np.all(np.isfinite(pos))
    # unit-speed centreline in metres
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert np.allclose(seg, seg[0], rtol=1e-3)
    for k in ("family_png", "centrelines_png", "spring_contact_png"):
        assert k in res.files and (tmp_path / res.files[k].split("/")[-1]).stat().st_size > 1000
    assert [r[0] for r in rec.rods] == list(range(4))
    assert rec.rods[0][1].shape[1] == 3 and rec.rods[0][2].shape[1:] == (3, 3)
    assert [s[0] for s in rec.scal] == list(range(4))


def test_cli_run_writes_summary(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "perversion-family", "--backend", "perversion", "-q", "--out", str(out),
               "--set", "perversion.n_orbits=4", "--set", "perversion.T_stop_fraction=0.5",
               "--set", "perversion.tension_fraction=0.8"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok"
    for k in ("T", "kappa_inf", "tau_inf", "invariant_drift", "total_twist", "end_to_end_fraction"):
        assert s["metrics"][k] is not None
    assert s["metrics"]["family_T_min_over_Tc"] == pytest.approx(0.5, rel=1e-9)
    assert (out / "final_state.npz").exists()
