"""``coilbench replay`` at its edges: cut files, folders, output paths, the web server's ports and signals."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rerun")

from coilbench.cli import main  # noqa: E402
from coilbench.paths import check_record_path  # noqa: E402
from coilbench.replay import IncompleteRecordingError, read_recording  # noqa: E402
from coilbench.rerun_sink import RecordOptions, RerunRecorder  # noqa: E402
from coilbench.schema import ConfigError  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
N_FRAMES = 60


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory):
    """60 frames of a 40-node rod, its trace and energies, sent in blocks of 6 rows (many messages); no viewer
    layout, so that a cut at a fraction of the bytes is a cut at about that fraction of the data."""
    path = tmp_path_factory.mktemp("rec") / "long.rrd"
    rec = RerunRecorder(path, backend="test", options=RecordOptions(block=6, blueprint=False))
    rng = np.random.default_rng(3)
    for i in range(N_FRAMES):
        x = np.c_[np.linspace(0, 0.3, 40), rng.normal(0, 1e-3, 40), np.linspace(0.2, 0.0, 40)]
        rec.rod(i, 0.01 * i, x, twist=np.full(39, 0.001 * i))
        rec.trace(i, 0.01 * i, np.c_[np.linspace(0, 0.001 * (i + 2), i + 2), np.zeros(i + 2)])
        rec.scalars(i, 0.01 * i, "energy", {"bend": 1e-6 * i})
    rec.close()
    return path, read_recording(path)


@pytest.mark.parametrize("percent", [10, 25, 50, 75, 90, 99])
def test_partial_reads_byte_truncated_files(long_recording, tmp_path, percent):
    path, full = long_recording
    data = path.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) * percent // 100])
    with pytest.raises(IncompleteRecordingError, match=r"cut\.rrd': truncated at byte \d+, inside .*; "
                                                       r"use allow_incomplete=True to read what is there"):
        read_recording(cut)
    rec = read_recording(cut, allow_incomplete=True)
    assert rec.note.startswith("truncated at byte")
    # what is read is what the whole file holds for those frames, bit for bit
    for name, rod in rec.rods.items():
        whole = full.rods[name].positions
        k = len(rod.positions.steps)
        np.testing.assert_array_equal(rod.positions.steps, whole.steps[:k])
        for a, b in zip(rod.positions.data, whole.data[:k]):
            np.testing.assert_array_equal(a, b)
    if percent >= 50:  # by then the file holds rod frames (blocks of 6 rows)
        assert len(rec.rods["rod"].positions.steps) >= 6


def test_api_and_cli_each_name_their_own_option(long_recording, tmp_path, capsys):
    path, _ = long_recording
    data = path.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ConfigError) as info:
        read_recording(cut)
    assert "allow_incomplete=True" in str(info.value) and "--partial" not in str(info.value)
    out = tmp_path / "exp"
    assert main(["replay", str(cut), "--export", str(out)]) == 2
    err = capsys.readouterr().err
    assert "use --partial to read what is there" in err and "allow_incomplete" not in err
    assert len(err.strip().splitlines()) == 1
    assert main(["replay", str(cut), "--export", str(out), "--partial"]) == 0
    text = capsys.readouterr().out
    assert "note: the recording was truncated at byte" in text
    rod = np.load(out / "rod_rod.npz")
    assert 6 <= len(rod["steps"]) < N_FRAMES
    assert json.loads((out / "meta.json").read_text())["truncated"].startswith("truncated at byte")


def test_replay_of_a_folder(long_recording, tmp_path, capsys):
    path, _ = long_recording
    run = tmp_path / "run"
    run.mkdir()
    (run / "recording.rrd").write_bytes(path.read_bytes())
    assert main(["replay", str(run), "--export", str(tmp_path / "exp")]) == 0
    assert f"exported {run / 'recording.rrd'}" in capsys.readouterr().out
    assert read_recording(run).rods["rod"].positions.steps.tolist() == list(range(N_FRAMES))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["replay", str(empty), "--export", str(tmp_path / "exp2")]) == 2
    err = capsys.readouterr().err
    assert f"recording '{empty}' is a folder, not a .rrd file; it holds no .rrd file" in err
    other = tmp_path / "other"
    other.mkdir()
    (other / "b.rrd").write_bytes(path.read_bytes())
    (other / "a.rrd").write_bytes(path.read_bytes())
    assert main(["replay", str(other), "--web", "--timeout", "1"]) == 2
    assert "is a folder, not a .rrd file; it holds a.rrd, b.rrd: name one of them" in capsys.readouterr().err


def test_export_path_is_checked_before_reading(long_recording, tmp_path, capsys, monkeypatch):
    path, _ = long_recording
    import coilbench.replay as replay_mod

    def must_not_run(*a, **kw):
        raise AssertionError("the recording was read before the output path was checked")

    monkeypatch.setattr(replay_mod, "read_recording", must_not_run)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert main(["replay", str(path), "--export", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert f"--export: must be a writable folder [path], got '{a_file}' (an existing file)" in err
    assert main(["replay", str(path), "--export", str(a_file / "sub")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    if os.geteuid() != 0:  # root writes into read-only folders
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            assert main(["replay", str(path), "--export", str(ro)]) == 2
            assert "(not writable)" in capsys.readouterr().err
        finally:
            ro.chmod(0o700)


def test_export_replaces_an_earlier_export_whole(long_recording, tmp_path):
    path, _ = long_recording
    out = tmp_path / "exp"
    out.mkdir()
    (out / "rod_old_rod.npz").write_bytes(b"stale")       # an earlier export of another recording
    (out / "family_orbits.npz").write_bytes(b"stale")
    (out / "notes.txt").write_text("mine")                 # not an export file: kept
    assert main(["replay", str(path), "--export", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "rod_old_rod.npz" not in names and "family_orbits.npz" not in names
    assert "notes.txt" in names and "rod_rod.npz" in names
    assert not [n for n in names if n.endswith(".tmp")]


def test_check_record_path(tmp_path):
    assert check_record_path(tmp_path / "new" / "r.rrd") == tmp_path / "new" / "r.rrd"
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(ConfigError, match=r"--record: must be a writable \.rrd file \[path\], got '.*dir\.rrd' "
                                          r"\(an existing folder\)"):
        check_record_path(tmp_path / "dir.rrd")
    (tmp_path / "f").write_text("x")
    with pytest.raises(ConfigError, match=r"--record: .*\('.*f' is a file, not a folder\)"):
        check_record_path(tmp_path / "f" / "r.rrd")
    with pytest.raises(ConfigError, match=r"--record: must be a writable \.rrd file \[path\], got '.*r\.txt'"):
        check_record_path(tmp_path / "r.txt")
    with pytest.raises(ConfigError, match=r"--record: .*dir\.rrd"):  # the sink checks the same way
        RerunRecorder(tmp_path / "dir.rrd")


# ------------------------------------------------------------------------------------ the web server

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _can_listen(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
            return True
        except OSError:
            return False


def _pids_serving(port: int) -> list[int]:
    """Processes whose command line names ``port`` after --web-viewer-port (Linux /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            argv = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"--serve-web" in argv and str(port).encode() in argv:
            out.append(int(d.name))
    return out


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp) with a socket listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            addr, p = f[1].split(":")
            if int(p, 16) == port and f[3] == "0A":  # 0A: LISTEN
                found.add(addr)
    return found


def _start_web(rrd: Path, web: int, grpc: int, env=None, extra=()) -> subprocess.Popen:
    # SIGINT's default disposition in the child: a test run started in the background by a non-interactive shell
    # inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler
    return subprocess.Popen([sys.executable, "-m", "coilbench", "replay", str(rrd), "--web", "--web-port", str(web),
                             "--grpc-port", str(grpc), *extra], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_url(proc: subprocess.Popen, timeout: float = 40.0) -> str:
    deadline = time.time() + timeout
    while time.time() < deadline:
        line = proc.stdout.readline()
        if line.startswith("web viewer: "):
            return line.split(": ", 1)[1].strip()
        if not line and proc.poll() is not None:
            break
    raise AssertionError(f"no URL printed; stderr: {proc.stderr.read() if proc.poll() is not None else ''}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_web_server_stops_with_coilbench(long_recording, sig):
    path, _ = long_recording
    web, grpc = _free_port(), _free_port()
    proc = _start_web(path, web, grpc)
    try:
        _wait_for_url(proc)
        assert _pids_serving(web), "the rerun child is not running"
        assert _listening_addresses(web) == {"0100007F"}  # 127.0.0.1 only, not 0.0.0.0
        proc.send_signal(sig)
        assert proc.wait(timeout=15) == 0
        deadline = time.time() + 10
        while _pids_serving(web) and time.time() < deadline:
            time.sleep(0.2)
        left = _pids_serving(web)
        assert not left, f"the rerun child {left} outlived 'coilbench replay --web' ({sig.name})"
        assert _can_listen(web) and _can_listen(grpc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in _pids_serving(web):  # a child left behind by a failing run of this test
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("taken", ["web", "grpc"])
def test_web_ports_taken(long_recording, capsys, taken):
    path, _ = long_recording
    web, grpc = _free_port(), _free_port()
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", web if taken == "web" else grpc))
        holder.listen()
        rc = main(["replay", str(path), "--web", "--web-port", str(web), "--grpc-port", str(grpc), "--timeout", "5"])
    cap = capsys.readouterr()
    assert rc == 2
    option, port = ("--web-port", web) if taken == "web" else ("--grpc-port", grpc)
    assert cap.err == (f"coilbench: error: {option}: port {port} on 127.0.0.1 is already in use (another "
                       f"'coilbench replay --web' still running?); stop it or choose another {option}\n")
    assert "web viewer:" not in cap.out


def test_web_bind_is_checked(long_recording, capsys):
    path, _ = long_recording
    assert main(["replay", str(path), "--web", "--bind", "no.such.host.invalid", "--timeout", "1"]) == 2
    assert "--bind: must be an address of this machine" in capsys.readouterr().err


def test_first_start_is_quiet(long_recording, tmp_path):
    """A user's first replay: rerun's welcome/analytics banner and its coloured INFO lines stay hidden."""
    path, _ = long_recording
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "RUST_LOG")}
    env.update(HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_DATA_HOME=str(home / ".local/share"))
    web, grpc = _free_port(), _free_port()
    proc = _start_web(path, web, grpc, env=env, extra=("--timeout", "4"))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "web viewer: http://127.0.0.1:" in out
    assert "Welcome to Rerun" not in out + err
    assert "\x1b[" not in out + err and " INFO " not in err
    assert not (home / ".config" / "rerun" / "analytics.json").exists()
