"""coilbench tradeoff: the speed/accuracy ladder, its errors, the recommendation, the PNG,
and the up-front refusal of bad input.

End-to-end: the DER cantilever (closed form q L^4 / 8EI, second-order convergence in dl) and the whip's
exact travelling loop (case I; closed-form loop energy, second order in N). Timing is never asserted.
"""
import json
import math

import pytest

from coilbench import cli
from coilbench.studies import tradeoff as T
from coilbench.schema import ConfigError
from coilbench.scene import load_scene


# ------------------------------------------------------------------------------------------ input

@pytest.mark.parametrize("text, val", [("2%", 0.02), ("0.02", 0.02), (" 5 % ".replace(" %", "%"), 0.05), ("100%", 1.0)])
def test_budget_parses(text, val):
    assert T.parse_budget(text) == pytest.approx(val)


@pytest.mark.parametrize("text, msg", [
    ("abc", r"--budget: must be a relative error such as 2% or 0.02 \[-\], got 'abc'"),
    ("0", r"--budget: must be in \(0, 100%\] .*got '0'"),
    ("-1%", r"--budget: must be in \(0, 100%\] .*got '-1%'"),
    ("150%", r"--budget: must be in \(0, 100%\] .*got '150%'"),
    ("nan", r"--budget: must be in \(0, 100%\] .*got 'nan'"),
])
def test_bad_budget_is_refused(text, msg):
    with pytest.raises(ConfigError, match=msg):
        T.parse_budget(text)


def test_levels_parse():
    lv = T.parse_levels("numerics.dl=4e-4,numerics.newton_tol=1e-6; numerics.dl=2e-4;")
    assert lv == [{"numerics.dl": 4e-4, "numerics.newton_tol": 1e-6}, {"numerics.dl": 2e-4}]


@pytest.mark.parametrize("text, msg", [
    ("numerics.dl=4e-4", r"--levels: need at least 2 levels separated by ';' \[-\], got 'numerics.dl=4e-4'"),
    ("numerics.dl=4e-4;numerics.dl", r"--levels: each level must be KEY=VALUE items .*got 'numerics.dl'"),
    ("=3;numerics.dl=1e-4", r"--levels: each level must be KEY=VALUE items .*got '=3'"),
])
def test_bad_levels_text_is_refused(text, msg):
    with pytest.raises(ConfigError, match=msg):
        T.parse_levels(text)


def test_cli_refuses_bad_input_before_any_work(tmp_path, capsys):
    out = tmp_path / "tr"
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--budget", "two", "--out", str(out)]) == 2
    assert "--budget: must be a relative error" in capsys.readouterr().err
    # an out-of-range level value is refused (naming the key, unit and range) before any level runs
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--levels",
                     "numerics.dl=4e-4;numerics.dl=-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--levels: level {'numerics.dl': -1}: numerics.dl" in err and "[m]" in err and "got -1" in err
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--levels",
                     "numerics.dl=4e-4;numerics.dx=1", "--out", str(out)]) == 2
    assert "numerics.dx" in capsys.readouterr().err
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--n-levels", "1", "--out", str(out)]) == 2
    assert "--n-levels: must be an integer >= 2 [-], got 1" in capsys.readouterr().err
    assert cli.main(["tradeoff", "cantilever", "--backend", "whip", "--out", str(out)]) == 2
    assert "--backend whip cannot run a scene of kind 'cantilever'" in capsys.readouterr().err
    # a shortcut the scene refuses (planar mode on a meandering belt, eps > 0) stops before the ladder runs
    assert cli.main(["tradeoff", "belt-meander", "--backend", "der", "--shortcut", "run.planar=true",
                     "--out", str(out)]) == 2
    assert "--shortcut: {'run.planar': True}: run.planar" in capsys.readouterr().err
    assert not out.exists()


# ---------------------------------------------------------------------------------- pure logic

def test_accuracy_metrics_exclude_bookkeeping():
    m = {"tip_deflection_m": 1e-5, "tip_deflection_theory_m": 1e-5, "tip_deflection_rel_error": 1e-4,
         "tip_error_over_length": 1e-6, "n_segments": 50, "newton_iterations": 3, "load_steps": 1}
    assert T.accuracy_metrics(m, "der", "cantilever") == ["tip_deflection_m"]
    mj = {"tip_deflection_m": 1e-5, "tip_x_m": 0.01, "tip_deflection_theory_m": 1e-5, "max_strain": 1e-4,
          "n_nodes": 51, "settled": True, "tip_deflection_rel_error_vs_small_deflection": 1e-2,
          "timestep_s": 1e-4, "step_cost_ms": 0.1, "cost_per_sim_second_s": 1.0}
    assert T.accuracy_metrics(mj, "mujoco", "cantilever") == ["tip_deflection_m", "tip_x_m"]
    w = {"max_tip_speed": 1.0, "energy_drift_rel": 1e-12, "angmom_drift_rel": 1e-3, "energy_initial_J": 400.0,
         "loop_energy_exact_J": 399.0, "newton_iterations_mean": 2.0, "scaled_length": 80.0, "case": "I",
         "tip_supersonic": False, "loop_speed_initial": 0.5}
    assert T.accuracy_metrics(w, "whip", "whip") == ["max_tip_speed", "energy_drift_rel", "energy_initial_J"]
    # belt runs: the run length (deposited length) and the continuation / belt-switch bookkeeping are not accuracies
    b = {"coil_radius_bar": 2.0, "deposited_length_bar": 40.0, "start_time_s": 0.0, "start_trace_points": 0,
         "start_contact_x_m": 0.01, "switch_time_s": 5.0, "switch_contact_x_m": 0.02, "initial_state": None,
         "heel_twist_bar": -1.2}
    assert T.accuracy_metrics(b, "der", "belt") == ["coil_radius_bar", "heel_twist_bar"]


def test_closed_form_used_only_where_valid():
    sc = load_scene("cantilever")  # 1 cm: sag/L = 1.7e-3, small deflection
    L = sc["rod.length"]
    e, ref = T._errors({"tip_deflection_m": 1.01e-5, "tip_deflection_theory_m": 1e-5}, None, sc, "der")
    assert e["tip_deflection_m"] == pytest.approx(0.01) and ref["tip_deflection_m"].startswith("closed form")
    # a large sag: the linear closed form is not a reference; the finest level is
    big = {"tip_deflection_m": 0.5 * L, "tip_deflection_theory_m": 3 * L}
    e, ref = T._errors(big, {"tip_deflection_m": 0.4 * L}, sc, "der")
    assert e["tip_deflection_m"] == pytest.approx(0.25) and ref["tip_deflection_m"] == "finest level"
    e, _ = T._errors(big, None, sc, "der")
    assert e["tip_deflection_m"] is None


def _lv(i, wall, err, status="ok"):
    return T.LevelResult(index=i, overrides={}, status=status, wall_time_s=wall, peak_rss_mb=1.0, metrics={},
                         errors={"a": err})


def test_recommendation_is_the_cheapest_level_within_budget():
    res = [_lv(0, 1.0, 0.10), _lv(1, 2.0, 0.015), _lv(2, 1.5, 0.019), _lv(3, 0.5, 0.01, "diverged"),
           _lv(4, 8.0, None)]
    assert T.recommend(res, 0.02).index == 2      # 1 and 2 qualify; 2 is cheaper
    assert T.recommend(res, 0.016).index == 1
    assert T.recommend(res, 0.2).index == 0
    assert T.recommend(res, 0.005) is None        # the diverged level and the reference never count
    assert math.isnan(res[4].max_error) and res[4].is_reference


def _timed(i, walls, err):
    """A level with repeated wall times ``walls`` [s] (median = its wall_time_s) and one error ``err``."""
    import statistics
    return T.LevelResult(index=i, overrides={}, status="ok", wall_time_s=statistics.median(walls), peak_rss_mb=1.0,
                         metrics={}, errors={"a": err}, wall_times_s=list(walls))


def test_recommendation_does_not_flip_inside_the_timing_noise():
    # two levels of about 3-6 ms whose order by median swaps between two identical runs (as measured for the
    # cantilever: 6.3 ms against 3.3 ms once, the other way the next time): their medians differ by less than the
    # spread of their repeats, so they tie, and the more accurate one is recommended both times
    runs = [([3.3e-3, 6.3e-3, 3.2e-3], [3.6e-3, 3.4e-3, 6.1e-3]),
            ([3.6e-3, 6.3e-3, 3.4e-3], [3.3e-3, 3.2e-3, 6.1e-3])]
    picks = []
    for coarse, fine in runs:
        res = [_timed(0, coarse, 0.010), _timed(1, fine, 0.001), _timed(2, [0.1, 0.1, 0.1], None)]
        picks.append(T.recommend(res, 0.02).index)
    assert picks == [1, 1]
    # without a spread, differences below TIE_FRACTION of the smaller median are ties as well
    res = [_timed(0, [1.0], 0.010), _timed(1, [1.0 + 0.9 * T.TIE_FRACTION], 0.001)]
    assert T.recommend(res, 0.02).index == 1
    # a difference well above the noise is not a tie: the cheaper level is recommended
    res = [_timed(0, [1.0, 1.01, 0.99], 0.010), _timed(1, [2.0, 2.01, 1.99], 0.001)]
    assert T.recommend(res, 0.02).index == 0


def test_repeat_plan():
    assert T.repeat_plan([], 1)
    assert T.repeat_plan([0.01] * 2, 3) and not T.repeat_plan([0.2] * 3, 3)   # 3 runs of 0.6 s in all
    assert T.repeat_plan([0.01] * 3, 3)                                      # short: until 0.5 s of runs
    assert not T.repeat_plan([0.001] * T.MAX_REPEATS, 3)
    assert not T.repeat_plan([T.REPEAT_BUDGET_S], 3)                         # a long run is not repeated


def _mv(i, value, status="ok", ref=False):
    """A level whose one metric 'm' [-] is measured against the finest level."""
    return T.LevelResult(index=i, overrides={}, status=status, wall_time_s=1.0 + i, peak_rss_mb=1.0,
                         metrics={"m": value}, errors={"m": None if ref else 0.0}, reference={"m": "finest level"})


def test_reference_convergence_estimates_the_finest_levels_own_error():
    # m(h) = 1 + 0.08 h with h = 1, 1/2, 1/4, 1/8: first order, the finest (h = 1/8) is 1 % off the limit 1
    vals = [1 + 0.08 / 2 ** i for i in range(4)]
    res = [_mv(i, v, ref=i == 3) for i, v in enumerate(vals)]
    c = T.reference_convergence(res)["m"]
    assert c["converging"] and c["levels"] == [1, 2, 3]
    assert c["q"] == pytest.approx(2.0, rel=1e-9)
    assert c["ref_error"] == pytest.approx(0.01 / vals[3], rel=1e-9)   # exact for geometric convergence


def test_reference_convergence_flags_a_ladder_that_does_not_converge(tmp_path):
    # the whip tip speed's pattern (measured): differences 0.87 %, 0.41 %, then 1.9 % at the finest level
    vals = [1.2906, 1.3018, 1.3072, 1.3316]
    res = [_mv(i, v, ref=i == 3) for i, v in enumerate(vals)]
    for r in res[:3]:
        r.errors = {"m": abs(r.metrics["m"] - vals[3]) / vals[3]}
    c = T.reference_convergence(res)["m"]
    assert not c["converging"] and c["ref_error"] == math.inf
    T.write_report(res, tmp_path, budget=0.02, title="synthetic")
    md = (tmp_path / "tradeoff.md").read_text()
    assert "NOT converging" in md and "WARNING: for m the finest level is not converged" in md
    # differences of alternating sign that shrink: converging, |d2| / (q - 1) bounds the reference's error
    # (m* = 1, m_i = 1 + 0.1 (-1/4)^i: true error of the finest 1.6e-3, bound |d2| / (q - 1) = 2.7e-3)
    vals_alt = [1 + 0.1 * (-0.25) ** i for i in range(4)]
    res = [_mv(i, v, ref=i == 3) for i, v in enumerate(vals_alt)]
    c = T.reference_convergence(res)["m"]
    assert c["converging"] and c["alternating"] and c["q"] == pytest.approx(4.0)
    true_err = abs(vals_alt[3] - 1) / vals_alt[3]
    assert true_err < c["ref_error"] < 2 * true_err
    # alternating and not shrinking: not converging
    res = [_mv(i, v, ref=i == 3) for i, v in enumerate([1.0, 1.2, 1.1, 1.2])]
    assert not T.reference_convergence(res)["m"]["converging"]
    # a metric equal at every level is not listed
    res = [_mv(i, 2.0, ref=i == 3) for i in range(4)]
    assert T.reference_convergence(res) == {}
    # a failed finest level: nothing can be said
    res = [_mv(i, v, status="diverged" if i == 3 else "ok") for i, v in enumerate(vals)]
    assert T.reference_convergence(res) == {}


def test_cli_checks_the_output_folder_before_any_work(tmp_path, capsys):
    f = tmp_path / "a-file"
    f.write_text("x")
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"--out: must be a writable folder [path], got '{f}' (an existing file)" in err
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--out", str(f / "sub")]) == 2
    assert f"--out: must be a writable folder [path], got '{f / 'sub'}' ('{f}' is a file" in capsys.readouterr().err
    assert cli.main(["tradeoff", "cantilever", "--backend", "der", "--repeats", "0", "--out", str(tmp_path / "t")]) == 2
    assert "--repeats: must be an integer >= 1 [-], got 0" in capsys.readouterr().err


def test_every_tradeoff_argument_has_help():
    import argparse
    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices["tradeoff"]
    assert all(a.help for a in p._actions), [a.dest for a in p._actions if not a.help]
    text = p.format_help()
    assert "(default 4)" in text and "(default 2%)" in text and "``" not in text


def test_readme_shortcut_line_at_reduced_size(tmp_path, capsys):
    """README: ``coilbench tradeoff belt-meander --backend der --budget 2% --shortcut run.twist=false``, here for
    0.2 s of belt time, two levels and one timed run each."""
    out = tmp_path / "tr"
    assert cli.main(["tradeoff", "belt-meander", "--backend", "der", "--budget", "2%", "--shortcut",
                     "run.twist=false", "--set", "run.duration=0.2", "--n-levels", "2", "--repeats", "1",
                     "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "shortcut {'run.twist': False}: time saved" in text
    rows = json.loads((out / "shortcuts.json").read_text())
    assert len(rows) == 1 and rows[0]["shortcut"] == {"run.twist": False} and rows[0]["status"] == "ok"
    assert rows[0]["wall_time_s"] > 0 and rows[0]["baseline_wall_time_s"] > 0
    assert math.isfinite(rows[0]["time_saved_frac"])
    assert {"tradeoff.md", "tradeoff.json", "tradeoff.png"} <= {p.name for p in out.iterdir()}
    assert not [p.name for p in out.rglob(".*.tmp")]  # atomic writes leave no temporary files


# ---------------------------------------------------------------------------------- end to end

@pytest.fixture(scope="module")
def cantilever_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tr_cant")
    res = T.run_tradeoff("cantilever", "der", levels=[{"numerics.dl": 4e-4}, {"numerics.dl": 2e-4},
                                                      {"numerics.dl": 1e-4}],
                         n_levels=3, base_overrides={}, out_dir=out)
    return out, res


def test_cantilever_errors_against_the_closed_form_converge_at_second_order(cantilever_run):
    out, res = cantilever_run
    assert [r.status for r in res] == ["ok"] * 3
    sc = load_scene("cantilever")
    from coilbench.analysis import cantilever_analysis
    theory = cantilever_analysis(sc, None)["tip_deflection_theory_m"]
    errs = [r.errors["tip_deflection_m"] for r in res]
    for r, e in zip(res, errs):  # recomputed here from the run's own metric
        assert e == pytest.approx(abs(r.metrics["tip_deflection_m"] - theory) / theory, rel=1e-12)
        assert r.reference["tip_deflection_m"] == "closed form tip_deflection_theory_m"
    order = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(1.6 < q < 2.4 for q in order), order
    assert set(res[0].errors) == {"tip_deflection_m"}  # no bookkeeping metric is counted as an error
    assert all(r.wall_time_s > 0 and r.peak_rss_mb > 10 for r in res)


def test_cantilever_report_table_recommendation_and_png(cantilever_run, tmp_path):
    out, res = cantilever_run
    errs = [r.errors["tip_deflection_m"] for r in res]
    budget = math.sqrt(errs[0] * errs[1])  # levels 1 and 2 are within it, level 0 is not
    data = T.write_report(res, tmp_path, budget=budget, title="cantilever / der")
    # levels 1 and 2 qualify: the cheaper of them, or the more accurate (2) when their times tie
    cheapest = min(res[1:], key=lambda r: r.wall_time_s)
    other = res[3 - cheapest.index]
    tie = other.wall_time_s - cheapest.wall_time_s <= T.timing_noise(other, cheapest)
    expected = res[2] if tie else cheapest
    assert data["recommended"] == expected.index
    md = (tmp_path / "tradeoff.md").read_text()
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("| level")]
    assert len(rows) == 3
    assert "| wall [s] | spread [s] | n | CPU [s] | peak RSS [MB] | max err | tip_deflection_m |" in md
    assert f"{100 * errs[0]:.3g}%" in rows[0]
    assert f"Recommended (cheapest within {100 * budget:g}%): level {expected.index}" in md
    j = json.loads((tmp_path / "tradeoff.json").read_text())
    assert j["levels"][2]["errors"]["tip_deflection_m"] == pytest.approx(errs[2])
    png = (tmp_path / "tradeoff.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    T.write_report(res, tmp_path, budget=0.1 * errs[2], title="cantilever / der")
    assert "none within budget" in (tmp_path / "tradeoff.md").read_text()


def test_default_ladders():
    sc = load_scene("cantilever")
    sc = type(sc)(**{**sc.__dict__, "backend": "der"})
    assert T.default_levels(sc, 3) == [{"numerics.dl": 2e-4}, {"numerics.dl": 1e-4}, {"numerics.dl": 5e-5}]
    w = load_scene("whip-loop")  # N = 320; the loop needs N >= 40
    assert T.default_levels(w, 4) == [{"whip.n_segments": n} for n in (80, 160, 320, 640)]
    assert T.default_levels(w, 6) == [{"whip.n_segments": n} for n in (40, 80, 160, 320, 640)]


def test_whip_loop_ladder_in_n(tmp_path):
    res = T.run_tradeoff("whip-loop", "whip", levels=[{"whip.n_segments": 40}, {"whip.n_segments": 80}],
                         n_levels=2, base_overrides={"run.duration": 2.5e-4}, out_dir=tmp_path)
    assert [r.status for r in res] == ["ok", "ok"]
    e = [r.errors["energy_initial_J"] for r in res]  # against the exact loop energy (thesis 4.28)
    assert res[0].reference["energy_initial_J"] == "closed form loop_energy_exact_J"
    assert 1.6 < math.log2(e[0] / e[1]) < 2.4, e
    assert res[1].errors["max_tip_speed"] is None and res[1].is_reference   # the finest level is the reference
    assert res[0].errors["energy_drift_rel"] < 1e-9  # energy-conserving scheme
    T.write_report(res, tmp_path, budget=0.05, title="whip-loop / whip")
    md = (tmp_path / "tradeoff.md").read_text()
    assert "| 1 | whip.n_segments=80 | ok |" in md and "| ref |" in md
