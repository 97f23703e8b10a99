"""The study commands at CI size: ``coilbench stability`` and ``coilbench crosscheck-table``, and the tools'
shared helpers (:mod:`coilbench.benchmarking`)."""
from __future__ import annotations

import json

import pytest

from coilbench.cli import main


# ---------------------------------------------------------------------------------------------- stability

def test_stability_runs_the_selected_points_and_writes_the_matrix(tmp_path, capsys):
    rc = main(["stability", "--backend", "whip", "--only", "c = 0.01", "--only", "c = 1 c0", "--out", str(tmp_path),
               "-q"])
    out = capsys.readouterr().out
    assert rc == 0, out
    rows = json.loads((tmp_path / "whip" / "stability.json").read_text())
    verdicts = {r["label"]: r["verdict"] for r in rows}
    assert verdicts == {"c = 0.01 c0": "stable", "c = 1 c0 (must be refused: supersonic loop)": "refused"}
    refused = next(r for r in rows if r["verdict"] == "refused")
    assert "whip.loop_speed" in refused["detail"] and "got 1.0" in refused["detail"]
    md = (tmp_path / "whip" / "stability.md").read_text()
    assert md.count("\n| whip c |") == 2 and md == out[:len(md)]
    assert "2 points: 1 stable, 1 refused, 0 unstable or WRONG" in out


def test_stability_list_runs_nothing(tmp_path, capsys):
    rc = main(["stability", "--backend", "perversion", "--list", "--out", str(tmp_path / "s")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "T = 0.0001 T_c, phantom rod (must be refused: mesh)" in out
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("argv, words", [
    (["stability", "--backend", "nope"], ["--backend", "whip", "'nope'"]),
    (["stability", "--backend", "whip", "--only", "no such point"], ["--only", "'no such point'"]),
    (["crosscheck-table", "--points", "nowhere"], ["--points", "'nowhere'", "meander"]),
    (["crosscheck-table", "--points", "static", "--backends", "der,nope"], ["--backend", "'nope'"]),
    (["crosscheck-table", "--points", "static", "--duration", "-1"], ["--duration", "[s]", "-1"]),
    (["crosscheck-table", "--points", "static", "--refine", "0.5"], ["--refine", ">= 1", "0.5"]),
])
def test_bad_input_is_one_line_before_any_run(tmp_path, capsys, argv, words):
    rc = main([*argv, "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("coilbench: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert all(w in err for w in words), err
    assert not (tmp_path / "s").exists()


def test_stability_refuses_an_output_path_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc = main(["stability", "--backend", "whip", "--only", "c = 0.01", "--out", str(f)])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and "stable" not in err


# ---------------------------------------------------------------------------------------------- crosscheck-table

def test_crosscheck_table_resolutions():
    from coilbench.scene import load_scene
    from coilbench.studies.crosscheck_table import resolutions
    dl = load_scene("belt-static").for_mujoco()["numerics.dl"]
    assert dl == 5e-3   # the belt presets' mujoco.dl
    assert resolutions("belt-static", 2.0) == [dl, dl / 2]
    assert resolutions("belt-static", 1.0) == [dl]


@pytest.fixture(scope="module")
def tiny_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("xtable")
    rc = main(["crosscheck-table", "--points", "static", "--duration", "0.1", "--refine", "1", "--out", str(out),
               "-q"])
    return rc, out, json.loads((out / "table.json").read_text())


def test_crosscheck_table_at_one_point(tiny_table):
    rc, out, data = tiny_table
    assert rc == 0
    rows = data["rows"]
    assert [(r["point"], r["backend"]) for r in rows] == [("static", "der"), ("static", "mujoco")]
    for r in rows:
        assert r["status"] == "ok" and r["dl_m"] == 5e-3 and r["duration_s"] == 0.1
        assert r["wall_s"] > 0 and r["cost_s_per_s"] == pytest.approx(r["wall_s"] / 0.1, rel=0.05)
        summ = json.loads((out / "static-dl5mm" / r["backend"] / "summary.json").read_text())
        assert summ["params"]["numerics.dl"] == 5e-3 and summ["sim_time_s"] == pytest.approx(0.1, abs=0.02)
        assert r["heel_twist_rad"] == summ["metrics"].get("heel_twist_final_rad")
    names = {c["name"] for c in data["comparisons"]}
    assert {"pattern", "contact_distance", "wall_time"} <= names
    assert {c["pair"] for c in data["comparisons"]} == {"der vs mujoco"}
    md = (out / "table.md").read_text()
    assert md.count("\n| static | der | 5 | 0.1 | ok |") == 1 and md.count("\n| static | mujoco | 5 | 0.1 | ok |") == 1
    assert md.count("\n| static | 5 | der vs mujoco |") == len(data["comparisons"])


def test_crosscheck_table_reuse_reads_the_runs_instead_of_running_them(tiny_table, capsys):
    rc, out, data = tiny_table
    assert main(["crosscheck-table", "--points", "static", "--duration", "0.1", "--refine", "1", "--out", str(out),
                 "--reuse", "-q"]) == 0
    again = json.loads((out / "table.json").read_text())
    # the wall times are those stored in the run folders: the runs were read, not repeated
    assert [r["wall_s"] for r in again["rows"]] == [r["wall_s"] for r in data["rows"]]
    assert again["comparisons"] == data["comparisons"]


# ---------------------------------------------------------------------------------------------- benchmarking

def test_markdown_table_and_cells():
    from coilbench.benchmarking import fmt, markdown_table
    assert fmt(None) == "-" and fmt(0.0123456) == "0.0123" and fmt(0.0123456, 5) == "0.012346"
    assert fmt([1.0, None]) == "[1, -]" and fmt("a|b\nc") == "a/b c" and fmt(True) == "True" and fmt(7) == "7"
    text = markdown_table(["x [m]", "y"], [[1.23456, "p|q"], [None, 2]])
    assert text == "| x [m] | y |\n|---|---|\n| 1.23 | p/q |\n| - | 2 |\n"
    with pytest.raises(ValueError, match="2 cells, the header 3"):
        markdown_table(["a", "b", "c"], [[1, 2]])


def test_timed_measures_cpu_and_wall_side_by_side():
    import time

    from coilbench.benchmarking import Stopwatch, timed
    result, cpu, wall = timed(time.sleep, 0.05)
    assert result is None and wall >= 0.05 and cpu < 0.04   # sleeping is wall time, not CPU time
    with Stopwatch() as sw:
        sum(i * i for i in range(200000))
    assert sw.cpu_s > 0 and sw.wall_s > 0


def test_warm_numba_names_the_solvers():
    from coilbench.benchmarking import warm_numba
    with pytest.raises(ValueError, match="'der', 'whip'|der, whip"):
        warm_numba("nope")
    assert set(warm_numba("whip")) == {"whip"}


# ---------------------------------------------------------------------------------------------- figure --all

_TOY = '[sweep]\nname = "{n}"\nscene = "{sc}"\nbackend = "sweep-toy"\nmode = "grid"\n[set]\n"run.duration" = 0.01\n'


@pytest.fixture(scope="module")
def toy_store(tmp_path_factory):
    from coilbench.sweep import parse_spec, run_sweep
    path = tmp_path_factory.mktemp("figall") / "toy.sqlite"
    specs = [_TOY.format(n="static-coil", sc="belt-static") + "[grid]\nkappa_n_bar = [0.0, 0.5]\nH_bar = [15.0, 30.0]\n",
             _TOY.format(n="phase-kappa-eps", sc="belt-meander")
             + '"deploy.speed" = 0.02\n[grid]\nkappa_n_bar = [0.0, 0.3]\neps = [0.1, 0.8]\n',
             _TOY.format(n="my-own-sweep", sc="belt-meander") + "[grid]\neps = [0.1, 0.2]\n"]
    for text in specs:
        assert run_sweep(parse_spec(text), path, workers=0, quiet=True).status.value == "complete"
    return path


def _pngs(folder):
    return sorted(p.name for p in folder.glob("*.png"))


def test_figure_all_draws_every_figure_of_the_store_sweeps(toy_store, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figure", "--all", "--store", str(toy_store), "--out-dir", str(out)]) == 0
    text = capsys.readouterr().out
    assert _pngs(out) == ["coil-radius.png", "inversion-length.png", "phase-kappa-eps.png"]
    assert "paper: R_C(kappa_n = 0) = 2; Eq. 3 within 10 %" in text
    assert "no figure for the sweep(s) my-own-sweep" in text
    out2 = tmp_path / "one"
    assert main(["figure", "--all", "--store", str(toy_store), "--sweep", "static-coil", "--out-dir", str(out2)]) == 0
    assert _pngs(out2) == ["coil-radius.png", "inversion-length.png"]


@pytest.mark.parametrize("argv, words", [
    (["--sweep", "nope"], ["--sweep", "'nope'", "static-coil"]),
    (["--sweep", "my-own-sweep"], ["--all", "no sweep", "my-own-sweep"]),
    (["coil-radius"], ["--all", "without NAME"]),
])
def test_figure_all_bad_input(toy_store, tmp_path, capsys, argv, words):
    rc = main(["figure", "--all", "--store", str(toy_store), "--out-dir", str(tmp_path / "f"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and all(w in err for w in words), err
    assert not (tmp_path / "f").exists()


def test_figure_out_dir_needs_all(toy_store, tmp_path, capsys):
    rc = main(["figure", "coil-radius", "--store", str(toy_store), "--out-dir", str(tmp_path)])
    assert rc == 2 and "--out-dir: only used with --all" in capsys.readouterr().err


def test_peer_ladder_keeps_failures_and_the_cost_summary_picks_the_cheapest_level_within_each_accuracy():
    import math

    from coilbench.benchmarking import peer_cost_summary, peer_ladder
    err = {"der": {10: 0.05, 20: 0.004}, "other": {10: 0.2, 20: 0.008}}
    cpu = {"der": {10: 1.0, 20: 2.0}, "other": {10: 3.0, 20: 10.0}}

    def runner(name):
        def run(n):
            if name == "broken":
                raise RuntimeError("no convergence")
            return {"status": "ok", "message": "m|n", "cpu_s": cpu[name][n], "wall_s": 2 * cpu[name][n],
                    "err": err[name][n]}
        return run
    rows = peer_ladder({k: runner(k) for k in ("der", "other", "broken")}, [10, 20], lambda r: r["err"], log=None)
    assert [(r["peer"], r["n_segments"], r["status"]) for r in rows] == [
        ("der", 10, "ok"), ("der", 20, "ok"), ("other", 10, "ok"), ("other", 20, "ok"),
        ("broken", 10, "failed"), ("broken", 20, "failed")]
    assert math.isnan(rows[-1]["tip_error_over_L"]) and "RuntimeError: no convergence" in rows[-1]["message"]
    text, cost = peer_cost_summary(rows, [0.1, 0.005])
    assert cost["0.1"] == {"der": {"n": 10, "cpu_s": 1.0}, "other": {"n": 20, "cpu_s": 10.0}, "broken": None}
    assert cost["0.005"] == {"der": {"n": 20, "cpu_s": 2.0}, "other": None, "broken": None}
    assert "- other: N = 20, 10 s CPU (20 s wall), 10 x the DER's CPU time" in text
    assert "| der | 10 | ok | 1 | 2 | 0.05 | m/n |" in text and "- broken: not reached at any level" in text


def test_crosscheck_table_says_when_the_cable_environment_is_missing(tmp_path):
    from coilbench.studies.crosscheck_table import run_table
    table = run_table(["meander"], ["der"], tmp_path, duration=0.05, refine=1.0, cable=True,
                      cable_python=tmp_path / "no-such-python")
    assert [(r["backend"], r["status"]) for r in table.rows] == [
        ("der", "ok"), ("mujoco-cable", f"skipped ({tmp_path / 'no-such-python'} missing)")]
    assert table.comparisons == []   # nothing to compare the DER with
    assert "| meander | mujoco-cable | 5 | - | skipped" in (tmp_path / "table.md").read_text()
