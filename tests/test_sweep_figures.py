"""`coilbench figure`: every figure draws from a store, and the numbers it fits are the constants put in.

The store is filled by the synthetic `sweep-toy` backend, whose metrics follow the paper's equations with
known constants (tests/sweep_toy.py), so the data path store -> groups -> fits is checked exactly.
"""
from __future__ import annotations

import math
import re

import numpy as np

import pytest

from coilbench import analysis, figures
from coilbench.cli import main
from coilbench.schema import ConfigError
from coilbench.sweep import parse_spec, run_sweep
import sweep_toy as toy

H = '[sweep]\nname = "{n}"\nscene = "{sc}"\nbackend = "sweep-toy"\nmode = "{m}"\n'
SPECS = [
    H.format(n="hyst", sc="belt-meander", m="hysteresis")
    + '[set]\n"run.duration" = 0.01\nH_bar = 15.0\n[hysteresis]\nspeeds = [0.01, 0.02, 0.04]\n',
    H.format(n="kappa", sc="belt-meander", m="grid")
    + '[set]\n"run.duration" = 0.01\nH_bar = 15.0\n"deploy.speed" = 0.02\n'
      '[grid]\nkappa_n_bar = [0.0, 0.15, 0.3, 0.4, 0.5]\neps = [0.05, 0.1, 0.2, 0.8]\n',
    H.format(n="onset", sc="belt-meander", m="grid")
    + 'lgb_via = "radius"\n[set]\n"run.duration" = 0.01\n"deploy.speed" = 0.02\n'
      '[grid]\nLgb = [0.01, 0.033]\nH_bar = [15.0, 61.0, 121.0]\neps = [0.05, 0.1, 0.2]\n',
    H.format(n="static", sc="belt-static", m="grid")
    + '[set]\n"run.duration" = 0.01\n[grid]\nkappa_n_bar = [0.0, 0.2, 0.5, 1.0]\nH_bar = [15.0, 30.0]\n',
]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("fig") / "toy.sqlite"
    for text in SPECS:
        rep = run_sweep(parse_spec(text), path, workers=0, quiet=True)
        assert rep.status.value == "complete", rep.message
    return path


def _num(text: str) -> float:
    return float(re.search(r"=\s*(-?[\d.]+)", text).group(1))


def _is_png(path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_the_phase_figures_draw_a_png_from_their_runs(store, tmp_path):
    # (the other figures are drawn, and their numbers checked, by the tests below)
    assert set(figures.FIGURES) == {"phase-v-vb", "phase-kappa-eps", "phase-h-eps", "coil-radius",
                                    "inversion-length", "meander-eps", "tau-eps", "onset-lgb-h", "curvature"}
    for name in ("phase-kappa-eps", "phase-h-eps"):
        res = figures.draw(name, store, tmp_path / f"{name}.png")
        assert _is_png(res.path) and res.path.stat().st_size > 20_000, name
        assert res.n_runs > 0, name
    res = figures.draw("phase-kappa-eps", store, tmp_path / "k.png")
    # at kappa_n_bar = 0.15 the toy's grid puts meandering up to 0.2 and translated coiling at 0.8
    assert "kappa_n_bar=0.15: eps boundary meandering | translated coiling" in res.numbers


def test_onset_figure_recovers_d1_and_beta(store, tmp_path):
    res = figures.draw("onset-lgb-h", store, tmp_path / "o.png")
    assert _num(res.numbers["D1 (paper 1.22 ± 0.01)"]) == pytest.approx(toy.TOY_D1, abs=1e-3)
    assert _num(res.numbers["beta (paper 7.14 ± 0.02)"]) == pytest.approx(toy.TOY_BETA, abs=1e-3)
    # lambda_0 is the same for both L_gb at one H_bar (Fig. 4F: independent of L_gb)
    l0 = {k: _num(v) for k, v in res.numbers.items() if k.startswith("lambda_0 at")}
    assert len(l0) == 6
    assert l0["lambda_0 at Lgb=1 cm, H_bar=15"] == pytest.approx(l0["lambda_0 at Lgb=3.3 cm, H_bar=15"], abs=1e-9)


def test_curvature_figure_recovers_b1_b2_kappa_c(store, tmp_path):
    res = figures.draw("curvature", store, tmp_path / "c.png")
    kc = (toy.TOY_B2 - (toy.TOY_D1 * math.log(15.0) + toy.TOY_BETA)) / toy.TOY_B1 ** 2
    assert _num(res.numbers["Lgb=3.3 cm, H̄=15: B1"]) == pytest.approx(toy.TOY_B1, abs=1e-3)
    assert _num(res.numbers["Lgb=3.3 cm, H̄=15: B2"]) == pytest.approx(toy.TOY_B2, abs=1e-3)
    assert _num(res.numbers["Lgb=3.3 cm, H̄=15: kappa_c"]) == pytest.approx(kc, abs=1e-3)
    # the hinge through A0 = lambda_0/C2 is an independent estimate of the same kappa_c, and its plateau is
    # the straight rod's A0 (Eq. 6 over C2)
    assert _num(res.numbers["Lgb=3.3 cm, H̄=15: kappa_c from A0"]) == pytest.approx(kc, abs=1e-3)
    a00 = (toy.TOY_D1 * math.log(15.0) + toy.TOY_BETA) / toy.TOY_C2
    assert _num(res.numbers["Lgb=3.3 cm, H̄=15: A0(kappa_n = 0) from the A0 fit"]) == pytest.approx(a00, abs=1e-3)
    # (kappa_n_bar = 0 also collects the straight-rod runs of the store's other sweeps at H_bar = 15)
    used = res.numbers["Lgb=3.3 cm, H̄=15: kappa_n_bar values (runs)"]
    assert used.startswith("0 (") and used.endswith("), 0.15 (3), 0.3 (3), 0.4 (3), 0.5 (3)"), used


def test_meander_tau_inversion_and_coil_figures_recover_their_constants(store, tmp_path):
    m = figures.draw("meander-eps", store, tmp_path / "m.png").numbers
    c1c2 = m["Lgb=3.3 cm, H̄=15: C1, C2 (paper -2.48, 3.20)"]
    assert [float(x) for x in c1c2.split(",")] == pytest.approx([toy.TOY_C1, toy.TOY_C2], abs=1e-3)
    assert _num(m["Lgb=3.3 cm, H̄=15: amplitude exponent (paper 1/2)"]) == pytest.approx(0.5, abs=1e-3)
    t = figures.draw("tau-eps", store, tmp_path / "t.png").numbers
    assert all(_num(v) == pytest.approx(toy.TOY_TAU_A, abs=1e-3) for v in t.values()) and t
    inv = figures.draw("inversion-length", store, tmp_path / "i.png").numbers
    assert inv and all(_num(v) == pytest.approx(toy.TOY_LINV_SLOPE, abs=1e-3) for v in inv.values())
    cr = figures.draw("coil-radius", store, tmp_path / "r.png")
    assert float(cr.numbers["coil_radius_bar (one circle) at kappa_n = 0 (Eq. 3: 2)"].split()[0]) == pytest.approx(2.0, abs=1e-6)
    # Fig. 2C is at H_bar = 15: the static sweep's H_bar = 30 runs are left out and said so
    cs = figures.draw("coil-radius", store, tmp_path / "r.png", sweep="static")
    assert cs.n_runs == 4 and cs.notes == ["left out: 4 static runs at H_bar 30 (Fig. 2C is at H_bar = 15)"]


def _arc(p0, heading, radius, turn, n):
    """Points of a circular arc from p0 at ``heading`` [rad], turning by ``turn`` [rad] (> 0: left)."""
    side = 1.0 if turn > 0 else -1.0
    c = p0 + radius * np.array([-math.sin(heading), math.cos(heading)]) * side
    a0 = heading - side * math.pi / 2
    a = a0 + np.linspace(0.0, turn, n)
    return c + radius * np.column_stack([np.cos(a), np.sin(a)]), heading + turn


def test_coil_turn_radii_fits_each_turn_and_splits_at_a_reversal():
    # 3 left turns of radius 2 L_gb, then a reversal of the coiling direction and 3 right turns of radius 1.2
    left, h = _arc(np.zeros(2), 0.0, 2.0 * LGB, 6 * math.pi, 3000)
    right, _ = _arc(left[-1], h, 1.2 * LGB, -6 * math.pi, 3000)
    radii = figures.coil_turn_radii(np.vstack([left, right[1:]]), LGB, 0.0)
    # a turn that spanned the reversal would be no circle (its radius neither 2 nor 1.2)
    assert len(radii) >= 4 and all(min(abs(r - 2.0), abs(r - 1.2)) < 0.02 for r in radii), radii
    assert sum(abs(r - 2.0) < 0.02 for r in radii) >= 2 and sum(abs(r - 1.2) < 0.02 for r in radii) >= 2, radii
    # the start-up cut: past 6 pi * 2 L_gb of arclength only the right turns remain
    late = figures.coil_turn_radii(np.vstack([left, right[1:]]), LGB, 12.0 * math.pi + 0.5)
    assert late and all(abs(r - 1.2) < 0.02 for r in late), late


def test_phase_diagram_boundaries_bracket_the_true_thresholds(store, tmp_path):
    res = figures.draw("phase-v-vb", store, tmp_path / "p.png", sweep="hyst")
    assert res.n_runs == 3 * 41
    got = {k: v for k, v in res.numbers.items() if k.startswith("eps boundary")}
    cuts = dict(zip(["meandering | stretched coiling", "stretched coiling | alternating loops",
                     "alternating loops | translated coiling"], [0.32, 0.47, 0.62]))
    for pair, true in cuts.items():
        mid, half = (float(x) for x in re.findall(r"[\d.]+", got[f"eps boundary {pair}"])[:2])
        assert abs(mid - true) <= half + 1e-9 and half <= 0.025 + 1e-9, pair
    # boundaries are lines through the origin (the toy's pattern depends on eps only)
    lines = [k for k in res.numbers if k.startswith("line ")]
    assert len(lines) == 5
    for k, v in res.numbers.items():
        if k.startswith("line "):
            assert abs(float(v.split()[0])) < 1e-9, (k, v)


def test_a_wrong_or_empty_selection_is_an_error_and_keeps_a_good_figure(store, tmp_path, capsys):
    good = tmp_path / "coil.png"
    assert figures.draw("coil-radius", store, good, sweep="static").n_runs > 0
    before = good.read_bytes()
    # a sweep the store does not hold
    assert main(["figure", "coil-radius", "--store", str(store), "--sweep", "statik", "--out", str(good)]) == 2
    err = capsys.readouterr().err
    assert f"--sweep: no sweep 'statik' in {store}; did you mean 'static'? (sweeps: hyst, kappa, onset, static)" in err
    # a sweep whose runs do not suit the figure (the onset sweep has no static coils)
    assert main(["figure", "coil-radius", "--store", str(store), "--sweep", "onset", "--out", str(good)]) == 2
    err = capsys.readouterr().err
    assert "figure coil-radius: none of the 18 'ok' runs of" in err and f"{good} not written" in err
    assert good.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))
    # a store without any finished run
    path = tmp_path / "empty.sqlite"
    spec = parse_spec(SPECS[0].replace('"hyst"', '"e"').replace("[0.01, 0.02, 0.04]", "[0.01]")
                      .replace('"run.duration" = 0.01', '"run.duration" = 0.01\n"run.seed" = 14'))  # always fails
    run_sweep(spec, path, workers=0, quiet=True)
    with pytest.raises(ConfigError, match=r"figure onset-lgb-h: no finished \('ok'\) run in .*: nothing to draw"):
        figures.draw("onset-lgb-h", path, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_figure_cli_and_errors(store, tmp_path, capsys):
    assert main(["figure", "--list"]) == 0
    assert "phase-v-vb" in capsys.readouterr().out
    assert main(["figure", "tau-eps", "--store", str(store), "--out", str(tmp_path / "t.png")]) == 0
    assert "tau exponent a" in capsys.readouterr().out
    assert main(["figure", "tau-epz", "--store", str(store)]) == 2
    assert "unknown figure 'tau-epz'; did you mean 'tau-eps'?" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=r"--out: must be a writable .png file \[path\], got '.*t.jpg'"):
        figures.draw("tau-eps", store, tmp_path / "t.jpg")
    # the output path is checked before the store is read or anything is drawn
    (tmp_path / "d.png").mkdir()
    assert main(["figure", "tau-eps", "--store", str(store), "--out", str(tmp_path / "d.png")]) == 2
    assert "--out: must be a writable .png file [path]" in capsys.readouterr().err
    assert main(["figure", "tau-eps", "--store", str(tmp_path / "none.sqlite"), "--out",
                 str(tmp_path / "t.png" / "x.png")]) == 2
    assert "--out: must be a writable .png file [path]" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=r"no results store"):
        figures.draw("tau-eps", tmp_path / "none.sqlite")


def test_a_run_without_a_pattern_metric_is_classified_from_its_trace(tmp_path):
    import numpy as np
    lgb = 0.033
    x = np.linspace(0, 60 * lgb, 3000)
    tr = np.column_stack([x, 1.5 * lgb * np.sin(2 * np.pi * x / (10 * lgb))])  # A = 3 Lgb peak to peak, lambda = 10 Lgb
    f = tmp_path / "trace.csv"
    np.savetxt(f, tr, delimiter=",", header="x_m,y_m", comments="")
    row = {"metrics": {}, "files": {"trace": str(f)}, "derived": {"Lgb_m": lgb}}
    assert figures._metric(row, "pattern") == "meandering"
    assert figures._metric({"metrics": {}, "files": {}, "derived": {"Lgb_m": lgb}}, "pattern") is None


# ------------------------------------------------------------------ which runs the meander fits use

LGB = 0.033


def _meander_trace(n_l=100.0, lam=(10.0, 10.0), amp=(1.0, 1.0)):
    """A sinusoid y = A(x) sin(phase) over n_l L_gb along x [m]: wavelength and semi-amplitude [L_gb] vary
    linearly from the first to the second value of each pair."""
    import numpy as np
    x = np.linspace(0.0, n_l, 20000)
    lam_x = np.interp(x, [0, n_l], lam)
    phase = 2 * np.pi * np.concatenate([[0.0], np.cumsum(np.diff(x) / lam_x[1:])])
    y = np.interp(x, [0, n_l], amp) * np.sin(phase)
    return np.column_stack([x, y]) * LGB


def test_meander_regularity_passes_a_steady_meander_and_fails_growing_changing_or_looping_ones():
    import numpy as np
    ok = analysis.meander_regularity(_meander_trace(), LGB)
    assert ok["regular"], ok["reason"]
    assert [h["wavelength_bar"] for h in ok["halves"]] == pytest.approx([10.0, 10.0], rel=1e-3)
    assert [h["amplitude_bar"] for h in ok["halves"]] == pytest.approx([1.0, 1.0], rel=2e-3)
    # a 14 % amplitude change over the trace is a 10 % change between the halves' means: still regular
    assert analysis.meander_regularity(_meander_trace(amp=(1.0, 1.14)), LGB)["regular"]
    # amplitude growing 0.5 -> 1.5 across the trace: the halves' amplitudes differ by ~ 33 %
    grow = analysis.meander_regularity(_meander_trace(amp=(0.5, 1.5)), LGB)
    assert not grow["regular"] and "amplitudes" in grow["reason"]
    # wavelength 8 -> 12 L_gb: the halves' wavelengths differ by ~ 17 %
    chg = analysis.meander_regularity(_meander_trace(lam=(8.0, 12.0)), LGB)
    assert not chg["regular"] and "wavelengths" in chg["reason"]
    # straight, with one loop in the first half of the window (x = 40 L_gb)
    x = np.linspace(0.0, 100.0, 5000)
    t = np.linspace(0.0, 2 * np.pi, 400)
    loop = np.column_stack([40.0 + 1.2 * np.sin(t), 1.2 - 1.2 * np.cos(t)])
    tr = np.vstack([np.column_stack([x[x < 40], 0 * x[x < 40]]), loop, np.column_stack([x[x > 40], 0 * x[x > 40]])])
    lp = analysis.meander_regularity(tr * LGB, LGB)
    assert not lp["regular"] and "crosses itself" in lp["reason"]
    # a sinusoid that is not one (noise only) fails the R^2 test
    rng = np.random.default_rng(0)
    xs = np.linspace(0.0, 100.0, 4000)
    noise = analysis.meander_regularity(np.column_stack([xs, 0.3 * rng.standard_normal(xs.size)]) * LGB, LGB)
    assert not noise["regular"]


def _row(tmp_path, name, trace, *, eps, pattern="meandering", seed=0, initial_state=None, amp=1.0, lam=10.0):
    import numpy as np
    d = tmp_path / name
    d.mkdir()
    f = d / "trace.csv"
    np.savetxt(f, trace, delimiter=",", header="x_m,y_m", comments="")
    return {"out_dir": str(d), "files": {"trace": str(f)},
            "params": {"run.seed": seed, "run.initial_state": initial_state},
            "derived": {"Lgb_m": LGB, "H_bar": 21.0, "kappa_n_bar": 0.0, "epsilon": eps},
            "metrics": {"pattern": pattern, "amplitude_bar": amp, "wavelength_bar": lam}}


def test_meander_groups_keep_regular_meanders_of_every_seed_and_drop_the_rest(tmp_path):
    steady = _meander_trace()
    rows = [
        _row(tmp_path, "a", steady, eps=0.1, seed=0, lam=9.0),
        _row(tmp_path, "b", steady, eps=0.1, seed=1, lam=9.2),          # a second seed: a second point
        _row(tmp_path, "c", _meander_trace(amp=(0.3, 1.5)), eps=0.2),  # still growing: irregular
        _row(tmp_path, "d", steady, eps=0.3, pattern="other"),          # not meandering
        _row(tmp_path, "e", steady, eps=0.15, lam=8.0),                 # continued by f: superseded
    ]
    rows.append(_row(tmp_path, "f", steady, eps=0.15, lam=8.5, initial_state=str(tmp_path / "e" / "final_state.npz")))
    excluded = []
    groups = figures.meander_groups(rows, excluded)
    assert list(groups) == [(3.3, 21.0, 0.0)]
    assert sorted(groups[(3.3, 21.0, 0.0)]) == [(0.1, 1.0, 9.0), (0.1, 1.0, 9.2), (0.15, 1.0, 8.5)]
    why = {eps: reason for _, eps, _, reason in excluded}
    assert set(why) == {0.2, 0.3, 0.15}
    assert why[0.2].startswith("irregular meander: halves' amplitudes")
    assert why[0.3] == "pattern 'other'"
    assert why[0.15].startswith("continued by another run")


def _hyst_rows(thresholds_up, thresholds_down, speeds=(0.03, 0.045), n=20):
    """Synthetic hysteresis chains: on each branch the pattern is the first of (label, eps_lo) with eps >= eps_lo."""
    rows = []
    for v in speeds:
        for d, th in (("up", thresholds_up), ("down", thresholds_down)):
            for k in range(n + 1):
                e = k / n
                lab = next(lab for lab, lo in th if e >= lo - 1e-12)
                rows.append({"params": {"deploy.speed": v, "belt.speed": (1 - e) * v},
                             "derived": {"epsilon": e, "kappa_n_bar": 0.0}, "direction": d,
                             "metrics": {"pattern": lab}})
    return rows


def test_phase_diagram_reports_each_hysteresis_branch_and_speed(tmp_path):
    up = [("static coiling", 0.875), ("translated coiling", 0.675), ("alternating loops", 0.425),
          ("other", 0.0)]
    down = [("static coiling", 0.875), ("alternating loops", 0.575), ("meandering", 0.025), ("straight", 0.0)]
    res = figures.fig_phase_v_vb(_hyst_rows(up, down), tmp_path / "h.png")
    assert _is_png(res.path) and res.n_runs == 2 * 2 * 21
    def mid_half(key):
        return tuple(float(x) for x in re.findall(r"[\d.]+", res.numbers[key])[:2])
    for key, true in [("up branch: eps boundary alternating loops | translated coiling", 0.675),
                      ("up branch: eps boundary translated coiling | static coiling", 0.875),
                      ("down branch: eps boundary meandering | alternating loops", 0.575),
                      ("down branch: eps boundary straight | meandering", 0.025),
                      ("up branch, v = 3 cm/s: eps boundary alternating loops | translated coiling", 0.675),
                      ("down branch, v = 4.5 cm/s: eps boundary meandering | alternating loops", 0.575)]:
        mid, half = mid_half(key)
        assert abs(mid - true) <= half + 1e-9 and half <= 0.025 + 1e-9, key
    # the up branch never meanders, so it has no meandering boundary; 'other' is not a phase
    assert not any(k.startswith("up branch") and "meandering" in k for k in res.numbers)
    # pooled over both branches the two states coexist (alternating loops down to eps 0.45 going up,
    # meandering up to 0.55 going down), which the pooled boundary flags
    assert res.numbers["eps boundary meandering | alternating loops"] == "0.5000 ± 0.0500 (multistable overlap)"


def test_phase_diagram_draws_only_the_phase_sweep_of_a_mixed_store(store, tmp_path):
    # the store also holds grid sweeps of straight rods at v = 2 cm/s (kappa, onset): they are not on a branch
    res = figures.draw("phase-v-vb", store, tmp_path / "p.png")
    assert res.n_runs == 3 * 41
    assert any(n.startswith("left out") and "not on a hysteresis branch" in n and "kappa" in n and "onset" in n
               for n in res.notes), res.notes
    assert res.numbers == figures.draw("phase-v-vb", store, tmp_path / "q.png", sweep="hyst").numbers


def test_phase_diagram_keeps_one_configuration():
    up = [("alternating loops", 0.425), ("meandering", 0.0)]
    rows = _hyst_rows(up, up)
    for r in rows:
        r["params"]["deploy.height"] = 0.5
    other = _hyst_rows([("static coiling", 0.0)], [("static coiling", 0.0)], speeds=(0.03,))
    for r in other:
        r["params"]["deploy.height"] = 1.0
        r["sweep"] = "tall"
    pts, notes = figures.phase_sweep_runs(rows + other)
    assert len(pts) == len(rows) and all(r["params"]["deploy.height"] == 0.5 for r in pts)
    assert notes == [f"left out {len(other)} runs of another configuration (sweeps: tall; deploy.height = 1.0 vs 0.5)"]


def test_draw_selects_one_hysteresis_branch_or_one_seed(store, tmp_path):
    # 3 chains of 41 runs: vb up from 0 to v (21 runs), then back down (20)
    assert figures.draw("phase-v-vb", store, tmp_path / "d.png", sweep="hyst", branch="down").n_runs == 3 * 20
    up = figures.draw("phase-v-vb", store, tmp_path / "u.png", sweep="hyst", branch="up")
    assert up.n_runs == 3 * 21 and not any(k.startswith("down branch") for k in up.numbers)
    # the toy runs are all seed 0: seed 0 draws the same figure, another seed has no run
    full = figures.draw("curvature", store, tmp_path / "c.png", sweep="kappa")
    assert figures.draw("curvature", store, tmp_path / "c0.png", sweep="kappa", seed=0).numbers == full.numbers
    with pytest.raises(ConfigError, match=r"no finished \('ok'\) run in .*, seed 3: nothing to draw"):
        figures.draw("curvature", store, tmp_path / "c3.png", sweep="kappa", seed=3)
    # the grid sweeps have no hysteresis branch
    with pytest.raises(ConfigError, match=r"no finished \('ok'\) run in .*, down branch: nothing to draw"):
        figures.draw("curvature", store, tmp_path / "cd.png", sweep="kappa", branch="down")
    for bad, msg in ((dict(branch="sideways"), "branch must be 'up' or 'down'"),
                     (dict(seed=-1), "seed must be an integer >= 0")):
        with pytest.raises(ConfigError, match=msg):
            figures.draw("curvature", store, tmp_path / "x.png", **bad)
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "c3.png").exists()
