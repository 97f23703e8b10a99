#!/usr/bin/env python3
"""Belt benchmark for the DER backend: time per step against deposited length, wall time, peak memory.

Runs a belt preset (default belt-meander) until `--lgb` gravito-bending lengths are deposited and
reports, per deposited-length bin, the mean wall time per step and the active node count; the total
wall time against simulated time; and the peak traced memory (tracemalloc) at the end, next to the
size of the stored trace. With --twice it repeats at half dl and half dt.

    nice python tools/der_bench_belt.py --lgb 40 [--preset belt-meander] [--twice] [--no-twist]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coilbench.backends.der import belt_params  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from solvers.der.belt import BeltSimulation  # noqa: E402


def bench(preset, lgb_dep, overrides, memory=False):
    sc = load_scene(preset, overrides)
    mat, bp = belt_params(sc)
    sim = BeltSimulation(mat, bp)
    lgb = sim.lgb
    target = lgb_dep * lgb
    if memory:
        tracemalloc.start()
    rows = []
    t_wall0 = time.perf_counter()
    t_chunk = t_wall0
    steps_chunk = 0
    next_mark = lgb
    while sim.deposited * bp.dl < target:
        ok, msg = sim.advance()
        if not ok:
            print("diverged:", msg)
            break
        steps_chunk += 1
        if sim.deposited * bp.dl >= next_mark:
            now = time.perf_counter()
            rows.append({"deposited_lgb": sim.deposited * bp.dl / lgb, "s_per_step": (now - t_chunk) / steps_chunk,
                         "n_active": sim.rod.n_nodes, "t": sim.t})
            t_chunk, steps_chunk = now, 0
            next_mark += lgb
    wall = time.perf_counter() - t_wall0
    peak = None
    if memory:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return {"preset": preset, "overrides": overrides, "dl": bp.dl, "dt": bp.dt, "dl_over_lgb": bp.dl / lgb,
            "wall_s": wall, "sim_time_s": sim.t, "steps": sim.steps, "wall_over_real": wall / sim.t,
            "n_active_max": sim.n_active_max, "trace_points": len(sim.trace), "peak_traced_bytes": peak,
            "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="belt-meander")
    ap.add_argument("--lgb", type=float, default=40.0)
    ap.add_argument("--twice", action="store_true", help="also at half dl and half dt")
    ap.add_argument("--no-twist", action="store_true")
    ap.add_argument("--memory", action="store_true", help="trace peak memory (slower)")
    ap.add_argument("--out", default="runs/der_bench_belt.json")
    a = ap.parse_args(argv)
    ov = {"run.twist": False} if a.no_twist else {}
    res = [bench(a.preset, a.lgb, ov, memory=a.memory)]
    if a.twice:
        sc = load_scene(a.preset)
        res.append(bench(a.preset, a.lgb, {**ov, "numerics.dl": 0.5 * sc["numerics.dl"],
                                           "numerics.dt": 0.5 * sc["numerics.dt"]}, memory=a.memory))
    for r in res:
        sp = np.array([x["s_per_step"] for x in r["rows"]])
        dep = np.array([x["deposited_lgb"] for x in r["rows"]])
        late = sp[dep >= 10] if np.any(dep >= 10) else sp
        flat = float(late.max() / late.min()) if late.size > 1 else None
        print(f"{r['preset']} dl/L_gb = {r['dl_over_lgb']:.3f}, dt = {r['dt']:g} s: {r['wall_s']:.1f} s wall for "
              f"{r['sim_time_s']:.1f} s simulated ({r['wall_over_real']:.2f} x real time), {r['steps']} steps, "
              f"n_active_max = {r['n_active_max']}, trace points = {r['trace_points']}, "
              f"peak traced memory = {r['peak_traced_bytes']}; "
              f"time per step max/min over deposited >= 10 L_gb: {flat}")
        for x in r["rows"][:: max(1, len(r["rows"]) // 10)]:
            print(f"   {x['deposited_lgb']:6.1f} L_gb  {1e3 * x['s_per_step']:7.2f} ms/step  {x['n_active']} active nodes")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
