"""``coilbench figure NAME --store PATH``: draw one of the coiling study's figures from a results store.

    coilbench figure --list
    coilbench figure NAME --store PATH [--sweep NAME] [--out FILE.png]
    coilbench figure --all --store PATH [--sweep NAME] [--out-dir DIR]

The PNG overlays the paper's fits and reference points; the fitted numbers are printed beside the paper's.
--all draws every figure of the packaged sweeps in the store (or of the one --sweep), the full-size reproduction
of the coiling study: run the sweeps first (``coilbench sweep NAME --store PATH``; --list gives their run counts),
then ``coilbench figure --all --store PATH``.
"""
from __future__ import annotations

# the packaged sweeps (coilbench/sweeps/NAME.toml) and the figures drawn from each
SWEEP_FIGURES = {
    "phase-v-vb": ["phase-v-vb"],
    "phase-kappa-eps": ["phase-kappa-eps"],
    "phase-h-eps": ["phase-h-eps"],
    "static-coil": ["coil-radius", "inversion-length"],
    "meander-eps": ["meander-eps"],
    "onset-lgb-h": ["onset-lgb-h"],
    "onset-h": ["onset-lgb-h"],                  # the 13-run core of onset-lgb-h (L_gb = 3.3 cm only)
    "onset-h-wide": ["onset-lgb-h"],
    "curvature-onset": ["curvature"],
    "curvature-onset-reduced": ["curvature"],    # eps 0.1-0.3 (eps = 0.05 does not meander within 90 s)
    "curvature-onset-mid": ["curvature"],        # eps 0.0625 and 0.0875, drawn with curvature-onset's runs
    "curvature-onset-seeds": ["curvature"],      # curvature-onset's grid at seeds 1 and 2
    "selection-ramp-h33": ["phase-v-vb"],        # the slow vb ramps both ways at H_bar 33
}
# the paper's values, printed beside the fitted ones
PAPER_VALUES = {
    "phase-v-vb": "boundaries are lines through the origin; reference points I-IV at eps 0.13, 0.33, 0.50, 0.70",
    "onset-lgb-h": "D1 = 1.22 +- 0.01, beta = 7.14 +- 0.02",
    "curvature": "H_bar = 15: B1 = 1.76 +- 0.01, B2 = 11.2 +- 0.01, kappa_c = 0.189 +- 0.004",
    "tau-eps": "a = 0.49 +- 0.05, 0.47 +- 0.06, 0.47 +- 0.05",
    "coil-radius": "R_C(kappa_n = 0) = 2; Eq. 3 within 10 %",
    "meander-eps": "A ~ eps^(1/2); C1 = -2.48, C2 = 3.20",
}


def register(sub) -> None:
    p = sub.add_parser("figure", help="draw a paper figure (PNG) from the runs in a sweep store",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("name", nargs="?", help="figure name (see --list)")
    p.add_argument("--store", default="runs/sweeps.sqlite", help="results store (default runs/sweeps.sqlite)")
    p.add_argument("--sweep", metavar="NAME", help="use the runs of one sweep only")
    p.add_argument("--out", "-o", help="PNG path (default: STORE-NAME.png beside the store)")
    p.add_argument("--all", action="store_true", help="every figure of the packaged sweeps in the store")
    p.add_argument("--out-dir", metavar="DIR", help="--all: folder of the PNGs (default: STORE-figures beside "
                   "the store)")
    p.add_argument("--list", action="store_true", help="list the figures, their sweeps and the paper's values")
    p.set_defaults(func=_cmd_figure)


def _cmd_figure(args) -> int:
    from ..schema import ConfigError
    from ..figures import FIGURES, draw
    if args.all:
        return _cmd_all(args)
    if args.out_dir:
        raise ConfigError("--out-dir: only used with --all (one figure: --out FILE.png)")
    if args.list or not args.name:
        if not args.list:
            raise ConfigError(f"figure: give a figure NAME (one of {', '.join(FIGURES)}), --all or --list")
        _print_list(FIGURES)
        return 0
    res = draw(args.name, args.store, args.out, sweep=args.sweep)
    _print_result(res)
    return 0


def _print_result(res) -> None:
    print(f"figure {res.name}: {res.path}  ({res.n_runs} runs used)   paper: {PAPER_VALUES.get(res.name, '-')}")
    for k, v in res.numbers.items():
        print(f"  {k}: {v}")
    for n in res.notes:
        print(f"  note: {n}")


def _print_list(figures) -> None:
    from ..schema import ConfigError
    from ..sweep import expand, load_spec
    for n, (_, doc) in figures.items():
        print(f"{n:<18} {doc}")
        sweeps = [s for s, figs in SWEEP_FIGURES.items() if n in figs]
        if sweeps:
            counts = []
            for s in sweeps:
                try:
                    counts.append(f"{s} ({len(expand(load_spec(s)))} runs)")
                except ConfigError:   # a spec that is not packaged in this installation
                    counts.append(s)
            print(f"{'':<18}   sweeps: {', '.join(counts)}")
        if n in PAPER_VALUES:
            print(f"{'':<18}   paper: {PAPER_VALUES[n]}")


def _cmd_all(args) -> int:
    """Every figure of the packaged sweeps in the store (or of --sweep), into --out-dir."""
    from pathlib import Path

    from ..figures import draw
    from ..paths import check_out_dir
    from ..schema import ConfigError
    from ..sweep.store import ResultStore
    if args.name or args.out:
        raise ConfigError("--all: draws every figure of the store's sweeps; give it without NAME and --out "
                          "(use --out-dir DIR)")
    store = ResultStore(args.store, create=False)
    try:
        in_store = [s["name"] for s in store.sweeps()]
        if args.sweep is not None:
            store.require_sweep(args.sweep)
    finally:
        store.close()
    sweeps = [s for s in ([args.sweep] if args.sweep else in_store) if s in SWEEP_FIGURES]
    if not sweeps:
        raise ConfigError(f"--all: no sweep of {args.store} has a figure (sweeps with figures: "
                          f"{', '.join(SWEEP_FIGURES)}; in the store: {', '.join(in_store) or 'none'})")
    out = check_out_dir(args.out_dir or Path(args.store).with_name(f"{Path(args.store).stem}-figures"), "--out-dir")
    fed = {}
    for s in sweeps:
        for fig in SWEEP_FIGURES[s]:
            fed.setdefault(fig, []).append(s)
    not_drawn = []
    for s in sweeps:
        for fig in SWEEP_FIGURES[s]:
            name = f"{fig}.png" if len(fed[fig]) == 1 else f"{fig}-{s}.png"
            print(f"\n[{s}]")
            try:
                _print_result(draw(fig, args.store, out / name, sweep=s))
            except ConfigError as exc:   # e.g. a sweep without finished runs yet: the other figures are still drawn
                print(f"figure {fig}: not drawn: {exc}")
                not_drawn.append(fig)
    skipped = [s for s in in_store if s not in SWEEP_FIGURES and args.sweep is None]
    if skipped:
        print(f"\nno figure for the sweep(s) {', '.join(skipped)}")
    if not_drawn:
        print(f"\n{len(not_drawn)} figure(s) not drawn: {', '.join(not_drawn)}")
    return 1 if not_drawn else 0
