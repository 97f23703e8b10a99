"""The default viewer layout sent with every recording (a rerun blueprint), per scene kind."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rerun")

import rerun.blueprint as rrb  # noqa: E402
import rerun.chunk as rrc  # noqa: E402

from coilbench.rerun_sink import RecordOptions, RerunRecorder, default_blueprint  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402

KINDS = {"belt": "belt-meander", "whip": "whip-loop", "perversion": "perversion", "cantilever": "cantilever"}


def _walk(node, out=None):
    """Every view and container under ``node``, depth first."""
    out = [] if out is None else out
    for child in getattr(node, "contents", None) or []:
        if isinstance(child, (rrb.Container, rrb.View)):
            out.append(child)
            _walk(child, out)
    return out


def _vec(batch) -> np.ndarray:
    return np.asarray(batch.as_arrow_array().to_pylist()[0], dtype=float)


def _eye(view):
    ec = view.properties["EyeControls3D"]
    return _vec(ec.position), _vec(ec.look_target), _vec(ec.eye_up)


def _views(bp):
    return {v.name: v for v in _walk(bp.root_container) if isinstance(v, rrb.View)}


def test_belt_layout_frames_the_heel_and_shows_the_trace_from_above():
    L = 0.033
    heel = (np.array([0.02, -0.01, 0.0016]), np.array([0.03, 0.02, 0.0016]))
    trace = (np.array([-0.4, -0.05]), np.array([0.0, 0.07]))
    ents = {"/world/rod", "/world/contact", "/world/nozzle", "/world/belt/trace", "/series/energy/bend",
            "/series/energy/gravity", "/series/heel/heel_twist_bar", "/series/heel/n_active"}
    bp = default_blueprint("belt", lgb=L, height=0.5, extents={"/world/contact": heel}, trace_extent=trace,
                           entities=ents)
    root = bp.root_container
    main = root.contents[0]
    assert isinstance(root, rrb.Horizontal) and isinstance(main, rrb.Spatial3DView)
    assert str(main.origin) == "/world"
    pos, target, up = _eye(main)
    np.testing.assert_allclose(target[:2], 0.5 * (heel[0] + heel[1])[:2])   # on the heel
    assert 0 < target[2] <= 1.5 * L * 1.0001                                # near the belt, not the nozzle (0.5 m)
    assert 5 * L <= np.linalg.norm(pos - target) <= 10 * L                  # a few L_gb away
    np.testing.assert_array_equal(up, [0, 0, 1])
    views = _views(bp)
    top = views["deposited trace, belt frame, from above"]
    assert str(top.origin) == "/world/belt"
    pos, target, up = _eye(top)
    np.testing.assert_allclose(target, [-0.2, 0.01, 0.0])                   # the trace's centre, belt frame
    np.testing.assert_allclose(pos[:2], target[:2])                         # straight above it
    assert pos[2] >= 0.4                                                    # high enough to see its 0.4 m
    # the energy and heel plots in one group; no plot of a series that was not recorded
    group = next(c for c in _walk(root) if isinstance(c, rrb.Container) and c.name == "energy and heel")
    names = [v.name for v in group.contents]
    assert names == ["energy [J]", "heel twist rate x L_gb [-]", "nodes hanging [-]"]
    docs = next(c for c in _walk(root) if isinstance(c, rrb.Container) and c.name == "documents")
    assert not docs.visible and {str(v.origin) for v in docs.contents} >= {"/scene", "/coilbench/meta"}
    assert main.name in views and len([v for v in views.values() if isinstance(v, rrb.Spatial3DView)]) == 2


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_has_a_layout(kind):
    bp = default_blueprint(kind, lgb=0.03, extents={"/world/rod": (np.zeros(3), np.array([0.1, 0.0, 0.0]))},
                           entities={"/world/rod"})
    views = _views(bp)
    spatial = [v for v in views.values() if isinstance(v, rrb.Spatial3DView)]
    assert spatial and str(spatial[0].origin) == "/world"
    if kind == "whip":  # the plane of the whip, seen from above
        pos, target, _ = _eye(spatial[0])
        np.testing.assert_allclose(pos[:2], target[:2])
        assert pos[2] > target[2]
    elif kind != "belt":  # the rod framed: the target is the centre of what was recorded
        np.testing.assert_allclose(_eye(spatial[0])[1], [0.05, 0.0, 0.0])


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_recordings_carry_the_layout(tmp_path, kind):
    scene = load_scene(KINDS[kind])
    path = tmp_path / "r.rrd"
    rec = RerunRecorder(path, scene=scene, backend="test")
    rec.rod(0, 0.0, np.c_[np.linspace(0, 0.1, 10), np.zeros(10), np.zeros(10)])
    rec.close()
    reader = rrc.RrdReader(str(path))
    assert [b.application_id for b in reader.blueprints()] == ["coilbench"]
    assert "notes" not in rec._meta, rec._meta.get("notes")  # the layout was built and sent without a problem
    path2 = tmp_path / "none.rrd"
    RerunRecorder(path2, scene=scene, backend="test", options=RecordOptions(blueprint=False)).close()
    assert rrc.RrdReader(str(path2)).blueprints() == []
