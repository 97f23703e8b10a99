"""`coilbench classify` on what a user hands it: CSV checks (header, columns, rows), images (their scale),
folders (L_gb from summary.json or a trace's metrics.json), and a closed stdout."""
from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from coilbench.cli import main
from coilbench.linescan.raster import BeltView, trace_frames, write_video
from coilbench.patterns.synthetic import sine_trace, trochoid_trace

LGB = 0.033


def _csv(path, text):
    path.write_text(text)
    return str(path)


@pytest.fixture()
def good_csv(tmp_path):
    f = tmp_path / "t.csv"
    np.savetxt(f, trochoid_trace(drift=0.5, radius=1.5, loops=10, lgb=LGB), delimiter=",", header="x_m,y_m",
               comments="")
    return f


@pytest.mark.parametrize("text,why", [
    ("a,b\n0,0\n1,0.1\n2,0\n3,0.1\n", "(header line 'a,b')"),
    ("0,0\n1,0.1\n2,0\n", "(header line '0,0')"),
    ("x_m,y_m,z_m\n0,0,0\n1,0.1,0\n", "(header line 'x_m,y_m,z_m')"),
    ("x_m,y_m\n0,0,0\n1,0.1,0\n", "(line 2 has 3 columns)"),
    ("x_m,y_m\n0,0\n1,abc\n", "(line 3 is not two numbers: '1,abc')"),
    ("", "(an empty file)"),
    ("x_m,y_m\n", "(no data rows)"),
    ("x_m,y_m\n\n\n", "(no data rows)"),
])
def test_classify_csv_is_checked(tmp_path, capsys, text, why):
    path = _csv(tmp_path / "t.csv", text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no numpy UserWarning leaks out
        assert main(["classify", path, "--lgb", str(LGB)]) == 2
    err = capsys.readouterr().err
    assert f"path: must be a CSV with the header line x_m,y_m and two columns [m], got {path!r} {why}" in err
    assert len(err.strip().splitlines()) == 1


def test_classify_a_good_csv(good_csv, capsys):
    assert main(["classify", str(good_csv), "--lgb", str(LGB), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["label"] == "translated coiling"


@pytest.mark.parametrize("lgb", ["0", "-1", "nan", "inf"])
def test_classify_lgb_is_checked(good_csv, capsys, lgb):
    assert main(["classify", str(good_csv), "--lgb", lgb]) == 2
    assert f"lgb: must be a finite number in (0, inf) [m], got {float(lgb)!r}" in capsys.readouterr().err


@pytest.fixture(scope="module")
def trace_folders(tmp_path_factory):
    """A line-scan of a meander traced with and without --lgb."""
    d = tmp_path_factory.mktemp("tr")
    view = BeltView(px_per_m=1000.0, noise=3.0, texture=5.0, seed=1)
    write_video(trace_frames(sine_trace(amplitude=0.8, wavelength=8.0, periods=4, lgb=LGB), view=view,
                             belt_speed=0.03, fps=10.0), d / "scan.avi", fps=10.0, codec="MJPG")
    base = ["trace", str(d / "scan.avi"), "--column", "100", "--px-per-m", "1000", "--belt-speed", "0.03",
            "--fps", "10"]
    assert main([*base, "--lgb", str(LGB), "--out", str(d / "with")]) == 0
    assert main([*base, "--out", str(d / "without")]) == 0
    return d


def test_classify_image_needs_a_scale(trace_folders, capsys):
    png = trace_folders / "with" / "spacetime.png"
    capsys.readouterr()
    assert main(["classify", str(png), "--lgb", str(LGB)]) == 2
    assert "px_per_m: an image needs its scale --px-per-m, a finite number in (0, inf) [px/m], got None" \
        in capsys.readouterr().err
    for bad in ("0", "-4", "nan"):
        assert main(["classify", str(png), "--lgb", str(LGB), "--px-per-m", bad]) == 2
        assert f"px_per_m: must be a finite number in (0, inf) [px/m], got {float(bad)!r}" in capsys.readouterr().err
    assert main(["classify", str(png), "--lgb", str(LGB), "--px-per-m", "1000", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    assert c["label"] == "meandering"
    assert c["features"]["amplitude_bar"] == pytest.approx(0.8, rel=0.03)


def test_classify_px_per_m_is_for_images_only(good_csv, capsys):
    assert main(["classify", str(good_csv), "--lgb", str(LGB), "--px-per-m", "1000"]) == 2
    assert "px_per_m: only for an image" in capsys.readouterr().err


def test_classify_trace_folder_reads_lgb_from_metrics_json(trace_folders, capsys):
    capsys.readouterr()
    assert main(["classify", str(trace_folders / "with"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["label"] == "meandering"
    assert main(["classify", str(trace_folders / "without")]) == 2
    assert "lgb: must be given with --lgb [m] (" in capsys.readouterr().err
    assert main(["classify", str(trace_folders / "without"), "--lgb", str(LGB), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["label"] == "meandering"


def _closed_stdout(argv):
    """Run ``python -m coilbench argv`` with its stdout a pipe whose reader has gone (as ``| head -1``
    once head has exited)."""
    p = subprocess.Popen([sys.executable, "-m", "coilbench", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    return p.wait(), err


def test_classify_and_trace_to_a_closed_pipe(good_csv, trace_folders, tmp_path):
    # no traceback; the exit status of a process ended by SIGPIPE (128 + 13), as the CLI does for every command
    rc, err = _closed_stdout(["classify", str(good_csv), "--lgb", str(LGB)])
    assert (rc, err) == (141, "")
    rc, err = _closed_stdout(["trace", str(trace_folders / "scan.avi"), "--column", "100", "--px-per-m", "1000",
                              "--belt-speed", "0.03", "--fps", "10", "--lgb", str(LGB), "--out", str(tmp_path / "o")])
    assert (rc, err) == (141, "")
    assert (tmp_path / "o" / "metrics.json").is_file()


@pytest.mark.skipif(sys.platform == "win32" or __import__("os").geteuid() == 0,
                    reason="permissions do not apply to root")
def test_trace_read_only_out(trace_folders, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["trace", str(trace_folders / "scan.avi"), "--column", "100", "--px-per-m", "1000",
                     "--belt-speed", "0.03", "--fps", "10", "--out", str(ro / "o")]) == 2
        assert "--out: must be a writable folder [path]" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)
