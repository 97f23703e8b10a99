"""The ``coilbench`` command line.

Contract (other tools rely on it):
    coilbench scenes [--show NAME]
    coilbench run SCENE [--backend B] [--set KEY=VALUE ...] [--out DIR] [--record [PATH]]
Further subcommands are registered by the modules in :mod:`coilbench.commands`.
Exit codes: 0 ok, 1 the run stopped early (results so far are written), 2 bad input.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import time
from pathlib import Path

from .schema import ConfigError


def _cmd_scenes(args) -> int:
    from .scene import load_scene, preset_names, preset_text
    if args.show:
        print(preset_text(args.show), end="")
        return 0
    names = preset_names()
    width = max(len(n) for n in names)
    for n in names:
        sc = load_scene(n)
        print(f"{n:<{width}}  [{sc.kind}, {sc.backend}]  {sc.description}")
    return 0


def default_out_dir(scene_name: str, backend: str) -> Path:
    return Path("runs") / f"{scene_name}-{backend}"


def run_scene(scene, backend: str, out_dir: Path, *, record=None, quiet: bool = False, record_options=None):
    """Run one scene on one backend, write outputs, return the summary dict. (A run continues from a saved
    state through the scene key run.initial_state, which the sweep's hysteresis mode sets.)"""
    from .backends import load_backend
    from .progress import Progress
    from .result import Status, write_outputs, RunResult
    mod = load_backend(backend, scene.kind)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = None
    if record is not None:
        from .record import make_recorder
        recorder = make_recorder(record, scene=scene, backend=backend, options=record_options)
    progress = Progress(f"{scene.name}/{backend}", quiet=quiet)
    t0 = time.perf_counter()
    result = None
    try:
        result = mod.run(scene, out_dir, recorder=recorder, progress=progress)
    except ConfigError:
        raise
    except Exception as exc:  # never lose the summary: report the failure as a status
        import traceback
        result = RunResult(status=Status.FAILED, message=f"{type(exc).__name__}: {exc}",
                           extra={"traceback": traceback.format_exc()})
    finally:
        if recorder is not None:
            if result is not None:
                recorder.finish(result)  # the final state and the run's status, metrics
            recorder.close()
    wall = time.perf_counter() - t0
    if recorder is not None:
        result.files["recording"] = str(recorder.path)
    return write_outputs(out_dir, scene=scene, backend=backend, result=result, wall_time_s=wall)


def _cmd_run(args) -> int:
    from .backends import check_backend
    from .scene import load_scene, parse_set
    scene = load_scene(args.scene, parse_set(args.set))
    backend = args.backend or scene.backend
    check_backend(backend, scene.kind)
    out = Path(args.out) if args.out else default_out_dir(scene.name, backend)
    if args.save_model:
        if not backend.startswith("mujoco"):
            raise ConfigError(f"--save-model needs a MuJoCo backend (mujoco or mujoco-cable), got --backend {backend}")
        from .backends import load_backend
        load_backend(backend, scene.kind).save_model(scene, Path(args.save_model))
        print(f"model written to {args.save_model}")
    record = record_options = None
    if args.record is not None:
        record = Path(args.record) if args.record != "" else out / "recording.rrd"
        from .rerun_sink import RecordOptions
        record_options = RecordOptions.from_spec(args.record_options)
    elif args.record_options is not None:
        raise ConfigError("--record-options: only used with --record")
    summary = run_scene(scene, backend, out, record=record, quiet=args.quiet, record_options=record_options)
    print(f"status: {summary['status']}  ({summary['message']})")
    for k, v in summary["metrics"].items():
        if not isinstance(v, (list, dict)):
            print(f"  {k} = {v}")
    print(f"outputs: {out.resolve()}")
    for name, f in summary.get("files", {}).items():
        print(f"  {name}: {f}")
    print(f"  summary: {(out / 'summary.json')}")
    return 0 if summary["status"] == "ok" else 1


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="coilbench", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("scenes", help="list the built-in scene presets")
    p.add_argument("--show", metavar="NAME", help="print a preset's full TOML")
    p.set_defaults(func=_cmd_scenes)
    p = sub.add_parser("run", help="run a scene on a backend")
    p.add_argument("scene", help="preset name or path to a .toml scene file")
    p.add_argument("--backend", "-b", help="backend (default: the scene's own)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter by its dotted key (SI units); repeatable")
    p.add_argument("--out", "-o", help="output folder (default runs/SCENE-BACKEND)")
    p.add_argument("--record", nargs="?", const="", default=None, metavar="PATH",
                   help="write a rerun .rrd recording (default OUT/recording.rrd)")
    p.add_argument("--record-options", metavar="K=V,...", default=None,
                   help="what to record, e.g. 'stride=5,directors=false,director_every=2,float64=true' "
                        "(keys of coilbench.rerun_sink.RecordOptions)")
    p.add_argument("--save-model", metavar="PATH", help="MuJoCo backends: save the generated MJCF")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_run)
    from . import commands
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        if hasattr(mod, "register"):
            mod.register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"coilbench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
