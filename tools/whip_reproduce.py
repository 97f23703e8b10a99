#!/usr/bin/env python3
"""Full-size reproductions of the thesis's whip results (ch. 4.4-4.5), with numbers and figures.

    nice python tools/whip_reproduce.py [--out runs/whip-reproduce] [--only NAME ...]

Parts (names for --only): loop (case I exact loop: convergence and energy), taper (Figs. 4.6-4.9:
loop speed against (4.44), thinning and thickening rods), tapers (Fig. 4.13: sigma against A in
case III), tension (Fig. 4.10: case II max tip speed against the handle tension), swivel (case IV
against III; angular-momentum drift against N), crack (Figs. 4.14/4.17 at N = 800 through the
backend's figure code; also case II with the loop started at 3/4 of the rod and 7.6 kN, the set-up
of Figs. 4.12/4.17). Convergence in N of the maximum tip speed, with the tip speed near the maximum:
tip_loop (the whip-loop preset, N = 40 ... 1280, against its closed form seam_speed_max; also the
seam-speed history against periodic_loop; 10 s), tip_crack (whip-crack, case III, N = 100 ... 1600 to
7 ms; 1 min), tip_taper (the same with A = 0.95, to 6 ms; 1 min); each prints the observed order from
three successive N (log2 |d1/d2|). Writes OUT/results.json and PNGs; prints each number beside the
thesis value.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from solvers.whip import (Numerics, PhysicalUnits, Rod, TravellingLoop, loop_energy, periodic_loop, seam_speed_max,
                          simulate, speed_fixed_height, stopping_delta)

U = PhysicalUnits(radius=0.01)
L = 400.0
WHIP_LOOP = TravellingLoop(speed=0.5, gamma=40.0, center=200.0)


def part_loop(out: Path) -> dict:
    c, gam, Ld, s0 = 0.5, 4.0, 120.0, 55.0
    H = loop_energy(c, gam)
    rows, prev = [], None
    for N in (120, 240, 480, 960):
        r = simulate(rod=Rod(length=Ld), case="I", duration=20.0, initial=TravellingLoop(speed=c, gamma=gam, center=s0),
                     numerics=Numerics(n_segments=N), n_frames=0)
        ex = periodic_loop(r.grid.s_edges, r["t"][-1], speed=c, gamma=gam, center=s0, period=Ld)["phi"]
        err = float(np.max(np.abs(r.theta - ex)))
        rows.append({"N": N, "h_over_gamma": Ld / N / gam, "profile_err_rad": err,
                     "order": None if prev is None else math.log2(prev / err),
                     "energy_vs_4_28_rel": abs(r["energy"][0] - H) / H, "energy_drift_rel": r.energy_drift_rel,
                     "loop_speed": float(np.polyfit(r["t"], r["loop_s"], 1)[0])})
        prev = err
        print(f"  loop N={N}: profile err {err:.3e} rad, E vs (4.28) {rows[-1]['energy_vs_4_28_rel']:.2e}, "
              f"drift {r.energy_drift_rel:.1e} (thesis < 8e-5), c = {rows[-1]['loop_speed']:.6f} (exact 0.5)")
    return {"rows": rows}


def _speed_curve(run, k=20):
    t, ls, dl = run["t"], run["loop_s"], run["loop_delta"]
    v = (ls[2 * k:] - ls[:-2 * k]) / (t[2 * k:] - t[:-2 * k])
    return t[k:-k], v, dl[k:-k]


def part_taper(out: Path) -> dict:
    from coilbench.plots_whip import plot_loop_speed
    c, gam = 0.5, 4.0
    H = loop_energy(c, gam)
    res = {}
    s0, ell = 50.0, 200.0
    r = simulate(rod=Rod(length=160.0, delta=lambda s: 1 - (s - s0) / ell), case="I", duration=120.0,
                 initial=TravellingLoop(speed=c, gamma=gam, center=s0), numerics=Numerics(n_segments=640), n_frames=0)
    t, v, d = _speed_curve(r)
    pred = speed_fixed_height(d, H, gam)
    m = t > 10
    res["thinning"] = {"delta_range": [float(d.max()), float(d.min())], "max_rel_dev_from_4_44": float(np.max(np.abs(v - pred)[m] / pred[m])),
                       "height_change_rel": float(r["loop_height"][-1] / r["loop_height"][0] - 1), "energy_drift_rel": r.energy_drift_rel}
    dd = np.linspace(d.min(), 1.0, 100)
    plot_loop_speed(out / "whip_taper_thinning.png", delta=d, speed=v, delta_curve=dd,
                    speed_curve=speed_fixed_height(dd, H, gam), t=t,
                    title="case I, delta = 1 - (s - s0)/200, c_i = 0.5, gamma = 4 (Fig. 4.7)")
    print(f"  thinning: max |c - (4.44)|/(4.44) = {res['thinning']['max_rel_dev_from_4_44']:.4f} (thesis: 'almost identical')")
    s0, ell = 40.0, 60.0
    r = simulate(rod=Rod(length=160.0, delta=lambda s: 1 + (s - s0) / ell), case="I", duration=700.0,
                 initial=TravellingLoop(speed=c, gamma=gam, center=s0), numerics=Numerics(n_segments=640), n_frames=0)
    ls = r["loop_s"]
    i = int(np.nanargmax(ls))
    ds = stopping_delta(H, gam)
    res["thickening"] = {"delta_at_stop": float(r["loop_delta"][i]), "predicted_sqrt_gammaH_over_2": ds,
                         "rel": float(r["loop_delta"][i] / ds - 1), "t_stop": float(r["t"][i]),
                         "loop_s_max": float(ls[i]), "loop_s_end": float(ls[-1]), "energy_drift_rel": r.energy_drift_rel}
    t, v, d = _speed_curve(r)
    dd = np.linspace(1.0, ds, 200)
    plot_loop_speed(out / "whip_taper_thickening.png", delta=d, speed=v, delta_curve=dd,
                    speed_curve=speed_fixed_height(dd, H, gam), t=t,
                    title="case I, delta = 1 + (s - s0)/60: the loop stops and turns back (Fig. 4.9)")
    print(f"  thickening: stops at delta = {r['loop_delta'][i]:.4f} vs sqrt(gamma H)/2 = {ds:.4f} "
          f"({res['thickening']['rel']:+.2%}); loop top s {ls[i]:.1f} -> {ls[-1]:.1f}")
    return res


def part_tapers(out: Path) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    for A in (0.0, 0.25, 0.5, 0.75, 0.9, 0.95):
        r = simulate(rod=Rod(length=L, taper=A), case="III", duration=880.0, initial=WHIP_LOOP,
                     numerics=Numerics(n_segments=800), n_frames=0)
        rows.append({"A": A, "status": r.status.value, "sigma": r.max_tip_speed / 1.0, "max_tip_m_s": float(U.to_m_s(r.max_tip_speed)),
                     "energy_drift_rel": r.energy_drift_rel})
        print(f"  case III A = {A:.2f}: sigma = {rows[-1]['sigma']:.3f}, max tip {rows[-1]['max_tip_m_s']:.0f} m/s, drift {r.energy_drift_rel:.1e}")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot([r["A"] for r in rows], [r["sigma"] for r in rows], "o-")
    ax.set_xlabel("taper A (delta = 1 - A s/L)")
    ax.set_ylabel("sigma = max tip speed / (2 c_i)")
    ax.set_title("case III, 2 m whip, c_i = 0.5, gamma = L/10 (Fig. 4.13)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "whip_sigma_vs_taper.png", dpi=120)
    plt.close(fig)
    return {"rows": rows, "ratio_095_to_0": rows[-1]["sigma"] / rows[0]["sigma"]}


def part_tension(out: Path) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    for a in (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 1.0):
        r = simulate(rod=Rod(length=L), case="II", duration=880.0, handle_tension=a, initial=WHIP_LOOP,
                     numerics=Numerics(n_segments=800), n_frames=0)
        rows.append({"a_scaled": a, "tension_kN": float(U.to_newtons(a) / 1e3), "status": r.status.value,
                     "max_tip": r.max_tip_speed, "t_max": r.time_of_max_tip_speed, "drift": r.energy_drift_rel})
        print(f"  case II a = {a:.2f} ({rows[-1]['tension_kN']:.1f} kN): max tip {r.max_tip_speed:.3f} c0 at t = "
              f"{r.time_of_max_tip_speed:.0f}, drift(E + work) {r.energy_drift_rel:.1e}, {r.status.value}")
    a = np.array([r["a_scaled"] for r in rows])
    v = np.array([r["max_tip"] for r in rows])
    m = a <= 0.4
    fit = np.polyfit(a[m], v[m], 1)
    dev = float(np.max(np.abs(np.polyval(fit, a[m]) - v[m])) / np.ptp(v[m]))
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot([r["tension_kN"] for r in rows], v, "o-", label="numerical")
    ax.plot(U.to_newtons(a) / 1e3, np.polyval(fit, a), ":", label="linear fit, a <= 0.4")
    ax.set_xlabel("handle tension [kN] (leather E assumed)")
    ax.set_ylabel("max tip speed [c0]")
    ax.set_title("case II, 2 m whip, c_i = 0.5 (Fig. 4.10)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "whip_tip_vs_tension.png", dpi=120)
    plt.close(fig)
    print(f"  linear fit over a <= 0.4: slope {fit[0]:.3f} c0 per unit tension, max deviation {dev:.1%} of the rise")
    return {"rows": rows, "fit_a_le_0p4": fit.tolist(), "max_dev_fraction_of_rise": dev}


def part_swivel(out: Path) -> dict:
    rows = []
    for N in (200, 400, 800):
        r3 = simulate(rod=Rod(length=L), case="III", duration=880.0, initial=WHIP_LOOP, numerics=Numerics(n_segments=N), n_frames=0)
        r4 = simulate(rod=Rod(length=L), case="IV", duration=880.0, initial=WHIP_LOOP, numerics=Numerics(n_segments=N), n_frames=0)
        rows.append({"N": N, "tip_III": r3.max_tip_speed, "tip_IV": r4.max_tip_speed,
                     "rel_diff": abs(r4.max_tip_speed / r3.max_tip_speed - 1), "angmom_drift_IV": r4.angmom_drift_rel,
                     "energy_drift_III": r3.energy_drift_rel, "energy_drift_IV": r4.energy_drift_rel})
        print(f"  N={N}: tip III {r3.max_tip_speed:.5f}, IV {r4.max_tip_speed:.5f}; L drift IV {r4.angmom_drift_rel:.2e} "
              f"(thesis < 7e-6); E drift III {r3.energy_drift_rel:.1e}, IV {r4.energy_drift_rel:.1e} (thesis < 5e-7)")
    return {"rows": rows}


def part_crack(out: Path) -> dict:
    from coilbench.runner import run_scene
    from coilbench.scene import load_scene
    res = {}
    for name, sets in (("whip-crack", {}), ("whip-crack-A095", {"whip.taper": 0.95}),
                       ("whip-crack-caseII", {"whip.case": "II", "whip.handle_tension": 7600.0, "whip.loop_center": 1.5,
                                              "run.duration": 0.012})):
        sc = load_scene("whip-crack", sets)
        t0 = time.perf_counter()
        s = run_scene(sc, "whip", out / name, quiet=True).summary
        res[name] = {**s["metrics"], "wall_s": time.perf_counter() - t0, "status": s["status"]}
        print(f"  {name}: sigma {s['metrics']['sigma']:.3f}, max tip {s['metrics']['max_tip_speed_m_s']:.0f} m/s at "
              f"{s['metrics']['time_of_max_tip_speed_s'] * 1e3:.2f} ms, drift {s['metrics']['energy_drift_rel']:.1e}")
    return res


def _orders(vals):
    """log2(|m1 - m0| / |m2 - m1|) for each three successive values (ladder ratio 2)."""
    return [math.log2(abs(b - a) / abs(c - b)) if c != b and b != a else math.nan
            for a, b, c in zip(vals, vals[1:], vals[2:])]


def part_tip_loop(out: Path) -> dict:
    Ld, gam, c, s0, T = 80.0, 4.0, 0.5, 40.0, 22.0
    exact, t_ex = seam_speed_max(T, speed=c, gamma=gam, center=s0, period=Ld)
    rows = []
    for N in (40, 80, 160, 320, 640, 1280):
        r = simulate(rod=Rod(length=Ld), case="I", duration=T, initial=TravellingLoop(speed=c, gamma=gam, center=s0),
                     numerics=Numerics(n_segments=N), n_frames=0)
        ex = periodic_loop(np.zeros_like(r["t_half"]), r["t_half"], speed=c, gamma=gam, center=s0, period=Ld)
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


def _free_tip(taper: float, seconds: float, Ns=(100, 200, 400, 800, 1600)) -> dict:
    """Case III from the whip-crack loop, run to ``seconds`` (past the maximum), at each N."""
    rows = []
    for N in Ns:
        t0 = time.perf_counter()
        r = simulate(rod=Rod(length=L, taper=taper), case="III", duration=U.to_scaled_time(seconds),
                     initial=WHIP_LOOP, numerics=Numerics(n_segments=N), n_frames=0)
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


def part_tip_crack(out: Path) -> dict:
    return _free_tip(0.0, 0.007)


def part_tip_taper(out: Path) -> dict:
    return _free_tip(0.95, 0.006)


PARTS = {"loop": part_loop, "taper": part_taper, "tapers": part_tapers, "tension": part_tension,
         "swivel": part_swivel, "crack": part_crack, "tip_loop": part_tip_loop, "tip_crack": part_tip_crack,
         "tip_taper": part_tip_taper}


def main() -> None:
    from coilbench.paths import write_text
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="runs/whip-reproduce")
    ap.add_argument("--only", nargs="*", choices=list(PARTS))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    f = out / "results.json"
    results = json.loads(f.read_text()) if f.exists() else {}
    for name in args.only or PARTS:
        print(f"[{name}]")
        t0 = time.perf_counter()
        results[name] = PARTS[name](out)
        results[name + "_wall_s"] = time.perf_counter() - t0
        write_text(f, json.dumps(results, indent=2, default=float) + "\n")
    print(f"written {f}")


if __name__ == "__main__":
    main()
