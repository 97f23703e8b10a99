"""Stability matrix at CI size for the whip: every point stable or refused.

The verdicts are computed by coilbench.studies.stability from the run outputs (finite state and metrics,
relative energy drift below 1e-3), not from the backend's own status alone.
"""
from pathlib import Path

import pytest

from coilbench.studies.stability import Outcome, Point, check_invariants, evaluate, matrix_markdown, whip_points


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    root = tmp_path_factory.mktemp("stab_whip")
    return [evaluate(p, root) for p in whip_points()]


def test_whip_points_cover_the_issue_axes():
    pts = whip_points()
    tapers = sorted(p.overrides["whip.taper"] for p in pts if "whip.taper" in p.overrides)
    assert tapers[:2] == [0.95, 0.99]  # tip areas 1 - A = 1/20 and 1/100
    speeds = sorted(p.overrides["whip.loop_speed"] for p in pts if "whip.loop_speed" in p.overrides)
    assert speeds[0] <= 0.01 and 0.99 in speeds
    tensions = [p.overrides["whip.handle_tension"] for p in pts if "whip.handle_tension" in p.overrides]
    assert min(tensions) == 0.0 and max(tensions) >= 1e5


def test_every_whip_point_is_stable_or_refused(outcomes):
    table = matrix_markdown(outcomes)
    bad = [o for o in outcomes if o.verdict not in ("stable", "refused")]
    assert not bad, table


def test_out_of_range_whip_inputs_are_refused_with_the_reason(outcomes):
    by_label = {o.point.label: o for o in outcomes}
    c1 = by_label["c = 1 c0 (must be refused: supersonic loop)"]
    assert c1.verdict == "refused" and "whip.loop_speed" in c1.detail and "got 1.0" in c1.detail
    a1 = by_label["taper A = 1 (must be refused: zero tip area)"]
    assert a1.verdict == "refused" and "whip.taper" in a1.detail


def test_stable_whip_points_conserve_energy(outcomes):
    stable = [o for o in outcomes if o.verdict == "stable"]
    assert len(stable) >= 7
    for o in stable:
        assert abs(o.metrics["energy_drift_rel"]) < 1e-3


def test_invariant_check_flags_a_silently_wrong_whip_run(tmp_path):
    from coilbench.scene import load_scene
    sc = load_scene("whip-crack")
    assert check_invariants(sc, {"metrics": {"energy_drift_rel": 0.05}}, tmp_path) == [
        "whip energy drift 0.05 > 1e-3"]
    assert check_invariants(sc, {"metrics": {"max_tip_speed": float("nan")}}, tmp_path) == [
        "metric max_tip_speed is not finite"]
