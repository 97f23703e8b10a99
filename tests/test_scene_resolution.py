"""The belt presets' two resolutions: numerics.dl for the DER, mujoco.dl for the MuJoCo backends.

The rule (coilbench.schema.mujoco, 'mujoco.dl'): a preset's [mujoco] dl is MuJoCo's default edge; an
explicit numerics.dl from the caller applies to every backend unless mujoco.dl is given with it.
"""
from __future__ import annotations

import pytest

from coilbench.scene import load_scene
from coilbench.schema import ConfigError

BELT_PRESETS = ["belt-meander", "belt-stretched", "belt-alternating", "belt-translated", "belt-static",
                "belt-static-curved"]


@pytest.mark.parametrize("preset", BELT_PRESETS)
def test_belt_presets_default_to_the_measured_resolution_rule(preset):
    # solvers/der/NOTES.md "the resolution rule on every preset": (L_gb/3.3, 10 ms) is the cheapest level within
    # 2 % of (dl/2, dt/2) on every preset; MuJoCo keeps L_gb/6.6 (first order, belt_matched_accuracy.md)
    sc = load_scene(preset)
    lgb = sc.derived()["Lgb_m"]
    assert sc["numerics.dl"] == pytest.approx(lgb / 3.3, rel=0.01)
    assert sc["numerics.dt"] == 1e-2
    assert sc["mujoco.dl"] == pytest.approx(lgb / 6.6, rel=0.01)
    m = sc.for_mujoco()
    assert m["numerics.dl"] == sc["mujoco.dl"]
    # everything but the edge is the same scene
    assert {k: v for k, v in m.params.items() if k != "numerics.dl"} == \
        {k: v for k, v in sc.params.items() if k != "numerics.dl"}


def test_an_explicit_numerics_dl_applies_to_mujoco_too():
    sc = load_scene("belt-meander", {"numerics.dl": 2e-3})
    assert sc["mujoco.dl"] == 0.0
    assert sc.for_mujoco()["numerics.dl"] == 2e-3
    # also through with_overrides (the sweeps and tools refine this way)
    sc2 = load_scene("belt-meander").with_overrides({"numerics.dl": 4e-3})
    assert sc2.for_mujoco()["numerics.dl"] == 4e-3
    # an override of another key keeps the preset's MuJoCo edge
    sc3 = load_scene("belt-meander").with_overrides({"run.duration": 3.0})
    assert sc3.for_mujoco()["numerics.dl"] == 5e-3


def test_mujoco_dl_given_with_numerics_dl_wins_for_mujoco_only():
    sc = load_scene("belt-meander", {"numerics.dl": 2e-3, "mujoco.dl": 4e-3})
    assert sc["numerics.dl"] == 2e-3
    assert sc.for_mujoco()["numerics.dl"] == 4e-3


def test_scene_without_mujoco_dl_is_unchanged_for_mujoco():
    sc = load_scene("cantilever")
    assert sc["mujoco.dl"] == 0.0
    assert sc.for_mujoco() is sc


def test_a_mujoco_dl_that_cannot_resolve_the_heel_is_refused_before_work():
    lgb = load_scene("belt-meander").derived()["Lgb_m"]
    with pytest.raises(ConfigError, match=r"mujoco.dl: must be <= min\(L_gb, deploy.height\)/2 = 0.0165 \[m\].*got 0.029"):
        load_scene("belt-meander", {"mujoco.dl": 0.9 * lgb})


def test_negative_mujoco_dl_is_refused_before_work():
    with pytest.raises(ConfigError, match=r"mujoco.dl.*\[m\].*-0.001"):
        load_scene("belt-meander", {"mujoco.dl": -1e-3})
