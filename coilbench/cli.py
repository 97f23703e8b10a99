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


def _cmd_run(args) -> int:
    from .backends import check_backend
    from .paths import check_out_dir, check_out_file
    from .runner import default_out_dir, run_scene
    from .scene import load_scene, parse_set
    scene = load_scene(args.scene, parse_set(args.set))
    backend = args.backend or scene.backend
    check_backend(backend, scene.kind)
    out = check_out_dir(args.out if args.out else default_out_dir(scene.name, backend), "--out")
    record = record_options = None
    if args.record is not None:
        record = check_out_file(args.record if args.record != "" else out / "recording.rrd", "--record", suffix=".rrd")
        from .rerun_sink import RecordOptions
        record_options = RecordOptions.from_spec(args.record_options)
    elif args.record_options is not None:
        raise ConfigError("--record-options: only used with --record")
    if args.save_model:
        if not backend.startswith("mujoco"):
            raise ConfigError(f"--save-model: needs a MuJoCo backend (mujoco or mujoco-cable), got --backend {backend}")
        model_path = check_out_file(args.save_model, "--save-model", suffix=".xml")
        from .backends import load_backend
        load_backend(backend, scene.kind).save_model(scene, model_path)
    run = run_scene(scene, backend, out, record=record, quiet=args.quiet, record_options=record_options)
    summary = run.summary
    print(f"status: {summary['status']}  ({summary['message']})")
    for k, v in summary["metrics"].items():
        if not isinstance(v, (list, dict)):
            print(f"  {k} = {v}")
    print(f"outputs: {out.resolve()}")
    if args.save_model:
        print(f"  model: {args.save_model}")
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
