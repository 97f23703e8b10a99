"""The DER backend through the scene contract: cantilever and belt outputs, metrics, bad input."""
import json

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.runner import run_scene
from coilbench.scene import load_scene
from coilbench.schema import ConfigError


def test_cantilever_preset_matches_own_weight_closed_form(tmp_path):
    """The preset (1 cm rod, 50 segments) gives q L^4 / 8 EI within 0.1 %."""
    summary = run_scene(load_scene("cantilever"), "der", tmp_path, quiet=True).summary
    m = summary["metrics"]
    assert summary["status"] == "ok"
    assert m["tip_deflection_m"] == pytest.approx(m["tip_deflection_theory_m"], rel=1e-3)
    rho, r, E = 1180.0, 1.6e-3, 1.3e6
    q = rho * np.pi * r ** 2 * 9.81
    assert m["tip_deflection_theory_m"] == pytest.approx(q * 0.01 ** 4 / (8 * E * np.pi * r ** 4 / 4), rel=1e-12)
    st = np.load(tmp_path / "final_state.npz")
    assert st["positions"].shape == (51, 3) and st["twist"].shape == (50,)
    assert json.loads((tmp_path / "summary.json").read_text())["backend"] == "der"


def test_cantilever_tip_force_and_end_moment(tmp_path):
    s = run_scene(load_scene("cantilever", {"cantilever.load": "tip-force", "cantilever.tip_force": 1e-6}),
                  "der", tmp_path / "f", quiet=True).summary
    assert s["metrics"]["tip_deflection_m"] == pytest.approx(s["metrics"]["tip_deflection_theory_m"], rel=1e-3)
    # a quarter circle: exact elastica R (1 - cos(L/R)) with R = EI / M
    EI = 1.3e6 * np.pi * 1.6e-3 ** 4 / 4
    s = run_scene(load_scene("cantilever", {"cantilever.load": "end-moment",
                                            "cantilever.end_moment": 0.5 * np.pi * EI / 0.01}),
                  "der", tmp_path / "m", quiet=True).summary
    assert s["status"] == "ok"
    assert s["metrics"]["tip_deflection_m"] == pytest.approx(s["metrics"]["tip_deflection_theory_m"], rel=2e-3)


def test_belt_short_run_writes_trace_series_and_metrics(tmp_path):
    sc = load_scene("belt-meander", {"run.duration": 4.0, "deploy.height": 0.1, "belt.alpha": 1.0})
    s = run_scene(sc, "der", tmp_path, quiet=True).summary
    assert s["status"] == "ok", s["message"]
    tr = np.loadtxt(tmp_path / "trace.csv", delimiter=",", skiprows=1)
    assert tr.ndim == 2 and tr.shape[1] == 2 and tr.shape[0] > 5
    assert (tmp_path / "trace.csv").read_text().startswith("x_m,y_m")
    ser = np.load(tmp_path / "series.npz")
    assert "heel_twist_bar" in ser and ser["t"].size == ser["heel_twist_bar"].size
    m = s["metrics"]
    assert m["n_active_nodes_max"] > 0 and m["heel_twist_bar"] is not None
    assert s["steps"] == 400


def test_belt_coulomb_friction_with_a_faster_belt_is_refused_by_der(tmp_path):
    sc = load_scene("belt-meander", {"belt.friction": "coulomb", "belt.speed": 0.03})
    with pytest.raises(ConfigError, match=r"belt.speed: must be <= deploy.speed = 0.023 \[m/s\] for --backend der"):
        from coilbench.backends import der
        der.run(sc, tmp_path)


def test_cli_exit_code_2_for_bad_value(capsys):
    assert main(["run", "cantilever", "--backend", "der", "--set", "rod.radius=-1"]) == 2
    assert "rod.radius" in capsys.readouterr().err


class _Sink:
    def __init__(self):
        self.calls = {}

    def wants(self, step):
        return step % 50 == 0

    def __getattr__(self, name):
        if name in ("rod", "scalars", "trace", "belt", "points", "strip", "image", "text", "close"):
            def f(*a, **k):
                self.calls.setdefault(name, []).append(a)
            return f
        raise AttributeError(name)


def test_belt_calls_the_recorder_sink_when_it_wants():
    from coilbench.backends import der
    sink = _Sink()
    sc = load_scene("belt-meander", {"run.duration": 1.0, "deploy.height": 0.1, "belt.alpha": 1.0})
    der.run(sc, None, recorder=sink)
    assert len(sink.calls["rod"]) == 2  # steps 50 and 100
    step, t, pos, directors = sink.calls["rod"][0]
    assert step == 50 and pos.shape[1] == 3 and directors.shape == (pos.shape[0] - 1, 3, 3)
    energies = [c for c in sink.calls["scalars"] if c[2] == "energy"][0][3]
    assert set(energies) == {"stretch", "bend", "twist", "gravity", "kinetic"}
    assert any(c[2] == "heel" for c in sink.calls["scalars"])
    assert {c[2] for c in sink.calls["points"]} >= {"nozzle", "contact"}
    assert sink.calls["trace"][0][2].shape[1] == 2
    # the belt frame's origin in the lab: x = vb t at the recorded steps
    (step, t, origin), = sink.calls["belt"][:1]
    assert origin[0] == pytest.approx(sc["belt.speed"] * t, rel=1e-9) and origin[1] == origin[2] == 0.0


def test_heel_twist_is_undefined_without_twist_dofs(tmp_path):
    """With run.twist = false there is no material twist: the backend reports None, not the frames'
    reference twist (which read -0.17 on a meander run)."""
    from coilbench.backends.der import run_belt
    on = run_belt(load_scene("belt-meander", {"run.duration": 1.0, "deploy.height": 0.1}))
    off = run_belt(load_scene("belt-meander", {"run.duration": 1.0, "deploy.height": 0.1, "run.twist": False}))
    assert on.metrics["heel_twist_bar"] is not None and on.metrics["heel_twist_final_rad"] is not None
    assert off.metrics["heel_twist_bar"] is None and off.metrics["heel_twist_final_rad"] is None
