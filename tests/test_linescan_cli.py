"""`coilbench trace` and `coilbench classify` (issue 7): outputs, and exit code 2 on bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.linescan.raster import BeltView, trace_frames, write_video
from coilbench.patterns.synthetic import sine_trace, trochoid_trace

LGB = 0.033


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "scan.avi"
    view = BeltView(px_per_m=1000.0, noise=3.0, texture=5.0, seed=1)
    tr = sine_trace(amplitude=0.8, wavelength=8.0, periods=4, lgb=LGB)
    write_video(trace_frames(tr, view=view, belt_speed=0.03, fps=10.0), path, fps=10.0, codec="MJPG")
    return path


def test_trace_then_classify(video, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["trace", str(video), "--column", "100", "--px-per-m", "1000", "--belt-speed", "0.03",
               "--fps", "10", "--lgb", str(LGB), "--out", str(out)])
    assert rc == 0
    for f in ("spacetime.png", "trace.csv", "metrics.json"):
        assert (out / f).is_file()
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["classification"]["label"] == "meandering"
    assert summary["metrics"]["amplitude_bar"] == pytest.approx(0.8, rel=0.02)
    capsys.readouterr()
    assert main(["classify", str(out / "trace.csv"), "--lgb", str(LGB)]) == 0
    assert capsys.readouterr().out.startswith("meandering")


def test_classify_a_trace_made_outside_coilbench(tmp_path, capsys):
    f = tmp_path / "t.csv"
    np.savetxt(f, trochoid_trace(drift=0.5, radius=1.5, loops=10, lgb=LGB), delimiter=",",
               header="x_m,y_m", comments="")
    assert main(["classify", str(f), "--lgb", str(LGB), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["label"] == "translated coiling"


@pytest.mark.parametrize("argv,msg", [
    (["--column", "400", "--px-per-m", "1000", "--belt-speed", "0.03", "--fps", "10"], "column: must be an integer in [0, 319]"),
    (["--column", "10", "--px-per-m", "1000", "--belt-speed", "0", "--fps", "10"], "belt_speed: must be a finite number in (0, inf) [m/s], got 0.0"),
    (["--column", "10", "--px-per-m", "-5", "--belt-speed", "0.03", "--fps", "10"], "px_per_m: must be a finite number in (0, inf) [px/m], got -5.0"),
])
def test_trace_bad_input_exit_2(video, tmp_path, capsys, argv, msg):
    assert main(["trace", str(video), *argv, "--out", str(tmp_path / "o")]) == 2
    assert msg in capsys.readouterr().err


def test_trace_unreadable_video_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.mp4"
    bad.write_text("no video here")
    assert main(["trace", str(bad), "--column", "0", "--px-per-m", "1000", "--belt-speed", "0.03", "--fps", "10",
                 "--out", str(tmp_path / "o")]) == 2
    assert "video: must be a video file OpenCV can decode" in capsys.readouterr().err


def test_classify_missing_file_exit_2(tmp_path, capsys):
    assert main(["classify", str(tmp_path / "nope.csv"), "--lgb", "0.03"]) == 2
    assert "path: must be a trace.csv, a run folder or an image" in capsys.readouterr().err
