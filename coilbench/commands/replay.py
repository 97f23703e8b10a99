"""``coilbench replay FILE.rrd [--web] [--export DIR]``: play back or re-analyse a recording.

- no option: open the native rerun viewer if a display is available, else serve the web viewer;
- ``--web``: serve the web viewer headless on ``--web-port`` (gRPC on ``--grpc-port``) and print the URL;
- ``--export DIR``: read the recording in Python (no viewer), write rod states over time, traces and
  series as .npz into DIR, and re-run the trace metrics and the classifier on the recovered trace.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from urllib.parse import quote

from ..schema import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="play back a .rrd recording, or export it to .npz",
                              description=__doc__.split("\n")[0])
    p.add_argument("file", help="a .rrd file written by 'coilbench run ... --record'")
    p.add_argument("--web", action="store_true", help="serve the web viewer headless and print its URL")
    p.add_argument("--web-port", type=int, default=9090, help="HTTP port of the web viewer (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="gRPC port the web viewer reads from (default 9876)")
    p.add_argument("--bind", default=None, help="address to listen on (default: rerun's, all interfaces)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="stop the viewer/server after S seconds (default: run until closed or Ctrl-C)")
    p.add_argument("--export", metavar="DIR", help="write the recording's arrays as .npz into DIR (no viewer)")
    p.add_argument("--partial", action="store_true",
                   help="with --export: read a recording whose run was stopped before it was closed")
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


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    return f"http://{host}:{web_port}?url=" + quote(f"rerun+http://localhost:{grpc_port}/proxy", safe="")


def web_command(path: Path, *, web_port: int, grpc_port: int, bind: str | None = None) -> list[str]:
    cmd = [str(rerun_binary()), "--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port)]
    if bind:
        cmd += ["--bind", bind]
    return cmd + [str(path)]


def _check_port(name: str, v: int, allow_zero: bool) -> None:
    lo = 0 if allow_zero else 1
    if not lo <= v <= 65535:
        raise ConfigError(f"{name}: must be an integer in [{lo}, 65535] [-], got {v!r}")


def _run(cmd: list[str], timeout: float | None) -> int:
    import subprocess
    proc = subprocess.Popen(cmd)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        return 0
    except KeyboardInterrupt:
        proc.terminate()
        proc.wait()
        return 0


def _cmd_replay(args) -> int:
    path = Path(args.file)
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError(f"--timeout: must be a number in (0, inf) [s], got {args.timeout!r}")
    _check_port("--web-port", args.web_port, allow_zero=False)
    _check_port("--grpc-port", args.grpc_port, allow_zero=False)
    if args.partial and not args.export:
        raise ConfigError("--partial: only used with --export DIR")
    if args.export:
        if args.web:
            raise ConfigError("--export and --web: choose one (--export reads the file with no viewer)")
        return _export(path, Path(args.export), partial=args.partial)
    from ..replay import check_recording
    check_recording(path)  # a clear error before any viewer starts
    if args.web or not display_available():
        if not args.web:
            print("no display ($DISPLAY and $WAYLAND_DISPLAY are unset): serving the web viewer instead; "
                  "use --export DIR to read the data without a viewer", flush=True)
        cmd = web_command(path, web_port=args.web_port, grpc_port=args.grpc_port, bind=args.bind)
        print(f"web viewer: {web_url(args.web_port, args.grpc_port)}", flush=True)
        print("(Ctrl-C stops the server)" if args.timeout is None else f"(stops after {args.timeout:g} s)",
              flush=True)
        return _run(cmd, args.timeout)
    return _run([str(rerun_binary()), str(path)], args.timeout)


def _export(path: Path, out: Path, *, partial: bool) -> int:
    from ..replay import export_recording, read_recording
    rec = read_recording(path, allow_incomplete=partial)
    res = export_recording(rec, out)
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
