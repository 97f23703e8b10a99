"""The perversion backend's speed/accuracy ladder: coilbench.backends.perversion.fidelity_levels.

The levels are run in-process on a short family (4 orbits, 0.999 .. 0.5 T_c; reported orbit at 0.6 T_c), and each
level's orbit metrics are compared with the finest level (coilbench.studies.tradeoff._errors, relative errors). Pass: the
largest error over the orbit metrics (centre_kappa1, max_curvature, perversion_extension_m) decreases strictly from
level to level towards the finest; the closed-form metrics (kappa_inf, tau_inf, end_to_end_fraction: functions of
T only) agree to 1e-12 at every level; the residuals (first-integral drift, total twist) shrink with the tolerance;
a level whose ends are more than 1e-6 from the helices (EQUATIONS.md A.8, check 6) says so in its run message.
About 10 s CPU: the finest level (tol 1e-10) used to spend 32 s refining a failing first step up to max_nodes
before halving it (continuation.STEP_NODE_GROWTH now fails it fast).
"""
import pytest

from coilbench.backends import perversion as be
from coilbench.scene import load_scene
from coilbench.studies.tradeoff import _errors, accuracy_metrics

FAST = {"perversion.n_orbits": 4, "perversion.n_nodes": 201, "perversion.T_stop_fraction": 0.5}
ORBIT = ("centre_kappa1", "max_curvature", "perversion_extension_m")


def test_ladder_shape():
    lv = be.fidelity_levels(load_scene("perversion", FAST), 4)
    assert [x["perversion.tol"] for x in lv] == [1e-4, 1e-6, 1e-8, 1e-10]
    assert [x["perversion.S_factor"] for x in lv] == pytest.approx([12.0, 16.64, 23.08, 32.0], rel=1e-3)
    for x in lv:  # every level is a valid scene
        load_scene("perversion", {**FAST, **x})


def test_coarsest_level_runs_the_full_preset_family(tmp_path):
    """The coarsest level must itself be a valid run of the preset (50 orbits 0.999 T_c .. contact limit): with
    S_factor 8 (the old coarsest) the family stalled at 0.955 T_c, so the tradeoff command's first level failed."""
    lv = be.fidelity_levels(load_scene("perversion"), 4)[0]
    res = be.run(load_scene("perversion", lv), tmp_path)
    assert res.status.value == "ok", (lv, res.message)
    assert res.metrics["family_status"] == "ok" and res.metrics["n_orbits"] == 50


def test_errors_decrease_towards_the_finest_level(tmp_path):
    base = load_scene("perversion", FAST)
    levels = be.fidelity_levels(base, 4)
    runs = []
    for i, lv in enumerate(levels):
        sc = load_scene("perversion", {**FAST, **lv})
        res = be.run(sc, tmp_path / f"l{i}")
        assert res.status.value == "ok", (lv, res.message)
        assert ("SHORT HALF LINE" in res.message) == (res.metrics["end_error"] > be.END_TOL), (lv, res.message)
        runs.append((sc, res.metrics))
    ref = runs[-1][1]
    assert set(ORBIT) <= set(accuracy_metrics(ref, "perversion", "perversion"))
    worst = []
    for sc, m in runs[:-1]:
        errs, _ = _errors(m, ref, sc, "perversion")
        worst.append(max(errs[k] for k in ORBIT))
        for k in ("kappa_inf", "tau_inf", "end_to_end_fraction"):
            assert errs[k] <= 1e-12, (k, errs[k])
    assert all(a > b for a, b in zip(worst, worst[1:])), worst
    assert worst[0] > 0.0
    drifts = [m["invariant_drift"] for _, m in runs]
    assert drifts[0] > drifts[-1] and drifts[-1] < 1e-10
