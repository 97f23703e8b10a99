"""``coilbench tradeoff SCENE --backend B [--levels ...] [--budget 2%]``: the speed/accuracy trade."""
from __future__ import annotations

import json
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("tradeoff", help="run a scene at a ladder of fidelity levels; table + Pareto PNG")
    p.add_argument("scene")
    p.add_argument("--backend", "-b")
    p.add_argument("--levels", help="'k=v,k=v;k=v,k=v' (coarse to fine); default: the backend's ladder")
    p.add_argument("--n-levels", type=int, default=4, help="levels of the default ladder (default 4)")
    p.add_argument("--budget", default="2%", help="error budget for the recommendation (default 2%%)")
    p.add_argument("--shortcut", action="append", default=[], metavar="K=V[,K=V]",
                   help="also measure a modelling shortcut (time saved, metric change); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", "-o")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from ..progress import Progress
    from ..scene import load_scene, parse_set
    from ..schema import ConfigError
    from ..studies import tradeoff as T
    budget = T.parse_budget(args.budget)
    if args.n_levels < 2:
        raise ConfigError(f"--n-levels: must be an integer >= 2 [-], got {args.n_levels}")
    levels = T.parse_levels(args.levels) if args.levels else None
    base = parse_set(args.set)
    shortcuts = [parse_set(s.split(",")) for s in args.shortcut]
    T.check_shortcuts(args.scene, shortcuts, base)  # a refused shortcut stops before the ladder runs
    out = Path(args.out or f"runs/tradeoff-{Path(args.scene).stem}-{args.backend or 'default'}")
    res = T.run_tradeoff(args.scene, args.backend, levels=levels, n_levels=args.n_levels, base_overrides=base,
                         out_dir=out, progress=Progress("tradeoff"))
    backend = args.backend or load_scene(args.scene, base).backend
    data = T.write_report(res, out, budget=budget, title=f"{args.scene} / {backend}")
    print((out / "tradeoff.md").read_text())
    if args.shortcut:
        rows = T.run_shortcuts(args.scene, backend, shortcuts, base, out / "shortcuts")
        (out / "shortcuts.json").write_text(json.dumps(rows, indent=2) + "\n")
        for r in rows:
            print(f"shortcut {r['shortcut']}: time saved {100 * (r['time_saved_frac'] or 0):.1f}%, "
                  f"metric change {r['metric_change']}")
    print(f"outputs: {out.resolve()}  (recommended level: {data['recommended']})")
    return 0
