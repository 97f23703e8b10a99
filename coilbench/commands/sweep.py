"""``coilbench sweep``: run or resume a parameter sweep, show its progress, check or export the store.

    coilbench sweep SPEC.toml [--workers N | --scheduler tcp://host:port] [--store PATH]
    coilbench sweep --status [--store PATH] [--sweep NAME]
    coilbench sweep --check [--store PATH]
    coilbench sweep --export FILE.csv|FILE.parquet [--store PATH] [--sweep NAME]

SPEC is a sweep spec file or the name of a packaged example (coilbench/sweeps/NAME.toml).
Re-running the same command resumes: finished points are skipped, failed ones retried once.
Exit codes: 0 all points finished, 1 some failed or interrupted, 2 bad input (or the store is busy).
"""
from __future__ import annotations

import sys

DEFAULT_STORE = "runs/sweeps.sqlite"


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run or resume a parameter sweep (Dask), show progress, export results",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("spec", nargs="?", help="sweep spec (.toml path or packaged example name)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", "-w", type=int, default=None,
                   help="local Dask workers (default: the cores available; 0 = no Dask, run in this process)")
    g.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--store", default=DEFAULT_STORE, help=f"results store (SQLite; default {DEFAULT_STORE})")
    p.add_argument("--status", action="store_true", help="show the progress of the sweeps in the store")
    p.add_argument("--check", action="store_true", help="integrity check of the store")
    p.add_argument("--export", metavar="FILE", help="export the runs as .csv or .parquet")
    p.add_argument("--sweep", metavar="NAME", help="restrict --status/--export to one sweep (it must be in the store)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


def _bar(frac: float, width: int = 30) -> str:
    n = int(round(width * min(max(frac, 0.0), 1.0)))
    return "[" + "#" * n + "." * (width - n) + "]"


def print_status(store, sweep: str | None = None, out=None) -> None:
    """One line per sweep of the store (or the one ``sweep``): finished/total, the counts by status, the cost left.
    Rows left 'running' while no sweep holds the store's lock are shown as stale (their sweep was killed)."""
    out = out or sys.stdout
    if sweep is not None:
        store.require_sweep(sweep)
    counts = store.counts(sweep)
    busy = store.is_locked()
    holder = ""
    if busy and store.lock_path.exists():
        holder = store.lock_path.read_text().strip()
    out.write(f"store {store.path}: {len(counts)} sweep(s)" + (f"; running now: {holder}" if busy else "") + "\n")
    for s in store.sweeps():
        if sweep is not None and s["name"] != sweep:
            continue
        c = counts.get(s["name"], {})
        total = sum(c.values())
        fin = c.get("ok", 0) + c.get("diverged", 0)
        detail = ", ".join((f"stale {v} (left 'running' by an interrupted sweep: re-run it to resume)"
                            if k == "running" and not busy else f"{k} {v}") for k, v in c.items() if v)
        walls = [r[0] for r in store.db.execute("SELECT wall_time_s FROM runs WHERE sweep=? AND status IN "
                                                 "('ok','diverged') AND wall_time_s IS NOT NULL", (s["name"],))]
        left = total - fin
        cost = (f"; {sum(walls) / len(walls):.1f} s per run, ~{left * sum(walls) / len(walls) / 60:.1f} "
                "core-minutes left") if walls and left else ""
        out.write(f"  {s['name']:<24} {_bar(fin / total if total else 0)} {fin}/{total} finished  "
                  f"({detail}; {s['mode']}, scene {s['scene']}, backend {s['backend']}{cost})\n")


def _cmd_sweep(args) -> int:
    from pathlib import Path

    from ..schema import ConfigError
    from ..sweep.store import ResultStore
    if args.sweep is not None and not (args.status or args.export):
        raise ConfigError("--sweep: only used with --status or --export (a SPEC names its own sweep)")
    if args.status or args.check or args.export:
        if args.spec:
            raise ConfigError("--status, --check and --export read the store; give them without a SPEC")
        if args.export:
            ResultStore.check_export_path(args.export)  # before the store is read
        store = ResultStore(args.store, create=False)
        try:
            if args.sweep is not None:
                store.require_sweep(args.sweep)
            if args.status:
                print_status(store, args.sweep)
            if args.export:
                n = store.export(args.export, args.sweep)
                print(f"exported {n} runs to {args.export}")
            if args.check:
                problems = store.check()
                for pr in problems:
                    print(f"  problem: {pr}")
                print(f"integrity check of {store.path}: " + ("ok" if not problems else f"{len(problems)} problem(s)"))
                return 0 if not problems else 1
        finally:
            store.close()
        return 0
    if not args.spec:
        raise ConfigError("sweep: give a SPEC (.toml file or example name), or --status / --check / --export")
    from ..sweep import load_spec, run_sweep
    spec = load_spec(args.spec)
    report = run_sweep(spec, Path(args.store), workers=args.workers, scheduler=args.scheduler, quiet=args.quiet)
    print(f"sweep {spec.name}: {report.status.value}: {report.message}")
    print(f"  ran {report.ran}, skipped {report.skipped} finished, recovered {report.adopted}, "
          f"not retried {report.exhausted}; {report.wall_time_s:.1f} s; store {args.store}")
    return 0 if report.status.value == "complete" else 1
