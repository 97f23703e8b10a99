"""``coilbench crosscheck-table``: the DER against MuJoCo on the coiling study's example points, at two resolutions.

    coilbench crosscheck-table [--points meander,stretched,...] [--duration S] [--refine 2]
                               [--backends der,mujoco] [--cable] [--reuse] [--out runs/crosscheck-table]

Every point (a belt preset, see :mod:`coilbench.studies.crosscheck_table`) runs on every backend at MuJoCo's
preset edge and at that edge over --refine; each MuJoCo run is compared with the DER run at the same dl. Writes
OUT/table.md, OUT/table.json (after every point) and the run folders. The full table at the presets' 60 s per
run takes hours on 2 cores: --duration shortens every run (the durations are written into the table).
Exit codes: 0 the table is written (a disagreement is a finding, a FAIL line in the table), 2 bad input.
"""
from __future__ import annotations

DEFAULT_OUT = "runs/crosscheck-table"
DEFAULT_BACKENDS = "der,mujoco"


def register(sub) -> None:
    from ..studies.crosscheck_table import POINTS
    p = sub.add_parser("crosscheck-table", help="DER vs MuJoCo on the example belt points at two resolutions",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--points", default=",".join(POINTS), help=f"comma-separated points (default: all: "
                   f"{', '.join(POINTS)})")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="run.duration of every run [s] (default: each preset's)")
    p.add_argument("--refine", type=float, default=2.0, help="second resolution dl / REFINE; 1 = the preset dl "
                   "only (default 2)")
    p.add_argument("--backends", default=DEFAULT_BACKENDS,
                   help=f"comma-separated backends; the DER is the reference (default {DEFAULT_BACKENDS})")
    p.add_argument("--cable", action="store_true", help="also mujoco-cable on the meandering point (.venv-cable)")
    p.add_argument("--reuse", action="store_true", help="reuse a run folder whose summary.json has the same "
                   "parameters (an interrupted table resumes)")
    p.add_argument("--out", "-o", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    import os
    os.environ.setdefault("MUJOCO_GL", "egl")
    from ..paths import check_out_dir
    from ..studies import crosscheck_table as T
    points = [p.strip() for p in args.points.split(",") if p.strip()]
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    T.check_request(points, backends, duration=args.duration, refine=args.refine)
    out = check_out_dir(args.out, "--out")
    table = T.run_table(points, backends, out, duration=args.duration, refine=args.refine, cable=args.cable,
                        reuse=args.reuse, log=None if args.quiet else (lambda s: print(s, flush=True)))
    n_fail = sum(1 for c in table.comparisons if c["passed"] is False)
    n_pass = sum(1 for c in table.comparisons if c["passed"] is True)
    print(f"table: {(out / 'table.md').resolve()}  ({len(table.rows)} runs; comparisons: {n_pass} pass, "
          f"{n_fail} fail)")
    return 0
