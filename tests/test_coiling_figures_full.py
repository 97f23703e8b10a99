"""tools/coiling_figures_full.py: the ramp chains it derives, and the helpers its report reads them with."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from coilbench.scene import load_scene
from coilbench.sweep.spec import expand, load_spec

_spec = importlib.util.spec_from_file_location(
    "coiling_figures_full", Path(__file__).resolve().parents[1] / "tools" / "coiling_figures_full.py")
CF = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(CF)


def test_the_ramp_chains_are_one_spec_per_curvature_and_height(tmp_path, monkeypatch):
    monkeypatch.setattr(CF, "SPEC_DIR", tmp_path)
    CF.write_specs()
    assert CF.RAMP_KAPPAS == [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5]
    assert CF.RAMP_H_BARS == [10.6, 15.0, 21.0, 33.0, 45.0]
    for tag, values, n_up, step, top in (("curvature-ramp-k", CF.RAMP_KAPPAS, 9, 0.025, 0.2),
                                         ("meander-ramp-h", CF.RAMP_H_BARS, 11, 0.05, 0.5)):
        for v in values:
            pts = expand(load_spec(tmp_path / f"{tag}{v:g}.toml"))
            d = [load_scene("belt-meander", dict(p.overrides)).derived() for p in pts]
            key = "kappa_n_bar" if tag.startswith("curvature") else "H_bar"
            assert all(math.isclose(x[key] or 0.0, v, abs_tol=1e-9) for x in d), (tag, v)
            eps = [x["epsilon"] for x in d]
            # up: from the top eps to 0 (the turning run), then down: the ramp from straight back to the top
            assert [p.direction for p in pts] == ["up"] * n_up + ["down"] * (n_up - 1)
            assert eps[n_up - 1] == pytest.approx(0.0, abs=1e-12) and eps[0] == pytest.approx(top)
            assert eps[n_up:] == pytest.approx([step * (i + 1) for i in range(n_up - 1)])
            assert all(p.overrides["run.duration"] == pytest.approx(100 * x["Lgb_m"] / 0.02) for p, x in zip(pts, d))
        assert CF.FIGS[f"{'5' if tag.startswith('curvature') else '4F'}-ramp"][0] == [f"{tag}{v:g}" for v in values]


def _run(sweep, pos, direction, twist):
    return {"sweep": sweep, "chain_pos": pos, "direction": direction, "metrics": {"heel_twist_final_rad": twist}}


def test_a_ramp_is_flagged_when_its_turning_run_holds_twist():
    rows = [_run("a", 0, "up", 9.0), _run("a", 1, "up", 0.2), _run("a", 2, "down", 7.0),   # twist-free turn
            _run("b", 0, "up", 0.0), _run("b", 1, "up", -5.5), _run("b", 2, "down", -5.9),  # twisted turn
            _run("c", 0, "up", 0.0), _run("c", 1, "up", None)]
    assert CF._twisted_turns(rows) == {"b": -5.5}


def test_which_protocol_is_closer_to_the_paper():
    assert CF._closer(1.76, (1.02, 0.02), (1.30, 0.15)).startswith("ramp: off by -0.740 / -0.460")
    assert CF._closer(0.189, (0.127, 0.010), (0.115, 0.015)).startswith("neither (within errors)")
    assert CF._closer(1.22, (1.227, 0.03), (1.292, 0.04)).startswith("presets' start")
    assert CF._closer(1.0, None, (1.0, 0.1)) == "-"


def test_an_unknown_figure_is_one_line_and_exit_2(capsys):
    assert CF.main(["report", "--figures", "5,5-rampp", "--out", "/nonexistent/x.md"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("--figures: unknown figure 5-rampp (figures: 2C, 5, 4F, 3A, 5-seeds") and "\n" not in err
