"""``coilbench crosscheck SCENE [--backends der,mujoco] [--set KEY=VALUE ...] [--out DIR]``.

Runs the scene on each backend into DIR/<backend>/ and writes DIR/report.md, DIR/report.json and PNG
figures comparing them (see :mod:`coilbench.compare`). Exit code 0 when every backend ran (a
disagreement between backends is a finding, reported as FAIL lines in the report, not a failed job);
1 when a backend did not run to the end, or with ``--strict`` when a comparison failed; 2 for bad input.
The report is written either way.
"""
from __future__ import annotations

from pathlib import Path

DEFAULT_BACKENDS = "der,mujoco"


def register(sub) -> None:
    p = sub.add_parser("crosscheck", help="run a scene on several backends and compare them")
    p.add_argument("scene", help="preset name or path to a .toml scene file")
    p.add_argument("--backends", default=DEFAULT_BACKENDS,
                   help=f"comma-separated backends, the first is the reference (default {DEFAULT_BACKENDS})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter by its dotted key (SI units); repeatable")
    p.add_argument("--out", "-o", help="output folder (default runs/crosscheck-SCENE)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    p.add_argument("--strict", action="store_true", help="exit 1 when any comparison fails")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from ..compare import backend_list
    from ..scene import load_scene, parse_set
    scene = load_scene(args.scene, parse_set(args.set))
    backends = backend_list(args.backends, scene.kind)
    from ..paths import check_out_dir
    out = check_out_dir(args.out if args.out else Path("runs") / f"crosscheck-{scene.name}", "--out")
    from ..compare import crosscheck
    rep = crosscheck(scene, backends, out, quiet=args.quiet).report
    status = ", ".join(f"{b['backend']}={b['status']}" for b in rep["backends"])
    print(f"\ncross-check of {scene.name}: {status}")
    for c in rep["comparisons"]:
        res = "info" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
        vals = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in c["values"].items())
        print(f"  {c['name']:<28} {res:<5} {vals}")
    print(f"report: {(out / 'report.md').resolve()}")
    ran = all(b["status"] == "ok" for b in rep["backends"])
    n_fail = sum(1 for c in rep["comparisons"] if c["passed"] is False)
    print(f"{n_fail} comparison(s) outside tolerance" if n_fail else "all comparisons within tolerance")
    if not ran:
        return 1
    return 1 if (args.strict and rep["passed"] is False) else 0
