"""``coilbench replay``: --export writes the arrays and re-runs the trace analysis; --web serves a viewer."""
from __future__ import annotations

import socket
import threading
import time
import urllib.request

import numpy as np
import pytest

pytest.importorskip("rerun")

from coilbench.cli import main  # noqa: E402
from coilbench.rerun_sink import RecordOptions, RerunRecorder  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402


def _meander(lgb: float, n: int = 1200) -> np.ndarray:
    """A sine trace, amplitude 2 L_gb, wavelength 12 L_gb, 8 periods (a 'meandering' pattern)."""
    x = np.linspace(0.0, 8 * 12 * lgb, n)
    return np.c_[x, 2 * lgb * np.sin(2 * np.pi * x / (12 * lgb))]


@pytest.fixture()
def recording(tmp_path):
    scene = load_scene("belt-meander")
    lgb = scene.derived()["Lgb_m"]
    tr = _meander(lgb)
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(path, scene=scene, backend="test", options=RecordOptions(block=16))
    n_frames = 40
    for i in range(n_frames):
        k = max(2, (i + 1) * len(tr) // n_frames)
        step, t = 10 * i, 0.1 * i
        x = np.c_[np.zeros(20), np.zeros(20), np.linspace(0.5, 0.0, 20)]
        rec.rod(step, t, x, twist=np.full(19, 0.01 * i))
        rec.trace(step, t, tr[:k])
        rec.scalars(step, t, "energy", {"bend": 1e-6 * i, "gravity": -1e-5 * i})
        rec.points(step, t, "nozzle", [0.0, 0.0, 0.5])
    rec.close()
    return path, tr, lgb


def test_export_writes_arrays_and_reruns_analysis(recording, tmp_path, capsys):
    path, tr, lgb = recording
    out = tmp_path / "exp"
    assert main(["replay", str(path), "--export", str(out)]) == 0
    text = capsys.readouterr().out
    assert "exported" in text
    rod = np.load(out / "rod_rod.npz")
    assert rod["positions"].shape == (40, 20, 3)
    np.testing.assert_array_equal(rod["steps"], 10 * np.arange(40))
    np.testing.assert_array_equal(rod["twist"][:, 0], 0.01 * np.arange(40))
    trace = np.load(out / "trace.npz")
    np.testing.assert_array_equal(trace["trace"], tr.astype(np.float32))
    off = trace["frames_offsets"]
    assert off[-1] == len(trace["frames_flat"]) and len(off) == 41
    series = np.load(out / "series.npz")
    np.testing.assert_array_equal(series["energy.bend"], 1e-6 * np.arange(40))
    assert (out / "scene.toml").read_text() == load_scene("belt-meander").to_toml()
    import json
    analysis = json.loads((out / "analysis.json").read_text())
    from coilbench.patterns.classify import classify_trace
    from coilbench.patterns.metrics import trace_metrics
    direct = trace_metrics(tr.astype(np.float32).astype(float), lgb)
    for k, v in direct.items():
        if isinstance(v, float) and k in analysis["metrics"]:
            assert analysis["metrics"][k] == pytest.approx(v, rel=1e-12), k
    # the float32 rounding of the trace must not move the metrics noticeably either
    exact = trace_metrics(tr, lgb)
    assert analysis["metrics"]["amplitude_bar"] == pytest.approx(exact["amplitude_bar"], rel=1e-5)
    want = classify_trace(tr, lgb).label
    assert analysis["classification"]["label"] == want
    assert f"classification of the recovered trace: {want}" in text


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_web_serves_headless_and_prints_url(recording, capsys):
    path, _, _ = recording
    web, grpc = _free_port(), _free_port()
    status = {}

    def poll():
        deadline = time.time() + 8
        while time.time() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=0.5) as r:
                    status["code"] = r.status
                    return
            except OSError:
                time.sleep(0.2)

    th = threading.Thread(target=poll)
    th.start()
    rc = main(["replay", str(path), "--web", "--web-port", str(web), "--grpc-port", str(grpc), "--timeout", "4"])
    th.join()
    assert rc == 0
    out = capsys.readouterr().out
    assert (f"web viewer: http://127.0.0.1:{web}?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
            "&analytics=off") in out
    assert status.get("code") == 200


def _fake_belt_backend():
    """A stand-in backend with the backend contract: a rod falling onto a belt, recorded through the sink."""
    import types

    from coilbench.record import NullRecorder
    from coilbench.result import RunResult, Status

    mod = types.ModuleType("cb_test_fake_backend")
    mod.SCENE_KINDS = ("belt",)
    mod.available = lambda: None

    def run(scene, out_dir, *, recorder=None, progress=None):
        rec = recorder or NullRecorder()
        dt, n_steps, n = 0.01, 110, 30
        trace = np.zeros((0, 2))
        for step in range(n_steps + 1):  # states 0 .. n_steps
            t = step * dt
            trace = np.c_[np.linspace(0, 0.02 * t, step + 2), 0.01 * np.sin(np.linspace(0, 3 * t, step + 2))]
            if rec.wants(step):
                x = np.c_[0.01 * np.sin(np.linspace(0, 1, n) + t), np.zeros(n), np.linspace(0.5, 0, n)]
                rec.rod(step, t, x, twist=np.full(n - 1, t))
                rec.scalars(step, t, "energy", {"gravity": -t, "kinetic": t * t})
                rec.trace(step, t, trace)
                rec.points(step, t, "nozzle", [0, 0, 0.5])
                rec.belt(step, t, [0.02 * t, 0, 0])
        return RunResult(status=Status.OK, message="done", sim_time_s=n_steps * dt, steps=n_steps,
                         positions=x, twist=np.full(n - 1, t), trace=trace)

    mod.run = run
    return mod


def test_run_record_end_to_end(tmp_path, monkeypatch, capsys):
    import sys

    from coilbench import backends
    monkeypatch.setitem(sys.modules, "cb_test_fake_backend", _fake_belt_backend())
    monkeypatch.setitem(backends.BACKENDS, "fake", ("cb_test_fake_backend", ("belt",), "test stand-in"))
    out = tmp_path / "run"
    rc = main(["run", "belt-meander", "--backend", "fake", "--out", str(out), "--quiet", "--record",
               "--record-options", "stride=20"])
    assert rc == 0
    assert "recording:" in capsys.readouterr().out
    exp = tmp_path / "exp"
    assert main(["replay", str(out / "recording.rrd"), "--export", str(exp)]) == 0
    rod = np.load(exp / "rod_rod.npz")
    final = np.loadtxt(out / "trace.csv", delimiter=",", skiprows=1)
    got = np.load(exp / "trace.npz")["trace"]
    # trace.csv is written with 10 significant digits, the recording holds float32
    np.testing.assert_allclose(got, final, rtol=2.0 ** -23, atol=1e-12)
    # finish(): the stand-in records steps 0, 20, ..., 100 (stride 20); the final state, step 110, is
    # added by finish() so that the recording ends on the run's final state; the run's status is stored
    import json
    res = json.loads((exp / "run_result.json").read_text())
    assert res["status"] == "ok" and res["steps"] == 110 and res["message"] == "done"
    np.testing.assert_array_equal(rod["steps"], [0, 20, 40, 60, 80, 100, 110])
    np.testing.assert_allclose(rod["t"][-1], 1.1, rtol=0, atol=1e-9)
    final_x = np.load(out / "final_state.npz")["positions"]
    np.testing.assert_allclose(rod["positions"][-1], final_x, rtol=2.0 ** -23, atol=1e-12)


def test_record_options_need_record(capsys):
    assert main(["run", "belt-meander", "--record-options", "stride=2"]) == 2
    assert "--record-options: only used with --record" in capsys.readouterr().err


def test_display_detection_and_fallback_command(monkeypatch, tmp_path):
    import sys

    from coilbench.commands import replay as cmd
    if sys.platform.startswith("linux"):
        monkeypatch.delenv("DISPLAY", raising=False)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        assert not cmd.display_available()
        monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
        assert cmd.display_available()
    argv = cmd.web_command(tmp_path / "a.rrd", web_port=1234, grpc_port=5678)
    assert argv[1:] == ["--serve-web", "--web-viewer-port", "1234", "--port", "5678", "--bind", "127.0.0.1",
                        str(tmp_path / "a.rrd")]
    argv = cmd.web_command(tmp_path / "a.rrd", web_port=1234, grpc_port=5678, bind="0.0.0.0")
    assert argv[argv.index("--bind") + 1] == "0.0.0.0"
    assert cmd.rerun_binary().is_file()
