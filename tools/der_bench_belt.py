#!/usr/bin/env python3
"""Belt benchmark for the DER backend: wall/CPU time, time per step against deposited
length, peak memory, and the speed-up against another checkout (the committed "before" version).

Every measurement runs in its own subprocess (``--worker``) that imports ``solvers`` / ``coilbench`` from
the checkout given by ``--root`` (default: this one), so two versions can be timed side by side in one
run of this script. Each worker first compiles/loads the numba kernels with a few throw-away steps, then
times a fresh simulation. CPU time (process time) is reported beside wall time: on a shared machine it is
the fairer measure of the code's own cost.

    # before vs after on the default preset to 40 L_gb, and the twice-resolution run (dl/2, dt/2)
    git worktree add /tmp/der_old HEAD       # the committed version (does not touch the main checkout)
    nice -n 10 python tools/der_bench_belt.py compare --old /tmp/der_old --lgb 40 [--rounds 5] [--twice] [--twice-old]
    git worktree remove /tmp/der_old
    # time per step against deposited length (also relative to a fixed reference workload timed beside
    # it, which takes the machine's varying speed out), and resident memory, in one long run
    nice -n 10 python tools/der_bench_belt.py long --lgb 500
    # resolution check: coilbench.analysis.trace_analysis (last 40 L_gb) at several (dl, dt), relative to the first
    nice -n 10 python tools/der_bench_belt.py resolution --lgb 100 --levels 5e-3:1e-2,2.5e-3:1e-2,5e-3:5e-3
    # one run (any preset / overrides)
    nice -n 10 python tools/der_bench_belt.py run --lgb 40 --set numerics.dl=2.5e-3 --set numerics.dt=5e-3
    # numba compile time a fresh clone pays on its first DER run (empty cache), this checkout [and another]
    nice -n 10 python tools/der_bench_belt.py compile [--old /tmp/der_old]

compare --rounds N runs each version N times in one serving worker per version, alternating which goes first, and
prints each round's CPU speed-up, their median and the ratio of the fastest runs (on a loaded machine the median
of interleaved rounds is steadier than one pair). compare also analyses both deposited traces with this checkout's coilbench.analysis.trace_analysis and prints A
and lambda (amplitude_bar, wavelength_bar) before and after. "Newton it/step" counts what each version's
StepReport.iterations counts (residual evaluations up to 78d8c92, Newton updates after).

Output: a table on stdout and JSON in --out (default runs/der_bench_belt_MODE.json).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent


def _rss_bytes() -> int:
    """Current resident set size [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


PROBE_AT_LGB = 5.0   # the probe's state is the run's own state when it first has this much deposited [L_gb]


def _probe(mat, bp, state, n_steps):
    """CPU time per step [ms] of a fixed reference workload: ``n_steps`` steps continued from one saved state
    (always the same state, hence always the same work). Timed beside the run, it measures the machine's
    speed at that moment; the run's time per step divided by it is the code's cost, free of the load."""
    from solvers.der.belt import BeltSimulation
    sim = BeltSimulation.from_state(mat, bp, state)
    c0 = time.process_time()
    for _ in range(n_steps):
        sim.advance()
    return 1e3 * (time.process_time() - c0) / n_steps


def warmed_belt_simulation(preset, overrides):
    """(scene, material, belt params, BeltSimulation) of a DER belt preset with overrides, after 20 steps of a
    throwaway copy (numba compile / cache load), so that timing the returned simulation times the steps only.
    Imports from the checkout first on the import path (the worker's, see run_worker), hence written here and
    not taken from coilbench.benchmarking, which an older checkout may lack."""
    from coilbench.backends.der import belt_params
    from coilbench.scene import load_scene
    from solvers.der.belt import BeltSimulation

    sc = load_scene(preset, overrides)
    mat, bp = belt_params(sc)
    warm = BeltSimulation(mat, bp)
    for _ in range(20):
        warm.advance()
    del warm
    return sc, mat, bp, BeltSimulation(mat, bp)


def _worker(root, preset, lgb_dep, overrides, record_every_lgb, trace_out=None, probe_steps=0):
    ww, cw = time.perf_counter(), time.process_time()
    _, mat, bp, sim = warmed_belt_simulation(preset, overrides)
    warm_wall, warm_cpu = time.perf_counter() - ww, time.process_time() - cw
    lgb = sim.lgb
    target = lgb_dep * lgb
    rows = []
    rss0 = _rss_bytes()
    w0, c0 = time.perf_counter(), time.process_time()
    w_last, c_last, s_last = w0, c0, 0
    next_mark = record_every_lgb * lgb
    status = "ok"
    probe_state, probe_wall, probe_cpu = None, 0.0, 0.0   # time spent in probes, excluded from the totals
    while sim.deposited * bp.dl < target:
        ok, msg = sim.advance()
        if not ok:
            status = f"diverged: {msg}"
            break
        if sim.deposited * bp.dl >= next_mark:
            w, c = time.perf_counter(), time.process_time()
            n = sim.steps - s_last
            probe_ms = None
            if probe_steps:
                if probe_state is None and sim.deposited * bp.dl >= PROBE_AT_LGB * lgb:
                    probe_state = sim.state_dict()
                if probe_state is not None:
                    pw, pc = time.perf_counter(), time.process_time()
                    probe_ms = _probe(mat, bp, probe_state, probe_steps)
                    probe_wall += time.perf_counter() - pw
                    probe_cpu += time.process_time() - pc
            rows.append({"probe_cpu_ms_per_step": probe_ms,
                         "deposited_lgb": sim.deposited * bp.dl / lgb, "t": sim.t, "steps": sim.steps,
                         "wall_ms_per_step": 1e3 * (w - w_last) / n, "cpu_ms_per_step": 1e3 * (c - c_last) / n,
                         "n_active": sim.rod.n_nodes, "rss_bytes": _rss_bytes(), "trace_points": len(sim.trace),
                         "newton_iterations": sim.newton_iterations, "corrector_steps": sim.corrector_steps})
            w_last, c_last, s_last = time.perf_counter(), time.process_time(), sim.steps  # probe not counted
            next_mark += record_every_lgb * lgb
    wall, cpu = time.perf_counter() - w0 - probe_wall, time.process_time() - c0 - probe_cpu
    if trace_out:
        np.save(trace_out, sim.trace_array())
    return {"root": str(root), "preset": preset, "overrides": overrides, "status": status, "dl": bp.dl,
            "dt": bp.dt, "dl_over_lgb": bp.dl / lgb, "lgb_m": lgb, "deposited_lgb": sim.deposited * bp.dl / lgb,
            "wall_s": wall, "cpu_s": cpu, "sim_time_s": sim.t, "steps": sim.steps,
            "wall_over_real": wall / sim.t, "cpu_over_real": cpu / sim.t,
            "wall_ms_per_step": 1e3 * wall / max(sim.steps, 1), "cpu_ms_per_step": 1e3 * cpu / max(sim.steps, 1),
            "n_active_max": sim.n_active_max, "trace_points": len(sim.trace),
            "newton_iterations": sim.newton_iterations, "corrector_steps": sim.corrector_steps,
            "rss_start_bytes": rss0, "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
            "warmup_wall_s": warm_wall, "warmup_cpu_s": warm_cpu, "rows": rows}


def _worker_env(root, numba_cache=None):
    """The environment of a worker with the code of checkout root: one thread, root first on the import path."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1",  # one core, as the targets say
           "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}  # root's code
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    return env


def _job(root, preset, lgb, overrides, every=1.0, trace_out=None, probe_steps=0):
    return {"root": str(root), "preset": preset, "lgb": lgb, "overrides": overrides, "every": every,
            "trace_out": None if trace_out is None else str(trace_out), "probe_steps": probe_steps}


def _run_job(a):
    return _worker(a["root"], a["preset"], a["lgb"], a["overrides"], a["every"], a.get("trace_out"),
                   a.get("probe_steps", 0))


def run_worker(root, preset, lgb, overrides, every=1.0, trace_out=None, probe_steps=0, numba_cache=None):
    """Run one measurement in a subprocess with the code of checkout root; returns its result dict. numba_cache:
    the worker's NUMBA_CACHE_DIR (default: the usual one)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker",
           json.dumps(_job(root, preset, lgb, overrides, every, trace_out, probe_steps))]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=str(root),
                         env=_worker_env(root, numba_cache))
    return json.loads(out.stdout.strip().splitlines()[-1])


_RESULT = "RESULT "  # prefix of a serving worker's result lines


class ServingWorker:
    """A worker subprocess with the code of checkout root that runs one measurement per request and stays alive
    between requests, so that the runs of two versions can alternate (compare --rounds) without a start-up each."""

    def __init__(self, root):
        self.root = Path(root).resolve()
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--serve"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, cwd=str(self.root), env=_worker_env(self.root))

    def run(self, preset, lgb, overrides, every=1.0, trace_out=None):
        self.proc.stdin.write(json.dumps(_job(self.root, preset, lgb, overrides, every, trace_out)) + "\n")
        self.proc.stdin.flush()
        for line in self.proc.stdout:
            if line.startswith(_RESULT):
                return json.loads(line[len(_RESULT):])
        raise RuntimeError(f"worker for {self.root} ended without a result (exit code {self.proc.wait()})")

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def _line(r, label):
    return (f"{label:>6}: {r['preset']} dl/L_gb = {r['dl_over_lgb']:.3f}, dt = {r['dt']:g} s -> "
            f"{r['deposited_lgb']:.1f} L_gb: wall {r['wall_s']:7.1f} s, CPU {r['cpu_s']:7.1f} s for "
            f"{r['sim_time_s']:.1f} s simulated (wall {r['wall_over_real']:.3f} x real time, CPU "
            f"{r['cpu_over_real']:.3f} x); {r['steps']} steps, {r['cpu_ms_per_step']:.2f} ms CPU/step, "
            f"n_active_max {r['n_active_max']}, {r['newton_iterations'] / r['steps']:.2f} Newton it/step, "
            f"status {r['status']}")


def _parse_sets(sets):
    ov = {}
    for s in sets or []:
        k, v = s.split("=", 1)
        try:
            ov[k] = json.loads(v)
        except json.JSONDecodeError:
            ov[k] = v
    return ov


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        print(json.dumps(_run_job(json.loads(argv[1]))))
        return
    if argv and argv[0] == "--serve":  # ServingWorker: one job per line on stdin, one result line each
        for line in sys.stdin:
            print(_RESULT + json.dumps(_run_job(json.loads(line))), flush=True)
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=["compare", "long", "run", "resolution", "compile"])
    ap.add_argument("--levels", default="5e-3:1e-2,2.5e-3:1e-2,5e-3:5e-3",
                    help="resolution: comma-separated dl:dt pairs [m:s]; the first is the base")
    ap.add_argument("--preset", default="belt-meander")
    ap.add_argument("--lgb", type=float, default=40.0, help="deposited length to reach [L_gb]")
    ap.add_argument("--old", help="checkout of the 'before' version (compare), e.g. a git worktree of HEAD")
    ap.add_argument("--rounds", type=int, default=1,
                    help="compare: runs of each version, alternating which goes first (1: after, then before)")
    ap.add_argument("--twice", action="store_true", help="compare: also this checkout at dl/2, dt/2")
    ap.add_argument("--twice-old", action="store_true", help="compare: also the old checkout at dl/2, dt/2")
    ap.add_argument("--set", action="append", help="scene override KEY=VALUE (repeatable)")
    ap.add_argument("--probe-steps", type=int, default=50,
                    help="long: steps of the fixed reference workload timed at every record (0: none)")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    ov = _parse_sets(a.set)
    out_path = Path(a.out or f"runs/der_bench_belt_{a.mode}.json")
    result = {"mode": a.mode}
    if a.mode == "run":
        r = run_worker(HERE, a.preset, a.lgb, ov)
        print(_line(r, "this"))
        result["run"] = r
    elif a.mode == "compile":
        # what a fresh clone pays on its first DER run: the warm-up (20 steps) with an empty numba cache
        import tempfile
        roots = [("this", HERE)] + ([("old", Path(a.old).resolve())] if a.old else [])
        result["compile"] = {}
        for label, root in roots:
            with tempfile.TemporaryDirectory(prefix="der_bench_numba_") as cache:
                r = run_worker(root, a.preset, 1.0, ov, numba_cache=cache)
            print(f"{label:>6}: first {a.preset} steps with an empty numba cache: CPU {r['warmup_cpu_s']:.1f} s, "
                  f"wall {r['warmup_wall_s']:.1f} s ({root})", flush=True)
            result["compile"][label] = {"root": str(root), "cpu_s": r["warmup_cpu_s"], "wall_s": r["warmup_wall_s"]}
    elif a.mode == "compare":
        if not a.old:
            ap.error("compare needs --old CHECKOUT (e.g. git worktree add /tmp/der_old HEAD)")
        out_path.parent.mkdir(parents=True, exist_ok=True)
        traces = {k: out_path.with_name(f"{out_path.stem}_{k}_trace.npy").resolve() for k in ("after", "before")}
        # one serving worker per version; the rounds alternate which version runs first (after, before; then
        # before, after; ...), so that a load that changes during a round does not favour one side
        workers = {"after": ServingWorker(HERE), "before": ServingWorker(a.old)}
        runs = {"after": [], "before": []}
        ratios = []
        try:
            for r in range(a.rounds):
                for k in (("after", "before") if r % 2 == 0 else ("before", "after")):
                    runs[k].append(workers[k].run(a.preset, a.lgb, ov, trace_out=traces[k] if r == 0 else None))
                    print(_line(runs[k][-1], k), flush=True)
                ratios.append(runs["before"][-1]["cpu_s"] / runs["after"][-1]["cpu_s"])
                if a.rounds > 1:
                    print(f"round {r + 1}: CPU speed-up {ratios[-1]:.3f}x", flush=True)
        finally:
            for w in workers.values():
                w.close()
        new, old = runs["after"][0], runs["before"][0]
        same = (old["steps"] == new["steps"] and old["newton_iterations"] == new["newton_iterations"]
                and old["trace_points"] == new["trace_points"])
        print(f"speed-up before/after: wall {old['wall_s'] / new['wall_s']:.2f}x, CPU {old['cpu_s'] / new['cpu_s']:.2f}x;"
              f" same steps, Newton iterations and trace length: {same}")
        result.update(after=new, before=old, speedup_wall=old["wall_s"] / new["wall_s"],
                      speedup_cpu=old["cpu_s"] / new["cpu_s"], same_counts=same)
        if a.rounds > 1:
            best = {k: min(x["cpu_s"] for x in v) for k, v in runs.items()}
            print(f"over {a.rounds} rounds: CPU speed-up median {np.median(ratios):.3f}x (min {min(ratios):.3f}x, max "
                  f"{max(ratios):.3f}x); fastest before / fastest after {best['before'] / best['after']:.3f}x "
                  f"({1e3 * best['before'] / old['steps']:.3f} / {1e3 * best['after'] / new['steps']:.3f} ms CPU/step)")
            result.update(rounds=runs, round_speedups_cpu=ratios, speedup_cpu_median=float(np.median(ratios)),
                          speedup_cpu_fastest=best["before"] / best["after"])
        # both traces analysed by this checkout's one trace analysis (the run's own metrics)
        from coilbench.analysis import trace_analysis
        metrics = {k: trace_analysis(np.load(v), new["lgb_m"]) for k, v in traces.items()}
        for key in ("amplitude_bar", "wavelength_bar"):
            b, f = metrics["before"].get(key), metrics["after"].get(key)
            diff = f"{100 * (f / b - 1):+.2f} %" if (b and f is not None) else "n/a"
            print(f"{key}: before {b}, after {f} ({diff})")
        print(f"pattern: before {metrics['before'].get('pattern')}, after {metrics['after'].get('pattern')}")
        result["metrics"] = {k: {m: v.get(m) for m in ("amplitude_bar", "wavelength_bar", "pattern")}
                             for k, v in metrics.items()}
        if a.twice or a.twice_old:
            from coilbench.scene import load_scene  # this checkout's scene defaults
            sc = load_scene(a.preset, ov)
            ov2 = {**ov, "numerics.dl": 0.5 * sc["numerics.dl"], "numerics.dt": 0.5 * sc["numerics.dt"]}
            if a.twice:
                r2 = run_worker(HERE, a.preset, a.lgb, ov2)
                print(_line(r2, "after"), flush=True)
                result["twice_after"] = r2
            if a.twice_old:
                r2o = run_worker(Path(a.old).resolve(), a.preset, a.lgb, ov2)
                print(_line(r2o, "before"), flush=True)
                result["twice_before"] = r2o
    elif a.mode == "resolution":
        from coilbench.analysis import trace_analysis
        rows = []
        for lev in a.levels.split(","):
            dl, dt = (float(v) for v in lev.split(":"))
            tr_path = out_path.with_name(f"{out_path.stem}_dl{dl:g}_dt{dt:g}_trace.npy")
            out_path.parent.mkdir(parents=True, exist_ok=True)
            r = run_worker(HERE, a.preset, a.lgb, {**ov, "numerics.dl": dl, "numerics.dt": dt}, every=10.0,
                           trace_out=tr_path)
            steady_from = max(0.0, 1.0 - 40.0 / r["deposited_lgb"])  # the last 40 L_gb
            m = trace_analysis(np.load(tr_path), r["lgb_m"], steady_from=steady_from)
            r["meander"] = {k: m.get(k) for k in ("amplitude_bar", "wavelength_bar", "pattern")}
            rows.append(r)
            print(_line(r, "level"), flush=True)
            print(f"        trace_analysis (last 40 L_gb): A/L_gb = {m['amplitude_bar']}, lambda/L_gb = "
                  f"{m['wavelength_bar']}, pattern {m['pattern']}", flush=True)
        base = rows[0]["meander"]
        for r in rows[1:]:
            m = r["meander"]
            if base["amplitude_bar"] and m["amplitude_bar"]:
                print(f"dl = {r['dl']:g}, dt = {r['dt']:g} against dl = {rows[0]['dl']:g}, dt = {rows[0]['dt']:g}: "
                      f"amplitude {100 * (m['amplitude_bar'] / base['amplitude_bar'] - 1):+.2f} %, wavelength "
                      f"{100 * (m['wavelength_bar'] / base['wavelength_bar'] - 1):+.2f} %, CPU "
                      f"{r['cpu_s'] / rows[0]['cpu_s']:.2f}x")
        result["levels"] = rows
    else:  # long
        r = run_worker(HERE, a.preset, a.lgb, ov, probe_steps=a.probe_steps)
        print(_line(r, "this"))
        rows = r["rows"]
        dep = np.array([x["deposited_lgb"] for x in rows])
        cpu = np.array([x["cpu_ms_per_step"] for x in rows])
        wall = np.array([x["wall_ms_per_step"] for x in rows])
        rss = np.array([x["rss_bytes"] for x in rows], float)
        its = np.array([x["newton_iterations"] for x in rows], float)
        stp = np.array([x["steps"] for x in rows], float)
        prb = np.array([np.nan if x.get("probe_cpu_ms_per_step") is None else x["probe_cpu_ms_per_step"]
                        for x in rows], float)
        print(" deposited [L_gb]   CPU ms/step  wall ms/step  active nodes   RSS [MB]  Newton it/step  "
              "probe ms/step  CPU/probe  (10 L_gb bins)")
        bins = []
        for lo in np.arange(0.0, dep.max() if dep.size else 0.0, 10.0):
            m = (dep > lo) & (dep <= lo + 10.0)
            if not np.any(m):
                continue
            b = {"lo": lo, "hi": lo + 10, "cpu_ms": float(cpu[m].mean()), "wall_ms": float(wall[m].mean()),
                 "n_active": float(np.mean([x["n_active"] for x, k in zip(rows, m) if k])),
                 "rss_mb": float(rss[m].max() / 2 ** 20)}
            k = np.flatnonzero(m)
            i0 = k[0] - 1
            b["newton_it_per_step"] = float((its[k[-1]] - (its[i0] if i0 >= 0 else 0.0))
                                            / (stp[k[-1]] - (stp[i0] if i0 >= 0 else 0.0)))
            ok = m & np.isfinite(prb)
            b["probe_ms"] = float(prb[ok].mean()) if np.any(ok) else None
            b["cpu_over_probe"] = float(np.mean(cpu[ok] / prb[ok])) if np.any(ok) else None
            bins.append(b)
            extra = "" if b["probe_ms"] is None else f"  {b['probe_ms']:12.2f}  {b['cpu_over_probe']:9.3f}"
            print(f"   {lo:5.0f}-{lo + 10:<5.0f}   {b['cpu_ms']:10.2f}  {b['wall_ms']:11.2f}  {b['n_active']:11.1f}"
                  f"  {b['rss_mb']:9.1f}  {b['newton_it_per_step']:10.3f}{extra}")
        sel = [b for b in bins if b["lo"] >= 10 and b["hi"] <= 200]
        if len(sel) > 1:
            c = np.array([b["cpu_ms"] for b in sel])
            wv = np.array([b["wall_ms"] for b in sel])
            print(f"time per step over 10-200 L_gb (10 L_gb bins): CPU max/min = {c.max() / c.min():.3f}, "
                  f"wall max/min = {wv.max() / wv.min():.3f} (target: flat within 20 %, i.e. <= 1.2)")
            nit = np.array([b["newton_it_per_step"] for b in sel])
            print(f"work per step over 10-200 L_gb: Newton iterations per step max/min = {nit.max() / nit.min():.3f}, "
                  f"active nodes max/min = {max(b['n_active'] for b in sel) / min(b['n_active'] for b in sel):.3f}")
            result["flat_cpu_max_over_min"] = float(c.max() / c.min())
            norm = np.array([b["cpu_over_probe"] for b in sel if b["cpu_over_probe"] is not None])
            if norm.size > 1:
                print(f"time per step relative to the fixed reference workload timed beside it (the machine's speed "
                      f"at that moment): max/min = {norm.max() / norm.min():.3f} (target <= 1.2)")
                result["flat_cpu_over_probe_max_over_min"] = float(norm.max() / norm.min())
            result["flat_wall_max_over_min"] = float(wv.max() / wv.min())
        if dep.size > 2:
            late = dep >= 0.2 * dep.max()
            slope = float(np.polyfit(dep[late], rss[late], 1)[0]) if np.sum(late) > 2 else float("nan")
            print(f"RSS: start {r['rss_start_bytes'] / 2 ** 20:.1f} MB, end {rss[-1] / 2 ** 20:.1f} MB, peak "
                  f"{r['peak_rss_bytes'] / 2 ** 20:.1f} MB; growth over the last 80 % of the run "
                  f"{slope / 1024:.2f} kB per L_gb deposited (the trace stores {r['trace_points']} points, "
                  f"{r['trace_points'] / r['deposited_lgb']:.1f} per L_gb; as a list of (2,) float64 arrays about "
                  f"{r['trace_points'] / r['deposited_lgb'] * 128 / 1024:.2f} kB per L_gb)")
            result["rss_growth_bytes_per_lgb"] = slope
        result["bins"] = bins
        result["run"] = r
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=1))
    print(f"written {out_path}")


if __name__ == "__main__":
    main()
