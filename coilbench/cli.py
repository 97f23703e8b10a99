"""The ``coilbench`` command line.

Contract (other tools rely on it):
    coilbench scenes [--show SCENE | --keys KIND]
    coilbench run SCENE [--backend B] [--set KEY=VALUE ...] [--out DIR] [--record [PATH]]
Further subcommands are registered by the modules in :mod:`coilbench.commands`.
Exit codes: 0 ok, 1 the run stopped early (results so far are written), 2 bad input, 141 the output pipe closed.
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from pathlib import Path

from .schema import ConfigError


def _cmd_scenes(args) -> int:
    from .scene import load_scene, preset_header, preset_names
    if args.keys:
        from .schema import describe_keys
        print("\n".join(describe_keys(args.keys)))
        return 0
    if args.show:
        print(load_scene(args.show).to_annotated_toml(), end="")
        return 0
    names = preset_names()
    width = max(len(n) for n in names)
    for n in names:
        h = preset_header(n)  # the [scene] table only: listing the presets builds no scene
        print(f"{n:<{width}}  [{h['kind']}, {h['backend']}]  {h['description']}")
    return 0


def _cmd_run(args) -> int:
    from .backends import check_backend
    from .paths import check_out_dir, check_out_file, check_record_path
    from .runner import default_out_dir, run_scene
    from .scene import load_scene, parse_set
    scene = load_scene(args.scene, parse_set(args.set))
    backend = args.backend or scene.backend
    check_backend(backend, scene.kind)
    out = check_out_dir(args.out if args.out else default_out_dir(scene.name, backend), "--out")
    record = record_options = None
    if args.record is not None:
        record = check_record_path(args.record if args.record != "" else out / "recording.rrd")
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


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Shows an option's default where it has one (unless its help already says it), and plain quotes for the
    reStructuredText ``literals`` of the docstrings that the help texts are taken from."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (text and "default" not in text and action.option_strings and action.nargs != 0
                and default not in (None, False, [], argparse.SUPPRESS)):
            text += f" (default {default})"
        return text

    def format_help(self) -> str:
        return super().format_help().replace("``", "'")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        kw.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kw)

    def error(self, message):
        """A malformed command line is one line too (exit code 2), pointing at the command's help."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _backends_epilog() -> str:
    from .backends import BACKENDS
    width = max(len(b) for b in BACKENDS)
    return "backends:\n" + "\n".join(f"  {b:<{width}}  {desc} (scene kinds: {', '.join(kinds)})"
                                      for b, (_, kinds, desc) in BACKENDS.items())


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    ap = _Parser(prog="coilbench", description=__doc__.split("\n")[0])
    ap.add_argument("--version", action="version", version=f"coilbench {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("scenes", help="list the built-in scene presets",
                       description="List the scene presets, show one scene with every key, or list the keys of a "
                                   "scene kind.")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--show", metavar="SCENE", help="print every key of a scene (preset name or .toml file) with its "
                   "value, defaults included, as TOML that loads back")
    from .schema import KIND_SECTIONS
    g.add_argument("--keys", metavar="KIND", help=f"list every key of a scene kind ({', '.join(KIND_SECTIONS)}) "
                   "with its unit, allowed range, default and meaning")
    p.set_defaults(func=_cmd_scenes)
    p = sub.add_parser("run", help="run a scene on a backend", description="Run a scene on a backend and write "
                       "its outputs (summary.json, final_state.npz, ...) into a folder.", epilog=_backends_epilog())
    p.add_argument("scene", help="preset name or path to a .toml scene file")
    p.add_argument("--backend", "-b", help="backend (default: the scene's own; see the list below)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter by its dotted key (SI units); repeatable")
    p.add_argument("--out", "-o", help="output folder (default runs/SCENE-BACKEND)")
    p.add_argument("--record", nargs="?", const="", default=None, metavar="PATH",
                   help="write a rerun .rrd recording (default OUT/recording.rrd)")
    p.add_argument("--record-options", metavar="K=V,...", default=None,
                   help="what to record, e.g. 'stride=5,directors=false,director_every=2,float64=true,block=64' "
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


def _silence_stdout() -> None:
    """After a closed pipe (``coilbench scenes | head -1``): point stdout at /dev/null, so that the interpreter's
    final flush cannot fail again."""
    import os
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 1 stopped early, 2 bad input, 141 closed pipe)."""
    try:
        ap = build_parser()
        args = ap.parse_args(argv)
        try:
            code = int(args.func(args) or 0)
        except ConfigError as exc:
            print(f"coilbench: error: {exc}", file=sys.stderr)
            code = 2
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # the reader went away (e.g. head): stop quietly, as other Unix tools do
        _silence_stdout()
        return 128 + 13  # the shell's status of a process ended by SIGPIPE
    except KeyboardInterrupt:
        print("coilbench: interrupted", file=sys.stderr)
        return 128 + 2
    except Exception as exc:  # a defect or an environment failure the checks did not foresee: one line, no traceback
        if os.environ.get("COILBENCH_DEBUG"):
            raise
        where = ""
        tb = exc.__traceback__
        while tb is not None:
            where = f" (at {Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno})"
            tb = tb.tb_next
        print(f"coilbench: internal error: {type(exc).__name__}: {exc}{where}; set COILBENCH_DEBUG=1 for the "
              f"traceback and report it", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
