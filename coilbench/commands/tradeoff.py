"""``coilbench tradeoff SCENE --backend B [--levels ...] [--budget 2%]``: the speed/accuracy trade.

Runs the scene at a ladder of fidelity levels (coarse to fine), each in its own process, and writes
OUT/tradeoff.md (the table), OUT/tradeoff.json and OUT/tradeoff.png (the Pareto plot); with ``--shortcut``
also OUT/shortcuts.json. The recommendation is the cheapest level within the error budget, where levels whose
median wall times differ by less than the timing noise (the larger spread of their repeated runs, and at least
25% of the smaller median) cost the same and the more accurate of them is recommended, so that it does not
change between identical runs.
"""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("tradeoff", help="run a scene at a ladder of fidelity levels; table + Pareto PNG",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("scene", help="preset name or path to a .toml scene file")
    p.add_argument("--backend", "-b", help="backend (default: the scene's own)")
    p.add_argument("--levels", help="'k=v,k=v;k=v,k=v': the levels' overrides, coarse to fine (default: the "
                   "backend's ladder: numerics.dl and numerics.dt halved from level to level, or its own)")
    p.add_argument("--n-levels", type=int, default=4, help="levels of the default ladder (default 4)")
    p.add_argument("--budget", default="2%", help="error budget of the recommendation: the largest relative "
                   "error allowed, e.g. 2%% or 0.02 (default 2%%)")
    p.add_argument("--repeats", type=int, default=None, metavar="N",
                   help="time each level's run at least N times and compare the medians (default 3; runs shorter "
                        "than 0.5 s together are repeated up to 100 times, none after 10 s of runs)")
    p.add_argument("--shortcut", action="append", default=[], metavar="K=V[,K=V]",
                   help="also measure a modelling shortcut (time saved, metric change) against the scene "
                        "without it; repeatable")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter of every level by its dotted key (SI units); repeatable")
    p.add_argument("--out", "-o", help="output folder (default runs/tradeoff-SCENE-BACKEND)")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from ..paths import check_out_dir, write_json
    from ..progress import Progress
    from ..scene import parse_set
    from ..schema import ConfigError
    from ..studies import tradeoff as T
    budget = T.parse_budget(args.budget)
    if args.n_levels < 2:
        raise ConfigError(f"--n-levels: must be an integer >= 2 [-], got {args.n_levels}")
    repeats = T.MIN_REPEATS if args.repeats is None else args.repeats
    if repeats < 1:
        raise ConfigError(f"--repeats: must be an integer >= 1 [-], got {args.repeats}")
    levels = T.parse_levels(args.levels) if args.levels else None
    base = parse_set(args.set)
    shortcuts = [parse_set(s.split(",")) for s in args.shortcut]
    scene, backend = T.scene_for(args.scene, args.backend, base)
    T.check_shortcuts(args.scene, shortcuts, base, backend)  # a refused shortcut stops before the ladder runs
    out = check_out_dir(args.out or Path("runs") / f"tradeoff-{scene.name}-{backend}", "--out")
    res = T.run_tradeoff(args.scene, backend, levels=levels, n_levels=args.n_levels, base_overrides=base,
                         out_dir=out, progress=Progress("tradeoff"), repeats=repeats)
    data = T.write_report(res, out, budget=budget, title=f"{args.scene} / {backend}")
    print((out / "tradeoff.md").read_text())
    if args.shortcut:
        rows = T.run_shortcuts(args.scene, backend, shortcuts, base, out / "shortcuts", repeats=repeats)
        write_json(out / "shortcuts.json", rows)
        for r in rows:
            print(f"shortcut {r['shortcut']}: time saved {100 * (r['time_saved_frac'] or 0):.1f}%, "
                  f"metric change {r['metric_change']}")
    print(f"outputs: {out.resolve()}  (recommended level: {data['recommended']})")
    return 0
