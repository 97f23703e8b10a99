"""Round trip: synthetic rod states through the rerun sink, read back with coilbench.replay.

Tolerances (what the recording stores):
- positions, traces, strips, points, belt origin: float32, so the read value must equal
  ``np.float32(x)`` exactly (bit for bit), i.e. within 2**-24 relative of the float64 input;
- directors: stored as float32 arrows of length L, read back as ``arrow / L``: |d_read - d| <= 2**-23;
- twist, scalar series, the family parameter: float64, bit-exact; with float64=True, positions too;
- sim time: integer nanoseconds, |t_read - t| <= 0.5 ns (+ float64 rounding); steps exact.
"""
from __future__ import annotations

import inspect

import numpy as np
import pytest

pytest.importorskip("rerun")

from coilbench.record import NullRecorder, make_recorder  # noqa: E402
from coilbench.rerun_sink import RecordOptions, RerunRecorder  # noqa: E402
from coilbench.replay import read_recording  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from coilbench.schema import ConfigError  # noqa: E402

F32_REL = 2.0 ** -24


def _frames(rng, n_frames=23, n0=12):
    """Synthetic rod states: a helix-like centreline that grows by one node every 5 frames."""
    out = []
    for i in range(n_frames):
        n = n0 + i // 5
        s = np.linspace(0.0, 0.3, n)
        x = np.c_[0.02 * np.cos(40 * s + i), 0.02 * np.sin(40 * s + i), 0.5 - s] + 1e-4 * rng.standard_normal((n, 3))
        # orthonormal frames, rows d1, d2, tangent: a random rotation about each edge's tangent
        t = np.diff(x, axis=0)
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        a = np.cross(t, rng.standard_normal((n - 1, 3)))
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        out.append((x, np.stack([a, np.cross(t, a), t], axis=1), rng.standard_normal(n - 1)))
    return out


def _record(path, rng, *, options=None, n_frames=23, close=True):
    scene = load_scene("belt-meander")
    rec = make_recorder(path, scene=scene, backend="test", options=options or RecordOptions(stride=3, block=7,
                                                                                           director_every=3))
    frames = _frames(rng, n_frames)
    truth = {"steps": [], "t": [], "frames": frames, "energy": [], "trace": [], "nozzle": [], "belt": []}
    for i, (x, d, tw) in enumerate(frames):
        step = 3 * i
        t = step * 0.0123456789
        rec.rod(step, t, x, d, twist=tw)
        e = {"bend": float(rng.random()), "kinetic": float(rng.random())}
        rec.scalars(step, t, "energy", e)
        tr = rng.standard_normal((2 * i + 1, 2)) * 0.05
        rec.trace(step, t, tr)
        noz = [0.0, 0.0, 0.5 + 0.001 * i]
        rec.points(step, t, "nozzle", noz)
        rec.belt(step, t, [0.02 * t, 0.0, 0.0])
        rec.trail(step, t, "tip", [0.1 * i, 0.0, 0.01 * i])
        for k, v in (("steps", step), ("t", t), ("energy", e), ("trace", tr), ("nozzle", noz),
                     ("belt", [0.02 * t, 0, 0])):
            truth[k].append(v)
    img = rng.integers(0, 256, (17, 29), dtype=np.uint8)
    rec.image(99, 1.5, "linescan", img)
    rec.strip(4, 0.25, "whip", np.c_[np.linspace(0, 1, 9), np.sin(np.linspace(0, 1, 9))])
    fam = [np.c_[np.linspace(0, 1, 7 + k), np.zeros(7 + k), np.full(7 + k, 0.1 * k)] for k in range(4)]
    for k, f in enumerate(fam):
        rec.family(k, 0.5 * k + 0.125, f, name="orbits", value_name="tension")
    rec.text("notes", "hello")
    truth.update(image=img, fam=fam, scene=scene)
    if close:
        rec.close()
    return rec, truth


def test_roundtrip_recovers_states_to_float32(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / "r.rrd"
    _, truth = _record(path, rng)
    r = read_recording(path)
    assert r.complete and r.meta["backend"] == "test" and r.meta["scene"] == "belt-meander"
    assert r.scene_toml == truth["scene"].to_toml()
    assert r.scene().params == truth["scene"].params
    assert r.lgb == pytest.approx(truth["scene"].derived()["Lgb_m"], rel=1e-12)
    rod = r.rods["rod"]
    np.testing.assert_array_equal(rod.positions.steps, truth["steps"])
    assert np.max(np.abs(rod.positions.t - np.array(truth["t"]))) <= 0.5e-9 + 1e-15
    assert len(rod.positions.data) == len(truth["frames"])
    L = r.meta["director_length_m"]
    for i, (x, d, tw) in enumerate(truth["frames"]):
        got = rod.positions.data[i]
        assert got.dtype == np.float32 and got.shape == x.shape
        np.testing.assert_array_equal(got, x.astype(np.float32))
        assert np.all(np.abs(got - x) <= F32_REL * np.abs(x) + 1e-300)
        np.testing.assert_array_equal(rod.twist[i], tw)  # float64, exact
        edges = np.arange(0, len(x) - 1, 3)
        np.testing.assert_array_equal(rod.director_edges[i], edges)
        # directors[e] rows: d1, d2, tangent
        assert np.max(np.abs(rod.d1[i] - d[edges, 0])) <= 2.0 ** -23
        assert np.max(np.abs(rod.d2[i] - d[edges, 1])) <= 2.0 ** -23
    assert L > 0
    steps, t, bend = r.series["energy/bend"]
    np.testing.assert_array_equal(steps, truth["steps"])
    np.testing.assert_array_equal(bend, [e["bend"] for e in truth["energy"]])
    for i, tr in enumerate(truth["trace"]):
        np.testing.assert_array_equal(r.trace.data[i], tr.astype(np.float32))
    np.testing.assert_array_equal(r.final_trace, truth["trace"][-1].astype(np.float32))
    np.testing.assert_array_equal(np.concatenate(r.points["nozzle"].data),
                                  np.array(truth["nozzle"], dtype=np.float32))
    np.testing.assert_array_equal(np.concatenate(r.belt.data), np.array(truth["belt"], dtype=np.float32))
    tip = r.trails["tip"]
    n = len(truth["steps"])
    assert [len(p) for p in tip.data] == list(range(1, n + 1))  # the path so far, one point more per frame
    np.testing.assert_array_equal(tip.data[-1], np.c_[0.1 * np.arange(n), np.zeros(n), 0.01 * np.arange(n)]
                                  .astype(np.float32))
    (s, ti, img), = r.images["linescan"]
    assert (s, ti) == (99, 1.5)
    np.testing.assert_array_equal(img, truth["image"])
    assert r.strips["whip"].data[0].shape == (9, 2)
    f = r.families["orbits"]
    np.testing.assert_array_equal(f["index"], [0, 1, 2, 3])
    np.testing.assert_array_equal(f["value"], [0.125, 0.625, 1.125, 1.625])
    assert f["value_name"] == "tension"
    for k in range(4):
        np.testing.assert_array_equal(f["positions"][k], truth["fam"][k].astype(np.float32))
    assert r.docs["notes"] == "hello"


def test_float64_option_recovers_positions_exactly(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "r64.rrd"
    _, truth = _record(path, rng, options=RecordOptions(float64=True, directors=False, block=5), n_frames=6)
    r = read_recording(path)
    rod = r.rods["rod"]
    assert rod.d1 is None
    for i, (x, _, _) in enumerate(truth["frames"]):
        np.testing.assert_array_equal(rod.positions.extra["positions_f64"][i], x)


def test_what_is_recorded_is_configurable(tmp_path):
    rng = np.random.default_rng(3)
    path = tmp_path / "few.rrd"
    _record(path, rng, options=RecordOptions(trace=False, series=False, points=False, images=False), n_frames=4)
    r = read_recording(path)
    assert r.trace is None and not r.series.get("energy/bend") and not r.points and not r.images
    assert "rod" in r.rods and r.rods["rod"].d1 is not None


def test_stride_and_null_recorder():
    rec_opts = RecordOptions(stride=4)
    assert rec_opts.stride == 4
    n = NullRecorder()
    assert not any(n.wants(s) for s in range(10))


def test_null_recorder_keeps_step_with_the_rerun_sink():
    """Every public sink method of RerunRecorder exists on NullRecorder with the same parameters."""
    for name, fn in inspect.getmembers(RerunRecorder, inspect.isfunction):
        if name.startswith("_") or name in ("flush",):
            continue
        assert hasattr(NullRecorder, name), name
        assert (list(inspect.signature(fn).parameters) ==
                list(inspect.signature(getattr(NullRecorder, name)).parameters)), name


def test_wants_follows_stride(tmp_path):
    rec = RerunRecorder(tmp_path / "w.rrd", options=RecordOptions(stride=5))
    assert [s for s in range(16) if rec.wants(s)] == [0, 5, 10, 15]
    rec.close()
    rec = make_recorder(tmp_path / "w2.rrd", scene=None, backend="x", stride=3)  # the original signature
    assert [s for s in range(7) if rec.wants(s)] == [0, 3, 6]
    rec.close()


def test_export_writes_every_group(tmp_path):
    from coilbench.replay import export_recording
    rng = np.random.default_rng(4)
    path = tmp_path / "all.rrd"
    _, truth = _record(path, rng, n_frames=7)
    res = export_recording(read_recording(path), tmp_path / "exp")
    labels = set(res["files"])
    assert {"rod:rod", "points:nozzle", "trail:tip", "strip:whip", "trace", "series", "family:orbits",
            "image:linescan", "scene", "meta", "analysis"} <= labels
    rod = np.load(res["files"]["rod:rod"])
    x = [f[0] for f in truth["frames"]]
    np.testing.assert_array_equal(rod["positions_flat"], np.concatenate(x).astype(np.float32))
    np.testing.assert_array_equal(np.diff(rod["positions_offsets"]), [len(a) for a in x])
    assert "positions" not in rod.files  # frames differ in length: only the ragged form
    fam = np.load(res["files"]["family:orbits"])
    np.testing.assert_array_equal(fam["tension"], [0.125, 0.625, 1.125, 1.625])
    img = np.load(res["files"]["image:linescan"])
    np.testing.assert_array_equal(img["image_0"], truth["image"])
    tip = np.load(res["files"]["trail:tip"])
    assert tip["xyz_offsets"][-1] == sum(range(1, 8))


def test_directors_on_some_frames_only(tmp_path):
    path = tmp_path / "some.rrd"
    rec = RerunRecorder(path, options=RecordOptions(director_every=2, director_length=0.01))
    x = np.c_[np.linspace(0, 1, 6), np.zeros(6), np.zeros(6)]
    frame = np.tile(np.eye(3)[[1, 2, 0]], (5, 1, 1))  # rows d1 = y, d2 = z, tangent = x
    for step in range(4):
        rec.rod(step, 0.1 * step, x, frame if step % 2 else None)
    rec.close()
    rod = read_recording(path).rods["rod"]
    np.testing.assert_array_equal(rod.positions.steps, [0, 1, 2, 3])
    np.testing.assert_array_equal(rod.director_steps, [1, 3])
    np.testing.assert_array_equal(rod.director_edges[0], [0, 2, 4])
    np.testing.assert_allclose(rod.d1[1], np.tile([0.0, 1.0, 0.0], (3, 1)), rtol=0, atol=2.0 ** -23)
    np.testing.assert_allclose(rod.d2[1], np.tile([0.0, 0.0, 1.0], (3, 1)), rtol=0, atol=2.0 ** -23)


def test_directors_on_nodes_and_layout_check(tmp_path):
    x = np.c_[np.linspace(0, 1, 6), np.zeros(6), np.zeros(6)]
    good = np.tile(np.eye(3)[[1, 2, 0]], (6, 1, 1))      # per node, rows d1, d2, tangent
    swapped = np.tile(np.eye(3), (6, 1, 1))              # rows tangent, d1, d2: the wrong layout
    path = tmp_path / "nodes.rrd"
    rec = RerunRecorder(path, options=RecordOptions(director_every=1, director_length=0.5))
    rec.rod(0, 0.0, x, good, name="a")
    with pytest.warns(UserWarning, match=r"directors of /world/b not recorded: row 2 of directors must be the "
                                         r"tangent .* row 0 is along the tangent"):
        rec.rod(0, 0.0, x, swapped, name="b")
    rec.rod(1, 0.1, x, swapped, name="b")  # dropped quietly after the first warning; positions still recorded
    rec.close()
    r = read_recording(path)
    a = r.rods["a"]
    assert a.director_at == "nodes"
    np.testing.assert_array_equal(a.director_edges[0], np.arange(6))
    np.testing.assert_array_equal(a.d1[0], np.tile([0.0, 1.0, 0.0], (6, 1)))
    b = r.rods["b"]
    assert b.d1 is None and list(b.positions.steps) == [0, 1]
    assert any("directors of /world/b not recorded" in n for n in r.meta["notes"])
