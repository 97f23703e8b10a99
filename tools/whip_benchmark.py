#!/usr/bin/env python3
"""Benchmark of the whip solver: the whip-crack preset at N = 800 over 0.02 s, and wall time against N.

    nice python tools/whip_benchmark.py [--out runs/whip-benchmark] [--quick]

Prints a table and writes OUT/benchmark.json. Ratios are measured side by side in one run (the
machine is shared, absolute times vary). Per step the scheme is O(N): one banded Newton solve per
iteration, 2-3 iterations; at a fixed physical time the number of steps also grows like N
(tau = nu L/N), so a whole run costs O(N^2).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from coilbench.benchmarking import warm_numba
from solvers.whip import Numerics, PhysicalUnits, Rod, TravellingLoop, simulate


def crack(N: int, seconds: float, *, use_numba: bool = True):
    u = PhysicalUnits(radius=0.01)
    import solvers.whip.scheme as S
    orig = S.newton_step
    if not use_numba:
        S.newton_step = lambda *a, **k: orig(*a, **{**k, "use_numba": False})
    try:
        t0 = time.perf_counter()
        run = simulate(rod=Rod(length=u.to_scaled_length(2.0)), case="III", duration=u.to_scaled_time(seconds),
                       initial=TravellingLoop(speed=0.5, gamma=u.to_scaled_length(0.2), center=u.to_scaled_length(1.0)),
                       numerics=Numerics(n_segments=N), n_frames=0)
        wall = time.perf_counter() - t0
    finally:
        S.newton_step = orig
    return run, wall, u


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/whip-benchmark")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke test of this script)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warm_numba("whip")
    res: dict = {}
    N_full = 200 if args.quick else 800
    run, wall, u = crack(N_full, 0.02)
    res["whip_crack"] = {
        "N": N_full, "physical_time_s": 0.02, "steps": run.steps, "wall_s": wall,
        "wall_per_step_ms": 1e3 * wall / run.steps, "newton_iterations_mean": float(np.mean(run["newton_iterations"])),
        "status": run.status.value, "energy_drift_rel": run.energy_drift_rel, "angmom_drift_rel": run.angmom_drift_rel,
        "max_tip_speed": run.max_tip_speed, "sigma": run.max_tip_speed / (2 * 0.5),
        "max_tip_speed_m_s": float(u.to_m_s(run.max_tip_speed)),
        "time_of_max_tip_speed_s": float(u.to_seconds(run.time_of_max_tip_speed)),
    }
    print("whip-crack:", json.dumps(res["whip_crack"], indent=1))
    # wall time against N at a fixed physical time (shorter: 5 ms)
    Ns = [100, 200, 400] if args.quick else [100, 200, 400, 800, 1600]
    rows = []
    for N in Ns:
        run, wall, _ = crack(N, 0.005)
        rows.append({"N": N, "steps": run.steps, "wall_s": wall, "per_step_ms": 1e3 * wall / run.steps,
                     "newton_iterations_mean": float(np.mean(run["newton_iterations"])),
                     "max_tip_speed": run.max_tip_speed})
        print(f"N = {N:5d}: {run.steps:5d} steps, {wall:7.2f} s, {rows[-1]['per_step_ms']:.3f} ms/step, "
              f"{rows[-1]['newton_iterations_mean']:.2f} Newton it/step")
    n, w, ps = (np.array([r[k] for r in rows], dtype=float) for k in ("N", "wall_s", "per_step_ms"))
    res["scaling"] = {"rows": rows, "exponent_wall_vs_N": float(np.polyfit(np.log(n), np.log(w), 1)[0]),
                      "exponent_per_step_vs_N": float(np.polyfit(np.log(n[1:]), np.log(ps[1:]), 1)[0])}
    print(f"wall ~ N^{res['scaling']['exponent_wall_vs_N']:.2f}, per step ~ N^{res['scaling']['exponent_per_step_vs_N']:.2f}")
    # numba kernel against the NumPy reference assembly, same run
    Nn = 200 if args.quick else 400
    _, w_nb, _ = crack(Nn, 0.005)
    _, w_np, _ = crack(Nn, 0.005, use_numba=False)
    res["numba_vs_numpy"] = {"N": Nn, "wall_numba_s": w_nb, "wall_numpy_s": w_np, "speedup": w_np / w_nb}
    print(f"assembly: numba {w_nb:.2f} s vs NumPy {w_np:.2f} s at N = {Nn} (x{w_np / w_nb:.2f})")
    (out / "benchmark.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"written {out / 'benchmark.json'}")


if __name__ == "__main__":
    main()
