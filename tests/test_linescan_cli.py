"""`coilbench trace` and `coilbench classify`: outputs, and exit code 2 on bad input."""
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


def _trace(video, out, *extra, calib=("--belt-speed", "0.03", "--fps", "10")):
    return main(["trace", str(video), "--column", "160", "--px-per-m", "1000", *calib, *extra, "--out", str(out)])


# the fixture's video: 354 frames 240 px high; at least 16 columns and at most 6.4e7 pixels
RANGE = f"[{16 / 354:.6g}, {6.4e7 / (240 * 354):.6g}] [px/frame]"


@pytest.mark.parametrize("calib,msg", [
    (["--belt-px-per-frame", "1e6"],
     f"belt_px_per_frame: must be in {RANGE} for this video (354 frames 240 px high: the isotropic "
     f"space-time image must be at least 16 columns wide and hold at most 6.4e+07 pixels, about 2 GB of working "
     f"memory), got 1000000.0"),
    (["--belt-px-per-frame", "1e-6"], f"belt_px_per_frame: must be in {RANGE} for this video"),
    (["--belt-speed", "1000", "--fps", "30"], f"belt_speed * px_per_m / fps: must be in {RANGE} for this video"),
])
def test_trace_refuses_what_would_not_fit_the_memory_budget(video, tmp_path, capsys, calib, msg):
    assert _trace(video, tmp_path / "o", calib=calib) == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_trace_refuses_a_huge_scale(video, tmp_path, capsys):
    assert main(["trace", str(video), "--column", "160", "--px-per-m", "1e9", "--belt-speed", "0.03", "--fps", "10",
                 "--out", str(tmp_path / "o")]) == 2
    assert f"belt_speed * px_per_m / fps: must be in {RANGE} for this video" in capsys.readouterr().err


@pytest.mark.parametrize("width", ["nan", "0", "-3", "1000"])
def test_trace_rod_width_is_checked(video, tmp_path, capsys, width):
    assert _trace(video, tmp_path / "o", "--rod-width-px", width) == 2
    assert (f"rod_width_px: must be a finite number in [0.5, 60] [px] (at most a quarter of the 240 px image "
            f"height), got {float(width)!r}") in capsys.readouterr().err


def test_trace_both_calibrations_must_agree(video, tmp_path, capsys):
    assert _trace(video, tmp_path / "o", calib=("--belt-speed", "0.03", "--fps", "10", "--belt-px-per-frame", "2")) == 2
    assert ("belt_px_per_frame: must agree within 0.1 % with --belt-speed * --px-per-m / --fps = 3 [px/frame] when "
            "both are given, got 2.0") in capsys.readouterr().err
    assert _trace(video, tmp_path / "o", calib=("--belt-speed", "0.03", "--belt-px-per-frame", "3")) == 2
    assert "belt_speed: needs both --belt-speed [m/s] and --fps [1/s]" in capsys.readouterr().err
    assert _trace(video, tmp_path / "o", "--lgb", str(LGB),
                  calib=("--belt-speed", "0.03", "--fps", "10", "--belt-px-per-frame", "3")) == 0


def _sine_video(path, *, noise, lam=0.26, amp=0.04, codec="MJPG", transform=None):
    """A sine of semi-amplitude ``amp`` and wavelength ``lam`` [m] over 7 wavelengths at 1000 px/m, belt
    0.03 m/s, 10 fps (3 px/frame), moving towards increasing column; ``transform`` maps each frame."""
    view = BeltView(px_per_m=1000.0, noise=noise, seed=3)
    X = np.linspace(0.0, 7 * lam, 2801)
    frames = trace_frames(np.column_stack([X, amp * np.sin(2 * np.pi * X / lam)]), view=view, belt_speed=0.03,
                          fps=10.0)
    write_video((transform(f) if transform else f for f in frames), path, fps=10.0, codec=codec)
    return path


@pytest.mark.parametrize("noise", [0.0, 3.0])
def test_trace_metrics_do_not_depend_on_a_defaulted_lgb(tmp_path, capsys, noise):
    # without --lgb the metrics are in metres with windows set by the image, not smoothed over 0.2 x 1 m
    # (which gave 0.0360 m for this 0.040 m sine); a sine fit of the semi-amplitude within 1 %
    v = _sine_video(tmp_path / "s.avi", noise=noise)
    assert _trace(v, tmp_path / "o") == 0
    out = capsys.readouterr().out
    assert "pattern: not classified" in out
    s = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert s["lgb_m"] is None and s["length_unit"] == "m" and s["classification"] is None
    assert s["metrics"]["amplitude_bar"] == pytest.approx(0.040, rel=0.01)
    assert s["metrics"]["wavelength_bar"] == pytest.approx(0.26, rel=0.01)
    # with --lgb: over L_gb, classified
    assert _trace(v, tmp_path / "o2", "--lgb", "0.02") == 0
    s = json.loads((tmp_path / "o2" / "metrics.json").read_text())
    assert s["metrics"]["amplitude_bar"] == pytest.approx(0.040 / 0.02, rel=0.01)
    assert s["classification"]["label"] == "meandering"


def test_trace_measures_the_belt_direction_and_checks_it(tmp_path, capsys):
    right = _sine_video(tmp_path / "r.avi", noise=3.0)
    left = _sine_video(tmp_path / "l.avi", noise=3.0, transform=lambda f: np.ascontiguousarray(f[:, ::-1]))
    down = _sine_video(tmp_path / "d.avi", noise=3.0, transform=lambda f: np.ascontiguousarray(np.rot90(f, -1)))
    assert _trace(right, tmp_path / "or", "--lgb", "0.02") == 0
    sr = json.loads((tmp_path / "or" / "metrics.json").read_text())
    assert sr["belt_direction"] == 1 and sr["belt_motion_px_per_frame"][0] == pytest.approx(3.0, rel=0.05)
    # the video mirrored left-right, belt moving towards column 0: the direction is measured, and the
    # trace is the mirror image of the sine (the same sine), so the same metrics
    assert main(["trace", str(left), "--column", "159", "--px-per-m", "1000", "--belt-speed", "0.03", "--fps", "10",
                 "--lgb", "0.02", "--out", str(tmp_path / "ol")]) == 0
    sl = json.loads((tmp_path / "ol" / "metrics.json").read_text())
    assert sl["belt_direction"] == -1
    assert sl["metrics"]["amplitude_bar"] == pytest.approx(sr["metrics"]["amplitude_bar"], rel=0.01)
    assert sl["metrics"]["loops_left"] == sr["metrics"]["loops_left"]
    capsys.readouterr()
    # the direction given against the video's
    assert _trace(right, tmp_path / "ox", "--belt-direction", "left") == 2
    assert "belt_direction: must be the way the belt moves in the video, right (measured +2.9" in capsys.readouterr().err
    # a belt moving along the scan column: an error, not a silent 'other'
    assert main(["trace", str(down), "--column", "120", "--px-per-m", "1000", "--belt-speed", "0.03", "--fps", "10",
                 "--lgb", "0.02", "--out", str(tmp_path / "od")]) == 2
    assert "video: the belt must move across the scan column (along the image rows), got a belt moving along it" \
        in capsys.readouterr().err
    assert not (tmp_path / "od").exists()


def test_spacetime_png_is_an_isotropic_top_view(tmp_path, capsys):
    v = _sine_video(tmp_path / "s.avi", noise=3.0)
    assert _trace(v, tmp_path / "o", "--lgb", "0.02") == 0
    s = json.loads((tmp_path / "o" / "metrics.json").read_text())
    capsys.readouterr()
    assert main(["classify", str(tmp_path / "o" / "spacetime.png"), "--px-per-m", "1000", "--lgb", "0.02",
                 "--steady-from", "0", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["label"] == "meandering"
    # the wavelength is right only if one image column is 1/px_per_m of belt (with one column per frame
    # it came out 3 times too short)
    assert s["metrics"]["wavelength_bar"] == pytest.approx(0.26 / 0.02, rel=0.01)
    assert c["features"]["wavelength_bar"] == pytest.approx(0.26 / 0.02, rel=0.01)


def test_trace_output_folder_checked_before_any_work(video, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert _trace(video, f) == 2
    assert f"--out: must be a writable folder [path], got {str(f)!r} (an existing file)" in capsys.readouterr().err
    assert _trace(video, f / "sub") == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_trace_writes_nothing_when_an_option_is_bad(video, tmp_path, capsys):
    out = tmp_path / "o"
    assert _trace(video, out, "--lgb", str(LGB)) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # another column (other files) with a bad --steady-from: refused before anything is written
    assert main(["trace", str(video), "--column", "100", "--px-per-m", "1000", "--belt-speed", "0.03", "--fps", "10",
                 "--lgb", str(LGB), "--steady-from", "1.5", "--out", str(out)]) == 2
    assert "steady_from: must be a finite number in [0, 1) [-], got 1.5" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_trace_and_classify_help_show_defaults_and_no_rst(capsys):
    for cmd in ("trace", "classify"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = capsys.readouterr().out
        assert "``" not in text
        assert "rod width in the image [px] (default: 3.0)" in " ".join(text.split())
        assert "(default: 0.0)" in text if cmd == "trace" else "(default: 0.3)" in text


def test_spacetime_png_of_a_belt_moving_left_keeps_the_loop_senses(tmp_path, capsys):
    # translated coiling with right (clockwise) loops, seen with the belt moving towards column 0 (the
    # video mirrored left-right, so the loops turn left): classify of spacetime.png gets trace.csv's senses
    tr = trochoid_trace(drift=0.6, radius=1.2, loops=4, sense=1, lgb=LGB)[::-1]
    view = BeltView(px_per_m=1000.0, noise=4.0, texture=8.0, seed=2)
    path = tmp_path / "left.avi"
    write_video((np.ascontiguousarray(f[:, ::-1]) for f in trace_frames(tr, view=view, belt_speed=0.02, fps=10.0)),
                path, fps=10.0, codec="MJPG")
    assert main(["trace", str(path), "--column", "159", "--px-per-m", "1000", "--belt-speed", "0.02", "--fps", "10",
                 "--lgb", str(LGB), "--out", str(tmp_path / "o")]) == 0
    s = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert s["belt_direction"] == -1
    assert (s["metrics"]["loops_left"], s["metrics"]["loops_right"]) == (4, 0)
    capsys.readouterr()
    assert main(["classify", str(tmp_path / "o" / "spacetime.png"), "--px-per-m", "1000", "--lgb", str(LGB),
                 "--steady-from", "0", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["label"] == "translated coiling"
    assert (c["features"]["loops_left"], c["features"]["loops_right"]) == (4, 0)


def test_trace_warns_when_the_calibration_disagrees_with_the_video(video, tmp_path, capsys):
    # the fixture's belt moves 3 px/frame; a calibration of 2 px/frame is said on stderr, the run goes on
    assert _trace(video, tmp_path / "o", "--belt-direction", "right", calib=("--belt-speed", "0.02", "--fps", "10")) == 0
    err = capsys.readouterr().err
    assert "coilbench: warning: the belt moves 2.9" in err and "px/frame in the video, the calibration says 2 px/frame" in err
    assert _trace(video, tmp_path / "o", "--belt-direction", "right") == 0
    assert capsys.readouterr().err == ""
