#!/usr/bin/env python3
"""Convergence in N of the whip's maximum tip speed, with the tip-speed history near the maximum.

    nice python tools/whip_tip_convergence.py [--out runs/whip-tip-convergence] [--only loop crack taper]

Parts:
  loop   the whip-loop preset (case I, the exact quasi-periodic loop: L = 80, gamma = 4, c = 0.5, 22 time
         units), N = 40 ... 1280, against the closed form (solvers.whip.seam_speed_max); also the seam-speed
         history error against solvers.whip.periodic_loop. About 10 s.
  crack  the whip-crack preset (case III, free tip, untapered), N = 100 ... 1600, run to 7 ms (the
         maximum is at 5.5 ms). About 1 min.
  taper  the same with the taper A = 0.95 (tip area 1/20 of the handle's), run to 6 ms (maximum at 4.1 ms).
         About 1 min.
Each free-tip part prints max tip speed, its time, the observed order from three successive N
(log2 |d1/d2|) and the samples of the tip speed around the maximum; OUT/results.json holds the numbers.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from solvers.whip import Numerics, PhysicalUnits, Rod, TravellingLoop, periodic_loop, seam_speed_max, simulate

U = PhysicalUnits(radius=0.01)


def _orders(vals):
    """log2(|m1 - m0| / |m2 - m1|) for each three successive values (ladder ratio 2)."""
    return [math.log2(abs(b - a) / abs(c - b)) if c != b and b != a else math.nan
            for a, b, c in zip(vals, vals[1:], vals[2:])]


def part_loop() -> dict:
    L, gam, c, s0, T = 80.0, 4.0, 0.5, 40.0, 22.0
    exact, t_ex = seam_speed_max(T, speed=c, gamma=gam, center=s0, period=L)
    rows = []
    for N in (40, 80, 160, 320, 640, 1280):
        r = simulate(rod=Rod(length=L), case="I", duration=T, initial=TravellingLoop(speed=c, gamma=gam, center=s0),
                     numerics=Numerics(n_segments=N), n_frames=0)
        ex = periodic_loop(np.zeros_like(r["t_half"]), r["t_half"], speed=c, gamma=gam, center=s0, period=L)
        hist = float(np.max(np.abs(r["tip_speed"] - np.hypot(ex["vx"], ex["vy"]))))
        rows.append({"N": N, "max_tip_speed": r.max_tip_speed, "max_sampled": float(r["tip_speed"].max()),
                     "t_max": r.time_of_max_tip_speed, "rel_error": abs(r.max_tip_speed - exact) / exact,
                     "history_error": hist})
    for i, row in enumerate(rows):
        row["order"] = math.log2(rows[i - 1]["rel_error"] / row["rel_error"]) if i else math.nan
        row["history_order"] = math.log2(rows[i - 1]["history_error"] / row["history_error"]) if i else math.nan
        print(f"  loop N={row['N']:5d}: max tip {row['max_tip_speed']:.7e} (exact {exact:.7e} at t = {t_ex:g}), "
              f"error {row['rel_error']:.2e}, order {row['order']:.2f}; half-level samples' max "
              f"{row['max_sampled']:.7e}; history error {row['history_error']:.2e} (order {row['history_order']:.2f})")
    return {"exact": exact, "t_exact": t_ex, "rows": rows}


def _free_tip(taper: float, seconds: float, Ns) -> dict:
    rows = []
    for N in Ns:
        t0 = time.perf_counter()
        r = simulate(rod=Rod(length=400.0, taper=taper), case="III", duration=U.to_scaled_time(seconds),
                     initial=TravellingLoop(speed=0.5, gamma=40.0, center=200.0), numerics=Numerics(n_segments=N),
                     n_frames=0)
        v, th = r["tip_speed"], r["t_half"]
        k = int(np.argmax(v))
        win = slice(max(k - 3, 0), k + 4)
        rows.append({"N": N, "status": r.status.value, "max_tip_speed": r.max_tip_speed,
                     "max_tip_m_s": float(U.to_m_s(r.max_tip_speed)), "t_max_ms": float(U.to_seconds(r.time_of_max_tip_speed)) * 1e3,
                     "energy_drift_rel": r.energy_drift_rel, "wall_s": time.perf_counter() - t0,
                     "near_max_t": th[win].tolist(), "near_max_v": v[win].tolist(),
                     # the width of the peak: time the tip speed spends above 90 % of its maximum
                     "width_90": float(np.sum(v > 0.9 * v.max()) * (th[1] - th[0]))})
    orders = _orders([r["max_tip_speed"] for r in rows])
    for i, row in enumerate(rows):
        row["order"] = orders[i - 2] if i >= 2 else math.nan
        print(f"  A={taper:g} N={row['N']:5d}: max tip {row['max_tip_speed']:.6f} c0 ({row['max_tip_m_s']:.2f} m/s) at "
              f"{row['t_max_ms']:.4f} ms, observed order {row['order']:.2f}, peak width (>90 %) {row['width_90']:.2f} "
              f"time units, drift {row['energy_drift_rel']:.1e}, {row['wall_s']:.1f} s")
        print("      samples near the max: " + ", ".join(f"{t:.2f}:{x:.5f}" for t, x in zip(row["near_max_t"], row["near_max_v"])))
    return {"taper": taper, "rows": rows}


PARTS = {"loop": part_loop,
         "crack": lambda: _free_tip(0.0, 0.007, (100, 200, 400, 800, 1600)),
         "taper": lambda: _free_tip(0.95, 0.006, (100, 200, 400, 800, 1600))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/whip-tip-convergence")
    ap.add_argument("--only", nargs="*", choices=list(PARTS))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    f = out / "results.json"
    results = json.loads(f.read_text()) if f.exists() else {}
    for name in args.only or PARTS:
        print(f"[{name}]")
        results[name] = PARTS[name]()
        tmp = f.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(results, indent=2, default=float) + "\n")
        tmp.replace(f)
    print(f"written {f}")


if __name__ == "__main__":
    main()
