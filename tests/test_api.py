"""The Python API (coilbench.run, crosscheck, load_scene, list_backends) and the runner's one road."""
from __future__ import annotations

import json

import numpy as np
import pytest

import coilbench
from coilbench.schema import ConfigError


def test_run_returns_the_result_and_writes_the_summary(tmp_path):
    r = coilbench.run("cantilever", backend="der", set={"numerics.dl": 5e-4}, out=tmp_path / "c")
    assert r.status == "ok" and r.ok
    assert r.positions.shape == (r.metrics["n_segments"] + 1, 3) and r.twist.shape == (r.metrics["n_segments"],)
    # the analysis step adds the closed form for every backend
    assert r.metrics["tip_deflection_m"] == pytest.approx(r.metrics["tip_deflection_theory_m"], rel=2e-3)
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary == r.summary and summary["metrics"]["tip_deflection_theory_m"] == r.metrics["tip_deflection_theory_m"]


def test_run_without_out_writes_a_temporary_folder():
    r = coilbench.run(coilbench.load_scene("cantilever"))
    assert r.out_dir.is_dir() and (r.out_dir / "summary.json").is_file()
    assert r.out_dir.name.startswith("coilbench-run-")


def test_belt_run_carries_the_trace_analysis(tmp_path):
    sc = coilbench.load_scene("belt-meander", {"run.duration": 4.0, "deploy.height": 0.1, "belt.alpha": 1.0})
    r = coilbench.run(sc, out=tmp_path)
    assert r.trace.ndim == 2 and r.trace.shape[1] == 2
    from coilbench.analysis import TRACE_KEYS, trace_analysis
    again = trace_analysis(r.trace, sc.derived()["Lgb_m"])
    for k in TRACE_KEYS:
        assert r.metrics[k] == again[k], k
    assert r.metrics["deposited_length_bar"] > 0
    assert np.isfinite(r.series["t"]).all()


def test_api_refuses_bad_input_before_any_work(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ConfigError, match="--out: must be a writable folder .*an existing file"):
        coilbench.run("cantilever", out=f)
    with pytest.raises(ConfigError, match="unknown backend 'nope'"):
        coilbench.run("cantilever", backend="nope", out=tmp_path / "a")
    with pytest.raises(ConfigError, match="backends: each backend at most once"):
        coilbench.crosscheck("cantilever", backends="der,der", out=tmp_path / "b")
    with pytest.raises(ConfigError, match="scene: must be a preset name"):
        coilbench.run(3.0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_list_backends_says_what_runs_here():
    reg = coilbench.list_backends()
    assert {"der", "mujoco", "mujoco-cable", "whip", "perversion"} <= set(reg)
    assert reg["der"]["available"] is None and "belt" in reg["der"]["scene_kinds"]


def test_crosscheck_returns_comparisons_and_report_paths(tmp_path):
    cc = coilbench.crosscheck("cantilever", backends=["der"], out=tmp_path)
    assert cc.all_ran and [r.backend for r in cc.runs] == ["der"]
    names = [c.name for c in cc.comparisons]
    assert "tip_deflection" in names and "tip_deflection_closed_form" in names
    rep = json.loads(open(cc.files["report_json"]).read())
    assert rep["backends"][0]["status"] == "ok"


def test_a_reused_folder_holds_no_stale_outputs(tmp_path):
    """A cantilever run into a folder that held a belt run leaves none of the belt run's files."""
    sc = coilbench.load_scene("belt-meander", {"run.duration": 2.0, "deploy.height": 0.1, "belt.alpha": 1.0})
    coilbench.run(sc, out=tmp_path)
    assert (tmp_path / "trace.csv").exists() and (tmp_path / "series.npz").exists()
    coilbench.run("cantilever", out=tmp_path)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["final_state.npz", "summary.json"], left
