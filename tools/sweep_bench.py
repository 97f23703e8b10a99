"""Benchmark of the sweep engine: speed-up of 2 against 1 local Dask worker, and the Dask overhead per run.

    python tools/sweep_bench.py [--runs 16] [--cpu 0.5] [--tiny 60] [--backend sweep-toy|der|der-belt]
                                [--belt-duration 12]

* speed-up: the same sweep of --runs runs, each burning --cpu seconds of CPU (sweep-toy backend), on a
  local cluster of 1 and of 2 workers; wall times of the runs, with the cluster start-up measured apart.
* overhead: --tiny runs of ~0 CPU each, Dask (1 worker) against the plain in-process loop (--workers 0);
  (wall_dask - startup - wall_loop) / runs.
* --backend der runs the 'cantilever' scene on the DER instead (real work, but ~0.1 s runs: dominated by the
  numba cache load of each worker).
* --backend der-belt runs --runs (default 6) 'belt-meander' DER runs of --belt-duration simulated seconds each
  (default 12 s: ~5-7 s of CPU per run on an idle core), differing only in run.seed: real belt work, the case a
  sweep actually runs. Their CPU cost is the DER's, so --cpu is not used.
Prints one table; timings are ratios measured side by side in one invocation (the machine may be shared:
the load average is printed with the result). The sweep-toy backend is the test suite's (tests/sweep_toy.py):
the script runs itself again with it registered (COILBENCH_BACKENDS, tests/ on PYTHONPATH, which the Dask
workers inherit).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

TOY = "sweep-toy=sweep_toy"


def _with_toy_backend() -> None:
    """Run this script again with the sweep-toy test backend registered, unless it is."""
    if TOY in os.environ.get("COILBENCH_BACKENDS", "").split(","):
        return
    from coilbench.benchmarking import repo_root
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(repo_root() / "tests"), env.get("PYTHONPATH")]))
    env["COILBENCH_BACKENDS"] = ",".join(filter(None, [env.get("COILBENCH_BACKENDS"), TOY]))
    os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()), *sys.argv[1:]], env)


def _spec(name, n, cpu_s, backend):
    from coilbench.sweep import parse_spec
    from sweep_toy import CPU_S_PER_SIM_S
    if backend == "der-belt":
        seeds = ", ".join(str(i) for i in range(n))
        return parse_spec(f'[sweep]\nname = "{name}"\nscene = "belt-meander"\nbackend = "der"\n'
                          f'[set]\n"run.duration" = {BELT_DURATION["s"]}\n'
                          f'[grid]\n"run.seed" = [{seeds}]\n')
    if backend == "der":
        lengths = ", ".join(f"{0.005 + 0.0001 * i:.4f}" for i in range(n))
        return parse_spec(f'[sweep]\nname = "{name}"\nscene = "cantilever"\nbackend = "der"\n'
                          f'[grid]\n"rod.length" = [{lengths}]\n')
    return parse_spec(f'[sweep]\nname = "{name}"\nscene = "belt-meander"\nbackend = "sweep-toy"\n'
                      f'[set]\n"run.duration" = {cpu_s / CPU_S_PER_SIM_S}\n'
                      f'[grid]\n"run.seed" = {{ linspace = [100, {99 + n}, {n}] }}\n')


def cluster_startup(n_workers: int) -> float:
    import logging
    from dask.distributed import Client, LocalCluster
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    client.submit(int, 1).result()
    t = time.perf_counter() - t0
    client.close()
    cluster.close()
    return t


BELT_DURATION = {"s": 12.0}  # simulated seconds per run of --backend der-belt (set by main)
RUN_WALL: dict[str, float] = {}  # sweep name -> sum of the runs' own wall times [s]
SWEEP_CPU: dict[str, float] = {}  # sweep name -> CPU time of this process and its (reaped) workers [s]


def _cpu_now() -> float:
    """User + system CPU of this process and of its finished children (Dask nannies wait for their
    workers, so a closed local cluster's worker CPU is included) [s]."""
    import resource
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def timed_sweep(tmp: Path, name: str, n: int, cpu: float, backend: str, workers: int) -> float:
    from coilbench.sweep import ResultStore, run_sweep
    store = tmp / f"{name}.sqlite"
    c0 = _cpu_now()
    rep = run_sweep(_spec(name, n, cpu, backend), store, workers=workers, quiet=True)
    SWEEP_CPU[name] = _cpu_now() - c0
    if rep.status.value != "complete":
        raise SystemExit(f"benchmark sweep {name} did not complete: {rep.message}")
    with ResultStore(store) as st:
        RUN_WALL[name] = sum(r["wall_time_s"] or 0.0 for r in st.rows(name))
    return rep.wall_time_s


def timed_chain(tmp: Path, name: str, workers: int) -> float:
    """One hysteresis chain of 41 runs of ~0 CPU: each run waits for the previous one's result."""
    from coilbench.sweep import parse_spec, run_sweep
    spec = parse_spec(f'[sweep]\nname = "{name}"\nscene = "belt-meander"\nbackend = "sweep-toy"\n'
                      'mode = "hysteresis"\n[set]\n"run.duration" = 0.01\n[hysteresis]\nspeeds = [0.02]\n')
    rep = run_sweep(spec, tmp / f"{name}.sqlite", workers=workers, quiet=True)
    if rep.status.value != "complete":
        raise SystemExit(f"benchmark chain {name} did not complete: {rep.message}")
    return rep.wall_time_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=None, help="runs per sweep (default 16; 6 for der-belt)")
    ap.add_argument("--cpu", type=float, default=0.5, help="CPU seconds per run (sweep-toy)")
    ap.add_argument("--tiny", type=int, default=60,
                    help="runs of the overhead measurement (0: skip it and the hysteresis-chain measurement)")
    ap.add_argument("--backend", default="sweep-toy", choices=("sweep-toy", "der", "der-belt"))
    ap.add_argument("--belt-duration", type=float, default=12.0,
                    help="simulated seconds per belt-meander run [s] (der-belt only)")
    args = ap.parse_args(argv)
    if args.runs is None:
        args.runs = 6 if args.backend == "der-belt" else 16
    if args.tiny < 0:
        ap.error(f"--tiny: must be an integer >= 0 (runs of the overhead measurement), got {args.tiny}")
    if args.runs < 2:
        ap.error(f"--runs: must be an integer >= 2 (runs per sweep), got {args.runs}")
    if not (0 < args.belt_duration <= 120):
        ap.error(f"--belt-duration: must be in (0, 120] [s] of simulated time, got {args.belt_duration}")
    BELT_DURATION["s"] = args.belt_duration
    tmp = Path(tempfile.mkdtemp(prefix="sweep_bench_"))
    try:
        load0 = os.getloadavg()
        s1 = cluster_startup(1)
        s2 = cluster_startup(2)
        w0 = timed_sweep(tmp, "loop", args.runs, args.cpu, args.backend, 0)
        w1 = timed_sweep(tmp, "dask1", args.runs, args.cpu, args.backend, 1)
        w2 = timed_sweep(tmp, "dask2", args.runs, args.cpu, args.backend, 2)
        if args.tiny:
            t0 = timed_sweep(tmp, "tiny-loop", args.tiny, 1e-4, "sweep-toy", 0)
            t1 = timed_sweep(tmp, "tiny-dask1", args.tiny, 1e-4, "sweep-toy", 1)
            c0 = timed_chain(tmp, "chain-loop", 0)
            c1 = timed_chain(tmp, "chain-dask1", 1)
        load1 = os.getloadavg()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    r1, r2 = w1 - s1, w2 - s2
    what = (f"belt-meander DER runs of {args.belt_duration:g} s simulated" if args.backend == "der-belt"
            else f"{args.cpu:g} s CPU" if args.backend == "sweep-toy" else "cantilever DER runs")
    print(f"sweep benchmark: {args.runs} runs x {what} ({args.backend}); cores available "
          f"{len(os.sched_getaffinity(0))}; load average before {load0[0]:.2f}, after {load1[0]:.2f}")
    print(f"  cluster start-up            1 worker {s1:6.2f} s   2 workers {s2:6.2f} s")
    print(f"  plain loop (no Dask)        {w0:6.2f} s")
    print(f"  Dask, 1 worker              {w1:6.2f} s  ({r1:6.2f} s without start-up)")
    print(f"  Dask, 2 workers             {w2:6.2f} s  ({r2:6.2f} s without start-up)")
    print(f"  speed-up 2 vs 1 workers     {r1 / r2:5.2f}x without start-up, {w1 / w2:5.2f}x with (target >= 1.7x)")
    print(f"  runs in flight (sum of run wall times / sweep wall without start-up): 1 worker "
          f"{RUN_WALL['dask1'] / r1:4.2f}, 2 workers {RUN_WALL['dask2'] / r2:4.2f} (ideal 1 and 2); "
          f"mean run wall {RUN_WALL['dask1'] / args.runs:.2f} s (1 worker) vs {RUN_WALL['dask2'] / args.runs:.2f} s "
          f"(2 workers)" + (f" for {args.cpu:g} s of CPU each" if args.backend == "sweep-toy" else
                            f"; plain loop {RUN_WALL['loop'] / args.runs:.2f} s"))
    print(f"  CPU of the whole sweep (this process + workers, start-up included): loop {SWEEP_CPU['loop']:.1f} s, "
          f"1 worker {SWEEP_CPU['dask1']:.1f} s, 2 workers {SWEEP_CPU['dask2']:.1f} s; CPU/wall with 2 workers "
          f"{SWEEP_CPU['dask2'] / w2:.2f} (at most 2; below it the machine did not give the workers 2 cores)")
    if not args.tiny:
        return 0
    print(f"  overhead per run (Dask vs loop, {args.tiny} runs of ~0 CPU): "
          f"{1e3 * (t1 - s1 - t0) / args.tiny:6.1f} ms  (loop {1e3 * t0 / args.tiny:.1f} ms/run, "
          f"Dask {1e3 * (t1 - s1) / args.tiny:.1f} ms/run)")
    print(f"  hysteresis chain of 41 dependent runs: loop {c0:.2f} s, Dask 1 worker {c1 - s1:.2f} s without "
          f"start-up ({1e3 * (c1 - s1 - c0) / 41:.1f} ms extra per dependent run)")
    return 0


if __name__ == "__main__":
    _with_toy_backend()
    sys.exit(main())
