"""``coilbench figure NAME --store PATH``: draw one of the coiling study's figures from a results store.

    coilbench figure --list
    coilbench figure NAME --store PATH [--sweep NAME] [--out FILE.png]

The PNG overlays the paper's fits and reference points; the fitted numbers are printed.
"""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("figure", help="draw a paper figure (PNG) from the runs in a sweep store",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("name", nargs="?", help="figure name (see --list)")
    p.add_argument("--store", default="runs/sweeps.sqlite", help="results store (default runs/sweeps.sqlite)")
    p.add_argument("--sweep", metavar="NAME", help="use the runs of one sweep only")
    p.add_argument("--out", "-o", help="PNG path (default: STORE-NAME.png beside the store)")
    p.add_argument("--list", action="store_true", help="list the figures")
    p.set_defaults(func=_cmd_figure)


def _cmd_figure(args) -> int:
    from ..schema import ConfigError
    from ..figures import FIGURES, draw
    if args.list or not args.name:
        if not args.list:
            raise ConfigError(f"figure: give a figure NAME (one of {', '.join(FIGURES)}) or --list")
        for n, (_, doc) in FIGURES.items():
            print(f"{n:<18} {doc}")
        return 0
    res = draw(args.name, args.store, args.out, sweep=args.sweep)
    print(f"figure {res.name}: {res.path}  ({res.n_runs} runs used)")
    for k, v in res.numbers.items():
        print(f"  {k}: {v}")
    for n in res.notes:
        print(f"  note: {n}")
    return 0
