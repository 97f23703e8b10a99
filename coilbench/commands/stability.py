"""``coilbench stability``: the stability matrix of one backend, every point stable or refused.

    coilbench stability [--backend der|mujoco|mujoco-cable|whip|perversion] [--full] [--only TEXT ...]
                        [--list] [--out runs/stability]

The points are the extremes of :mod:`coilbench.studies.stability`: belt-scene rod extremes for the rod backends
(material, H_bar, eps, kappa_n_bar, dt, dl), the whip's (taper, loop speed, handle tension) and the perversion's
(T from 1e-3 T_c to (1 - 1e-4) T_c, Gamma, A). Without --full each run is short (the CI size); --full runs the
preset durations (and the full perversion product; the points at 1e-3 T_c take minutes each). MuJoCo belt points
are probed during the run (edge strain of the whole rod, vertex speed against the energy bound). --only keeps the
points whose group or label contains TEXT (repeatable). Writes OUT/BACKEND/stability.md and stability.json.
Exit codes: 0 every point stable or refused, 1 a point unstable or WRONG, 2 bad input.
"""
from __future__ import annotations

DEFAULT_OUT = "runs/stability"
BACKENDS = ("der", "mujoco", "mujoco-cable", "whip", "perversion")


def register(sub) -> None:
    p = sub.add_parser("stability", help="stability matrix: a backend at the extremes of its parameters",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--backend", "-b", default="der", help=f"one of {', '.join(BACKENDS)} (default der)")
    p.add_argument("--full", action="store_true", help="preset durations (default: short runs, the CI size)")
    p.add_argument("--only", action="append", default=[], metavar="TEXT",
                   help="only the points whose group or label contains TEXT; repeatable")
    p.add_argument("--list", action="store_true", help="list the points without running them")
    p.add_argument("--out", "-o", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT}); "
                   "the table goes to OUT/BACKEND/")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd)


def _points(backend: str, full: bool):
    from ..studies import stability as S
    if backend == "whip":
        return S.whip_points(full=full)
    if backend == "perversion":
        return S.perversion_points(full=full)
    return S.rod_belt_points(backend, full=full)


def _cmd(args) -> int:
    from pathlib import Path

    from ..paths import check_out_dir
    from ..progress import Progress
    from ..schema import ConfigError
    from ..studies import stability as S
    if args.backend not in BACKENDS:
        raise ConfigError(f"--backend: must be one of {', '.join(BACKENDS)}, got {args.backend!r}")
    pts = _points(args.backend, args.full)
    if args.only:
        pts = [p for p in pts if any(t in p.group or t in p.label for t in args.only)]
        if not pts:
            raise ConfigError(f"--only: no point of --backend {args.backend} has a group or label containing "
                              f"{' or '.join(repr(t) for t in args.only)} (see --list)")
    if args.list:
        for p in pts:
            print(f"{p.group:<22} {p.label}")
        return 0
    out = check_out_dir(Path(args.out) / args.backend, "--out")
    res = S.run_matrix(pts, out, progress=Progress("stability", interval=0.0, quiet=args.quiet))
    S.write_matrix(res, out)
    print(S.matrix_markdown(res), end="")
    bad = [o for o in res if o.verdict not in ("stable", "refused")]
    print(f"{len(res)} point{'' if len(res) == 1 else 's'}: {sum(o.verdict == 'stable' for o in res)} stable, "
          f"{sum(o.verdict == 'refused' for o in res)} refused, {len(bad)} unstable or WRONG; "
          f"table: {(out / 'stability.md').resolve()}")
    return 1 if bad else 0
