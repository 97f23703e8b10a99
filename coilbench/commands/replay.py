"""``coilbench replay FILE.rrd [--web] [--export DIR]``: play back or re-analyse a recording.

- no option: open the native rerun viewer if a display is available, else serve the web viewer;
- ``--web``: serve the web viewer headless on ``--web-port`` (gRPC on ``--grpc-port``), on this machine only
  unless ``--bind`` says otherwise, and print its URL once the server listens;
- ``--export DIR``: read the recording in Python (no viewer), write rod states over time, traces and
  series as .npz into DIR, and re-run the trace metrics and the classifier on the recovered trace.

FILE may also be a run's output folder holding ``recording.rrd``. The viewer runs as a child process that is
stopped with coilbench (Ctrl-C, SIGTERM, SIGHUP, ``--timeout``). rerun's first-start analytics banner and its
INFO log lines are kept quiet: the viewer runs with ``CI=1`` (rerun's own analytics opt-out) and
``RUST_LOG=warn`` (set ``RUST_LOG`` yourself to see rerun's log), and the web viewer's URL carries
``analytics=off``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from urllib.parse import quote

from ..schema import ConfigError

DEFAULT_BIND = "127.0.0.1"
READY_TIMEOUT_S = 20.0  # the rerun server must listen within this time [s]


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="play back a .rrd recording, or export it to .npz",
                              description=__doc__.split("\n")[0])
    p.add_argument("file", help="a .rrd file written by 'coilbench run ... --record', or the run's output "
                                "folder holding recording.rrd")
    p.add_argument("--web", action="store_true", help="serve the web viewer headless and print its URL")
    p.add_argument("--web-port", type=int, default=9090, help="HTTP port of the web viewer (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="gRPC port the web viewer reads from (default 9876)")
    p.add_argument("--bind", "--host", dest="bind", default=DEFAULT_BIND, metavar="ADDRESS",
                   help=f"address the web viewer listens on (default {DEFAULT_BIND}: this machine only; "
                        "0.0.0.0 for every network interface)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="stop the viewer/server after S seconds (default: run until closed or Ctrl-C)")
    p.add_argument("--export", metavar="DIR", help="write the recording's arrays as .npz into DIR (no viewer)")
    p.add_argument("--partial", action="store_true",
                   help="read a recording that is incomplete: its run was stopped before the recorder was "
                        "closed, or the file was cut short (its whole messages are read)")
    p.set_defaults(func=_cmd_replay)


def rerun_binary() -> Path:
    """The rerun viewer binary shipped in the rerun-sdk wheel (not the Python wrapper script)."""
    try:
        import rerun_cli
    except ImportError:
        raise ConfigError("replay needs rerun-sdk (pip install 'coilbench[record]')") from None
    base = Path(rerun_cli.__file__).parent
    cands = [base / "Rerun.app" / "Contents" / "MacOS" / "Rerun", base / "rerun", base / "rerun.exe"]
    for c in cands:
        if c.is_file():
            return c
    raise ConfigError(f"replay: the rerun viewer binary is missing from {base} (reinstall rerun-sdk)")


def display_available() -> bool:
    """True if a native window can be opened (always on macOS/Windows; on Linux, $DISPLAY or $WAYLAND_DISPLAY)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _url_host(bind: str) -> str:
    """The host a browser on this machine uses to reach a server bound to ``bind``."""
    if bind in ("0.0.0.0", "::", ""):
        return "127.0.0.1"
    return f"[{bind}]" if ":" in bind else bind


def web_url(web_port: int, grpc_port: int, bind: str = DEFAULT_BIND) -> str:
    """The viewer's URL; ``analytics=off`` keeps the web viewer's usage-data notice away, as ``CI=1`` does for
    the server (see :func:`viewer_env`)."""
    host = _url_host(bind)
    return (f"http://{host}:{web_port}?url=" + quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
            + "&analytics=off")


def web_command(path: Path, *, web_port: int, grpc_port: int, bind: str = DEFAULT_BIND) -> list[str]:
    return [str(rerun_binary()), "--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port),
            "--bind", bind, str(path)]


def viewer_env(base: dict | None = None) -> dict:
    """The environment of the rerun child: rerun's analytics opt-out (``CI``; it also hides the first-start
    banner) and warnings only (``RUST_LOG``), unless the caller's environment sets them."""
    env = dict(os.environ if base is None else base)
    env.setdefault("CI", "1")
    env.setdefault("RUST_LOG", "warn")
    return env


def _check_port(name: str, v: int, allow_zero: bool) -> None:
    lo = 0 if allow_zero else 1
    if not lo <= v <= 65535:
        raise ConfigError(f"{name}: must be an integer in [{lo}, 65535] [-], got {v!r}")


def check_listen(bind: str, ports: dict[str, int]) -> str:
    """The IP address ``bind`` names (it may be a host name), if every port of ``ports`` (option name -> port) can
    be listened on there now; ConfigError otherwise."""
    import errno
    import socket
    try:
        infos = socket.getaddrinfo(bind or None, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError(f"--bind: must be an address of this machine (e.g. 127.0.0.1, 0.0.0.0), got {bind!r} "
                          f"({exc})") from None
    family, _, _, _, addr = infos[0]
    for option, port in ports.items():
        s = socket.socket(family, socket.SOCK_STREAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server does: TIME_WAIT is no conflict
            s.bind((addr[0], port) + tuple(addr[2:]))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ConfigError(f"{option}: port {port} on {bind} is already in use (another 'coilbench replay "
                                  f"--web' still running?); stop it or choose another {option}") from None
            raise ConfigError(f"--bind: cannot listen on {bind} port {port} ({exc.strerror or exc})") from None
        finally:
            s.close()
    return addr[0]


class _Stop(Exception):
    """SIGTERM or SIGHUP arrived: stop the viewer and return."""


def _set_parent_death_signal() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the rerun child gets SIGTERM if coilbench dies without stopping it (e.g. SIGKILL)."""
    import ctypes
    import signal
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except Exception:
        pass


def _stop_child(proc) -> None:
    import subprocess
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class _Child:
    """The rerun child process, its stderr read by a thread: kept until the server is ready (so that a failed
    start is reported in one line), then passed on to ours."""

    def __init__(self, cmd: list[str]):
        import subprocess
        import threading
        kw = {"preexec_fn": _set_parent_death_signal} if sys.platform.startswith("linux") else {}
        self.proc = subprocess.Popen(cmd, env=viewer_env(), stdin=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     **kw)
        self.lines: list[str] = []
        self.passing = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        import re
        ansi = re.compile(r"\x1b\[[0-9;]*m")
        for raw in iter(self.proc.stderr.readline, b""):
            line = ansi.sub("", raw.decode(errors="replace")).rstrip()
            with self._lock:
                if self.passing.is_set():
                    print(line, file=sys.stderr, flush=True)
                else:
                    self.lines.append(line)

    def pass_through(self) -> None:
        with self._lock:
            for line in self.lines:
                print(line, file=sys.stderr, flush=True)
            self.lines.clear()
            self.passing.set()

    def failure(self) -> str:
        self._thread.join(timeout=2)
        problems = [ln for ln in self.lines if ln.strip()]
        said = next((ln for ln in problems if "rror" in ln), problems[-1] if problems else "no message")
        return said.strip()


def _wait_ready(child: _Child, host: str, ports: list[int], timeout: float) -> None:
    """Return once every port accepts a connection; ConfigError if the child exits first or never listens."""
    import socket
    import time
    deadline = time.monotonic() + timeout
    pending = list(ports)
    while pending:
        if child.proc.poll() is not None:
            raise ConfigError(f"replay --web: the rerun server stopped before it listened "
                              f"(exit code {child.proc.returncode}): {child.failure()}")
        try:
            with socket.create_connection((host.strip("[]"), pending[0]), timeout=0.5):
                pending.pop(0)
        except OSError:
            if time.monotonic() > deadline:
                _stop_child(child.proc)
                raise ConfigError(f"replay --web: the rerun server did not listen on port {pending[0]} within "
                                  f"{timeout:g} s") from None
            time.sleep(0.1)


def _serve(cmd: list[str], timeout: float | None, *, ready=None, announce=None) -> int:
    """Run the rerun child until it exits, ``timeout`` [s] passes, Ctrl-C, SIGTERM or SIGHUP; the child is
    stopped on every way out. ready(child): wait until it serves; announce(): print where, once it does."""
    import signal
    import subprocess
    import time

    def stop(signum, frame):
        raise _Stop(signal.Signals(signum).name)

    old = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is None:
            continue
        try:
            old[sig] = signal.signal(sig, stop)
        except ValueError:  # not the main thread: the caller handles signals
            break
    child = None
    try:
        t0 = time.monotonic()
        child = _Child(cmd)
        if ready is not None:
            ready(child)
        child.pass_through()
        if announce is not None:
            announce()
        left = None if timeout is None else max(0.0, timeout - (time.monotonic() - t0))
        try:
            return child.proc.wait(timeout=left)
        except subprocess.TimeoutExpired:
            return 0
    except KeyboardInterrupt:
        return 0
    except _Stop as why:
        print(f"replay: {why}: stopping the viewer", file=sys.stderr, flush=True)
        return 0
    finally:
        if child is not None:
            _stop_child(child.proc)
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _cmd_replay(args) -> int:
    from ..replay import IncompleteRecordingError
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(f"--timeout: must be a number in (0, inf) [s], got {args.timeout!r}")
    _check_port("--web-port", args.web_port, allow_zero=False)
    _check_port("--grpc-port", args.grpc_port, allow_zero=False)
    if args.web_port == args.grpc_port:
        raise ConfigError(f"--grpc-port: must differ from --web-port, got {args.grpc_port} for both")
    if args.export and args.web:
        raise ConfigError("--export and --web: choose one (--export reads the file with no viewer)")
    try:
        if args.export:
            return _export(Path(args.file), args.export, partial=args.partial)
        return _view(args)
    except IncompleteRecordingError as exc:
        raise ConfigError(exc.message("--partial")) from None


def _view(args) -> int:
    from ..replay import check_recording, readable_recording
    path = check_recording(args.file, allow_incomplete=args.partial)  # a clear error before any viewer starts
    if path != Path(args.file):
        print(f"replaying {path}", flush=True)
    web = args.web or not display_available()
    if web:
        bind = check_listen(args.bind, {"--web-port": args.web_port, "--grpc-port": args.grpc_port})
        if not args.web:
            print("no display ($DISPLAY and $WAYLAND_DISPLAY are unset): serving the web viewer instead; "
                  "use --export DIR to read the data without a viewer", flush=True)
    with readable_recording(path, allow_incomplete=args.partial) as (readable, note):
        if note:
            print(f"note: {note}; the viewer shows those", flush=True)
        if not web:
            return _serve([str(rerun_binary()), str(readable)], args.timeout)
        host = _url_host(bind)

        def announce():
            print(f"web viewer: {web_url(args.web_port, args.grpc_port, bind)}", flush=True)
            print("(Ctrl-C stops the server)" if args.timeout is None else f"(stops after {args.timeout:g} s)",
                  flush=True)

        cmd = web_command(readable, web_port=args.web_port, grpc_port=args.grpc_port, bind=bind)
        return _serve(cmd, args.timeout, announce=announce,
                      ready=lambda child: _wait_ready(child, host, [args.grpc_port, args.web_port], READY_TIMEOUT_S))


def _export(path: Path, out, *, partial: bool) -> int:
    from ..paths import check_out_dir
    from ..replay import export_recording, read_recording, resolve_recording
    path = resolve_recording(path)
    out = check_out_dir(out, "--export")
    rec = read_recording(path, allow_incomplete=partial)
    res = export_recording(rec, out)
    if rec.note:
        print(f"note: the recording was {rec.note}; exported those")
    if not rec.complete:
        print("note: the recording is incomplete (no end marker); exported what it holds")
    print(f"exported {path} -> {out.resolve()}")
    for label, f in res["files"].items():
        print(f"  {label}: {f}")
    a = res["analysis"]
    for key in ("note", "metrics_note", "classifier_note"):
        if key in a:
            print(f"  {key.replace('_', ' ')}: {a[key]}")
    if "run" in a:
        r = a["run"]
        print(f"  recorded run: status {r['status']} ({r['message']})"
              + (f", pattern {r['pattern']}" if r.get("pattern") else ""))
    if "classification" in a:
        c = a["classification"]
        label = c.get("label", c) if isinstance(c, dict) else c
        print(f"  classification of the recovered trace: {label}")
    if "metrics" in a and isinstance(a["metrics"], dict):
        shown = {k: v for k, v in a["metrics"].items() if isinstance(v, (int, float)) and v is not None}
        for k in list(shown)[:8]:
            print(f"  {k} = {shown[k]:.6g}" if isinstance(shown[k], float) else f"  {k} = {shown[k]}")
    return 0
