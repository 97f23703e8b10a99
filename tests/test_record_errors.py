"""Bad recordings and bad sink input give ConfigError with a clear message, never a traceback."""
from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from coilbench.cli import main  # noqa: E402
from coilbench.rerun_sink import RecordOptions, RerunRecorder  # noqa: E402
from coilbench.replay import check_recording, read_recording  # noqa: E402
from coilbench.schema import ConfigError  # noqa: E402


@pytest.fixture()
def good(tmp_path):
    path = tmp_path / "good.rrd"
    rec = RerunRecorder(path, backend="test", options=RecordOptions(block=4))
    for i in range(12):
        rec.rod(i, 0.1 * i, np.c_[np.arange(30.0), np.zeros(30), np.full(30, 0.01 * i)])
    rec.close()
    return path


def _other_recording(path, application_id):
    """A valid rerun recording written by another application (or by coilbench without its documents)."""
    s = rr.RecordingStream(application_id)
    s.save(str(path))
    s.log("/points", rr.Points3D([[0, 0, 0]]))
    s.flush()
    s.disconnect()
    return path


def test_foreign_application_is_refused(tmp_path):
    path = _other_recording(tmp_path / "other.rrd", "someone_else")
    with pytest.raises(ConfigError, match=r"not a coilbench recording \(application id 'someone_else'"):
        read_recording(path)
    with pytest.raises(ConfigError, match="not a coilbench recording"):
        check_recording(path)


def test_coilbench_app_without_metadata_is_refused(tmp_path):
    path = _other_recording(tmp_path / "nometa.rrd", "coilbench")
    with pytest.raises(ConfigError, match="no /coilbench/meta document"):
        read_recording(path)


@pytest.mark.parametrize("cut", [0.3, 0.6, 0.9])
def test_truncated_file(good, tmp_path, cut):
    data = good.read_bytes()
    bad = tmp_path / "cut.rrd"
    bad.write_bytes(data[: int(cut * len(data))])
    with pytest.raises(ConfigError, match=r"cut\.rrd'.*(truncated|incomplete|damaged)"):
        read_recording(bad)


@pytest.mark.parametrize("content", [b"", b"hello world\n", bytes(range(256)) * 4])
def test_not_an_rrd(tmp_path, content):
    bad = tmp_path / "junk.rrd"
    bad.write_bytes(content)
    with pytest.raises(ConfigError, match=r"junk\.rrd': cannot be read as a \.rrd file"):
        read_recording(bad)


def test_corrupted_header(good, tmp_path):
    data = bytearray(good.read_bytes())
    data[0:4] = b"XXXX"
    bad = tmp_path / "flip.rrd"
    bad.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match=r"flip\.rrd': cannot be read as a \.rrd file .*Not an RRD file"):
        read_recording(bad)


def test_corrupted_bytes_never_escape_as_other_exceptions(good, tmp_path):
    """A .rrd carries no checksum of its payloads, so damage inside array data can go unnoticed;
    the promise is only that damage never surfaces as anything but ConfigError."""
    data = good.read_bytes()
    rng = np.random.default_rng(0)
    raised = 0
    for k in range(12):
        d = bytearray(data)
        at = int(rng.integers(0, len(d) - 32))
        d[at:at + 32] = rng.integers(0, 256, 32, dtype=np.uint8).tobytes()
        bad = tmp_path / f"dmg{k}.rrd"
        bad.write_bytes(bytes(d))
        try:
            read_recording(bad)
        except ConfigError:
            raised += 1
    assert raised >= 1


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"recording '.*nope\.rrd' does not exist"):
        read_recording(tmp_path / "nope.rrd")


def test_unclosed_recording_needs_partial(tmp_path):
    """A run killed before close(): the data is in the file but the end marker is not."""
    path = tmp_path / "killed.rrd"
    rec = RerunRecorder(path, options=RecordOptions(block=2))
    for i in range(6):
        rec.rod(i, 0.1 * i, np.c_[np.arange(5.0), np.zeros(5), np.zeros(5)])
    rec._rec.flush()          # what reached the disk before the process died
    rec._rec.disconnect()
    with pytest.raises(ConfigError, match=r"incomplete .*use allow_incomplete=True to read what is there"):
        read_recording(path)
    r = read_recording(path, allow_incomplete=True)
    assert not r.complete
    assert list(r.rods["rod"].positions.steps) == [0, 1, 2, 3, 4, 5]


def test_cli_reports_bad_file_with_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "junk.rrd"
    bad.write_bytes(b"nope")
    assert main(["replay", str(bad), "--export", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "coilbench: error: recording" in err and "Traceback" not in err
    assert main(["replay", str(bad), "--web", "--timeout", "1"]) == 2  # checked before any server starts
    assert "cannot be read as a .rrd file" in capsys.readouterr().err


def test_cli_option_errors(good, tmp_path, capsys):
    assert main(["replay", str(good), "--web", "--web-port", "70000"]) == 2
    assert "--web-port: must be an integer in [1, 65535] [-], got 70000" in capsys.readouterr().err
    assert main(["replay", str(good), "--web", "--web-port", "9100", "--grpc-port", "9100"]) == 2
    assert "--grpc-port: must differ from --web-port, got 9100 for both" in capsys.readouterr().err
    assert main(["replay", str(good), "--timeout", "-1"]) == 2
    assert "--timeout: must be a number in (0, inf) [s], got -1.0" in capsys.readouterr().err


@pytest.mark.parametrize("kw, msg", [
    ({"stride": 0}, r"record\.stride: must be an integer in \[1, inf\) \[-\], got 0"),
    ({"director_every": 1.5}, r"record\.director_every: must be an integer in \[1, inf\) \[-\], got 1\.5"),
    ({"director_length": -1.0}, r"record\.director_length: must be a finite number in \(0, inf\) \[m\] or None, "
                                r"got -1\.0"),
])
def test_record_options_validated(kw, msg):
    with pytest.raises(ConfigError, match=msg):
        RecordOptions(**kw)


def test_record_options_spec():
    o = RecordOptions.from_spec("stride=5, directors=false,director_length=0.01")
    assert (o.stride, o.directors, o.director_length) == (5, False, 0.01)
    with pytest.raises(ConfigError, match="--record-options: unknown key 'strid'"):
        RecordOptions.from_spec("strid=5")


def test_sink_input_errors(tmp_path):
    rec = RerunRecorder(tmp_path / "x.rrd")
    with pytest.raises(ConfigError,
                       match=r"rod 'rod' positions: must have shape \(n_nodes, 3\) \[m\], got shape \(4, 2\)"):
        rec.rod(0, 0.0, np.zeros((4, 2)))
    # bad directors cost only the arrows (the run keeps its results), with a warning naming the problem
    with pytest.warns(UserWarning, match=r"directors of /world/rod not recorded: directors must have shape "
                                         r"\(n_edges, 3, 3\) = \(3, 3, 3\) or \(n_nodes, 3, 3\) = \(4, 3, 3\), "
                                         r"got shape \(5, 3, 3\)"):
        rec.rod(0, 0.0, np.zeros((4, 3)), np.zeros((5, 3, 3)))
    with pytest.raises(ConfigError, match=r"rod 'rod' twist: must have shape \(n_edges,\) = \(3,\) \[rad\]"):
        rec.rod(0, 0.0, np.zeros((4, 3)), twist=np.zeros(4))
    with pytest.raises(ConfigError, match=r"step: must be an integer in \[0, inf\) \[-\], got -1"):
        rec.rod(-1, 0.0, np.zeros((4, 3)))
    with pytest.raises(ConfigError, match=r"t: must be a finite number \[s\], got nan"):
        rec.points(0, float("nan"), "tip", [0, 0, 0])
    with pytest.raises(ConfigError, match=r"points name: must be a name of letters"):
        rec.points(0, 0.0, "bad name!", [0, 0, 0])
    with pytest.raises(ConfigError, match=r"image 'scan': must be a uint8 array"):
        rec.image(0, 0.0, "scan", np.zeros((3, 3), dtype=float))
    rec.points(0, 0.0, "tip", [0, 0, 0])
    with pytest.raises(ConfigError, match=r"recorder: /world/tip is already recorded as points data"):
        rec.strip(0, 0.0, "tip", np.zeros((3, 2)))
    with pytest.raises(ConfigError, match=r"--record: must be a writable \.rrd file \[path\], got '.*x\.txt'"):
        RerunRecorder(tmp_path / "x.txt")
    rec.close()
