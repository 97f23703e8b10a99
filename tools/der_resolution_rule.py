#!/usr/bin/env python3
"""The resolution rule for the DER belt presets: "the default should be the cheapest resolution whose
metrics are within 2 % of a run at twice the resolution".

For each candidate level (dl, dt) the comparison is with (dl/2, dt/2). Each preset is run at the levels
asked for (one run at a time, in this process, after a numba warm-up), to a deposited length, and its
preset metrics are measured from the stored trace/series:

* belt-meander: meander_analysis (A, lambda) on the last 40 L_gb (deposited arclength), and the spread
  over the windows ending at 80, 90, 100 L_gb;
* belt-static: coil_analysis R_C (after 10 L_gb), and the contact point's mean distance from the nozzle
  axis over the second half of the run; spread: R_C over the successive 5 L_gb windows;
* belt-static-curved: coil_analysis R_C and the inversion positions;
* belt-alternating: the coilbench.patterns label (after the first 30 L_gb, as tools/classify_fig3b.py)
  and the loop length / loop radius.

Stability: status (diverged or not) and the largest edge strain |l/l_rest - 1| seen (sampled every
10 steps).

    nice -n 10 python tools/der_resolution_rule.py run belt-static --lgb 30 --levels 1e-2:2e-2,5e-3:1e-2
    python tools/der_resolution_rule.py table [--out DIR]  # all stored runs: metrics, differences, CPU
    # another seed / a longer meander go to their own folder
    nice -n 10 python tools/der_resolution_rule.py run belt-alternating --lgb 80 --seed 1 --out runs/der_resolution_seed1
    nice -n 10 python tools/der_resolution_rule.py run belt-meander --lgb 150 --out runs/der_resolution_long

Runs go to runs/der_resolution/PRESET_dlDL_dtDT/{trace.npy, series.npz, run.json}; an existing run with
the same parameters is reused. The belt-meander runs of tools/der_bench_belt.py resolution (traces
runs/der_bench_belt_resolution*_trace.npy, CPU in the matching JSON) are read too.
"""
from __future__ import annotations

from coilbench.benchmarking import single_thread

single_thread()  # one core (before numpy is imported)

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coilbench.benchmarking import Stopwatch, fmt, repo_root, runs_dir, warmed_belt_simulation  # noqa: E402

ROOT = repo_root()
OUT = runs_dir("der_resolution")


def run_dir(out: Path, preset: str, dl: float, dt: float, tag: str = "") -> Path:
    return out / f"{preset}_dl{dl:g}_dt{dt:g}{tag}"


def run_one(preset: str, overrides: dict, d: Path, *, lgb_dep: float | None = None, duration: float | None = None,
            strain_every: int = 10) -> dict:
    """Run preset with overrides to lgb_dep L_gb deposited (the der_bench_belt criterion: deposited nodes x dl)
    or for duration [s]; store trace/series/run.json in d. Reused if d/run.json has the same parameters."""
    f = d / "run.json"
    key = {"preset": preset, "overrides": overrides, "lgb_dep": lgb_dep, "duration": duration}
    if f.is_file():
        r = json.loads(f.read_text())
        if r.get("key") == key:
            return r
    sc, _, bp, sim = warmed_belt_simulation(preset, overrides)
    lgb = sim.lgb
    ser = {k: [] for k in ("t", "heel_twist_bar", "n_active", "contact_x", "contact_y", "deposited_m", "max_strain", "n_sliding")}
    status, msg, max_strain = "ok", "", 0.0
    n_steps = None if duration is None else int(round(duration / bp.dt))
    with Stopwatch() as sw:
        while True:
            if n_steps is not None and sim.steps >= n_steps:
                break
            if lgb_dep is not None and sim.deposited * bp.dl >= lgb_dep * lgb:
                break
            ok, why = sim.advance()
            if not ok:
                status, msg = "diverged", f"step {sim.steps + 1} at t = {sim.t:.4g} s: {why}; strain {sim.rod.max_strain():.3g}"
                break
            if sim.steps % strain_every == 0:
                ms = sim.rod.max_strain()
                max_strain = max(max_strain, ms)
                ic = sim.contact_index()
                ser["t"].append(sim.t)
                ser["heel_twist_bar"].append(sim.heel_twist_bar())
                ser["n_active"].append(sim.rod.n_nodes)
                ser["contact_x"].append(sim.rod.x[ic, 0] - sim.belt_travel() if ic >= 0 else np.nan)
                ser["contact_y"].append(sim.rod.x[ic, 1] if ic >= 0 else np.nan)
                ser["deposited_m"].append(sim.deposited * bp.dl)
                ser["max_strain"].append(ms)
                ser["n_sliding"].append(int(np.count_nonzero(sim.state == 1)))  # on the belt, not stuck
    wall, cpu = sw.wall_s, sw.cpu_s
    d.mkdir(parents=True, exist_ok=True)
    np.save(d / "trace.npy", sim.trace_array())
    np.savez(d / "series.npz", **{k: np.asarray(v, float) for k, v in ser.items()})
    r = {"key": key, "preset": preset, "overrides": overrides, "dl": bp.dl, "dt": bp.dt, "lgb_m": lgb,
         "derived": sc.derived(), "status": status, "message": msg, "steps": sim.steps, "t": sim.t,
         "deposited_lgb": sim.deposited * bp.dl / lgb, "cpu_s": cpu, "wall_s": wall,
         "cpu_ms_per_step": 1e3 * cpu / max(sim.steps, 1), "n_active_max": sim.n_active_max,
         "max_strain": max_strain, "final_strain": sim.rod.max_strain(),
         "newton_iterations_per_step": sim.newton_iterations / max(sim.steps, 1),
         "corrector_steps": sim.corrector_steps, "n_frozen_unstuck": sim.n_frozen_unstuck,
         "trace_points": len(sim.trace)}
    f.write_text(json.dumps(r, indent=1))
    return r


# ----------------------------------------------------------------------------------------------- metrics
def _arclength(tr):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr, axis=0), axis=1))])


def meander_metrics(tr, lgb, ends=None):
    from coilbench.patterns.reproduction import meander_analysis
    m = meander_analysis(tr, lgb, last_bar=40.0)
    s = _arclength(tr) / lgb
    if ends is None:  # 40 L_gb windows ending every 10 L_gb from 80 L_gb
        ends = np.arange(80.0, np.floor(s[-1] + 0.5) + 1e-9, 10.0)
    win = []
    for e in ends:
        if e <= s[-1] + 0.5:
            mm = meander_analysis(tr[s <= e], lgb, last_bar=40.0)
            win.append((float(e), mm["amplitude_bar"], mm["wavelength_bar"]))
    return {"A": m["amplitude_bar"], "lambda": m["wavelength_bar"], "n_maxima": m["n_maxima"],
            "A_halves": m["amplitude_halves_bar"], "lambda_halves": m["wavelength_halves_bar"], "windows": win}


def static_metrics(tr, lgb, ser, win_bar=5.0):
    from coilbench.patterns.reproduction import coil_analysis
    c = coil_analysis(tr, lgb, ser)
    out = {"R_C": c["coil_radius_bar"], "inversions": c["inversions"], "inversion_s": c["inversion_s_bar"],
           "L_inv": c["inversion_length_bar"], "deposited": c["deposited_bar"],
           "heel_twist_max": c.get("heel_twist_abs_max_bar")}
    if ser is not None and len(ser.get("contact_x", [])):
        cx, cy = np.asarray(ser["contact_x"]), np.asarray(ser["contact_y"])
        h = cx.size // 2
        r = np.hypot(cx[h:], cy[h:]) / lgb
        out["contact_r"] = float(np.nanmean(r))
    # spread: R_C over successive win_bar windows of arclength after 10 L_gb
    s = _arclength(tr) / lgb
    rc = []
    lo = 10.0
    while lo + win_bar <= s[-1]:
        sel = (s >= lo - 1.0) & (s <= lo + win_bar)  # 1 L_gb lead-in for the curvature window
        cc = coil_analysis(tr[sel], lgb, skip_bar=1.0)
        rc.append(cc["coil_radius_bar"])
        lo += win_bar
    out["R_C_windows"] = rc
    return out


def pattern_metrics(tr, lgb, skip=30.0):
    from coilbench.patterns.classify import classify_trace
    from coilbench.patterns.metrics import trace_metrics
    s = _arclength(tr) / lgb
    part = tr[s >= skip]
    c = classify_trace(part, lgb, steady_from=0.0)
    m = trace_metrics(part, lgb, steady_from=0.0, with_details=True)
    loops = m.get("_loops") or []
    lens = [round(float(lp["length"]), 3) for lp in loops]
    return {"label": c.label, "confidence": c.confidence, "rule": c.features.get("rule"),
            "loop_count": m["loop_count"], "loop_length": m["loop_length_bar"], "loop_radius": m["loop_radius_bar"],
            "loop_length_cv": m["loop_length_cv"], "straight_gap": m["straight_gap_bar"],
            "loop_lengths": lens, "trace_bar": float(s[-1]), "A": m["amplitude_bar"], "lambda": m["wavelength_bar"]}


def metrics_for(preset, tr, lgb, ser):
    if preset == "belt-meander":
        return meander_metrics(tr, lgb)
    if preset in ("belt-static", "belt-static-curved"):
        return static_metrics(tr, lgb, ser)
    return pattern_metrics(tr, lgb)


def _src(p: Path) -> str:
    """p relative to the checkout when inside it."""
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def collect(out: Path):
    """Every stored run: {(preset, dl, dt): {"cpu_s", "metrics", "status", "max_strain", ...}}."""
    runs = {}
    for f in sorted(out.glob("*/run.json")):
        r = json.loads(f.read_text())
        tr = np.load(f.parent / "trace.npy")
        with np.load(f.parent / "series.npz") as z:
            ser = {k: z[k] for k in z.files}
        r["metrics"] = metrics_for(r["preset"], tr, r["lgb_m"], ser)
        r["src"] = _src(f.parent)
        runs[(r["preset"], r["dl"], r["dt"])] = r
    # tools/der_bench_belt.py resolution runs of belt-meander (100 L_gb)
    for js in sorted((ROOT / "runs").glob("der_bench_belt_resolution*.json")):
        d = json.loads(js.read_text())
        for r in d.get("levels", []):
            tp = js.with_name(f"{js.stem}_dl{r['dl']:g}_dt{r['dt']:g}_trace.npy")
            if not tp.is_file() or ("belt-meander", r["dl"], r["dt"]) in runs:
                continue
            tr = np.load(tp)
            runs[("belt-meander", r["dl"], r["dt"])] = {
                "preset": "belt-meander", "dl": r["dl"], "dt": r["dt"], "cpu_s": r["cpu_s"], "wall_s": r["wall_s"],
                "status": r["status"], "max_strain": None, "steps": r["steps"], "deposited_lgb": r["deposited_lgb"],
                "n_active_max": r["n_active_max"], "metrics": meander_metrics(tr, r["lgb_m"]),
                "src": _src(tp)}
    return runs


SCALAR = {"belt-meander": ("A", "lambda"), "belt-static": ("R_C", "contact_r"),
          "belt-static-curved": ("R_C", "inversion_s"),
          "belt-alternating": ("label", "loop_length", "loop_radius", "A", "lambda"),
          "belt-translated": ("label", "loop_length", "loop_radius", "A", "lambda")}
CANDIDATES = ((1e-2, 2e-2), (5e-3, 2e-2), (1e-2, 1e-2), (5e-3, 1e-2))


def _diff(a, b):
    if isinstance(a, str) or isinstance(b, str):
        return "same" if a == b else f"{a} vs {b}"
    if isinstance(a, list) or isinstance(b, list):
        a, b = a or [], b or []
        if len(a) != len(b):
            return f"{len(a)} vs {len(b)} inversions"
        return ", ".join(f"{x - y:+.2f}" for x, y in zip(a, b)) + " L_gb" if a else "none, none"
    if a is None or b is None:
        return "n/a"
    return f"{100 * (a / b - 1):+.2f} %"


def window_diffs(ma, mb):
    """Relative differences [%] of the same metric on the same windows of two runs."""
    out = {}
    if ma.get("windows") and mb.get("windows"):
        wa, wb = {w[0]: w for w in ma["windows"]}, {w[0]: w for w in mb["windows"]}
        ends = sorted(set(wa) & set(wb))
        out["A (windows ending " + ", ".join(f"{e:g}" for e in ends) + ")"] = [
            100 * (wa[e][1] / wb[e][1] - 1) for e in ends if wa[e][1] and wb[e][1]]
        out["lambda (same)"] = [100 * (wa[e][2] / wb[e][2] - 1) for e in ends if wa[e][2] and wb[e][2]]
    if ma.get("R_C_windows") and mb.get("R_C_windows"):
        n = min(len(ma["R_C_windows"]), len(mb["R_C_windows"]))
        out[f"R_C (5 L_gb windows from 10 L_gb, {n})"] = [
            100 * (x / y - 1) for x, y in zip(ma["R_C_windows"][:n], mb["R_C_windows"][:n]) if x and y]
    return out


def spread(m):
    """Window-to-window spread of a run's metric: (max - min) / mean [%] over its windows."""
    out = {}
    if m.get("windows"):
        for i, k in ((1, "A"), (2, "lambda")):
            v = np.array([w[i] for w in m["windows"] if w[i]])
            if v.size > 1:
                out[k] = float(100 * (v.max() - v.min()) / v.mean())
    if m.get("R_C_windows"):
        v = np.array([x for x in m["R_C_windows"] if x])
        if v.size > 1:
            out["R_C"] = float(100 * (v.max() - v.min()) / v.mean())
            out["R_C_sd"] = float(100 * v.std(ddof=1) / v.mean())
    return out


def table(out: Path):
    runs = collect(out)
    presets = sorted({k[0] for k in runs})
    rows = []
    for p in presets:
        print(f"\n## {p}")
        for (pp, dl, dt), r in sorted(runs.items(), key=lambda kv: (-kv[0][1], -kv[0][2])):
            if pp != p:
                continue
            m = r["metrics"]
            extra = {k: m.get(k) for k in ("windows", "A_halves", "lambda_halves", "R_C_windows", "inversions", "L_inv",
                                             "loop_count", "loop_lengths", "confidence", "rule") if k in m}
            print(f"  dl {dl:g} dt {dt:g}: {r['status']}, CPU {r['cpu_s']:.1f} s, steps {r['steps']}, "
                  f"{r['deposited_lgb']:.1f} L_gb, max strain {fmt(r.get('max_strain'), 4)}; "
                  + ", ".join(f"{k} {fmt(m.get(k), 4)}" for k in SCALAR.get(p, ())) + f"; {extra}; spread {spread(m)}"
                  + f"  [{r['src']}]")
        base = runs.get((p, 5e-3, 1e-2))
        for dl, dt in CANDIDATES:
            a, b = runs.get((p, dl, dt)), runs.get((p, dl / 2, dt / 2))
            if a is None or b is None:
                continue
            diffs = {k: _diff(a["metrics"].get(k), b["metrics"].get(k)) for k in SCALAR.get(p, ())}
            cpu_rel = a["cpu_s"] / base["cpu_s"] if base else None
            rows.append({"preset": p, "level": [dl, dt], "vs": [dl / 2, dt / 2],
                         "metrics": {k: a["metrics"].get(k) for k in SCALAR.get(p, ())},
                         "metrics_twice": {k: b["metrics"].get(k) for k in SCALAR.get(p, ())},
                         "diff": diffs, "cpu_s": a["cpu_s"], "cpu_twice_s": b["cpu_s"], "cpu_vs_default": cpu_rel,
                         "status": a["status"], "max_strain": a.get("max_strain")})
            print(f"  level ({dl:g}, {dt:g}) vs ({dl / 2:g}, {dt / 2:g}): " + ", ".join(f"{k} {v}" for k, v in diffs.items())
                  + f"; CPU {a['cpu_s']:.1f} s vs {b['cpu_s']:.1f} s"
                  + (f" ({cpu_rel:.2f}x the default's {base['cpu_s']:.1f} s)" if cpu_rel else ""))
            wd = window_diffs(a["metrics"], b["metrics"])
            if wd:
                rows[-1]["window_diffs"] = wd
                print("      same windows: " + "; ".join(f"{k}: " + ", ".join(f"{v:+.2f} %" for v in vals)
                                                       for k, vals in wd.items()))
    (out / "table.json").write_text(json.dumps(rows, indent=1, default=str))
    print(f"\nwritten {out / 'table.json'}")
    if rows:
        pareto_png(rows, out / "pareto.png")
        print(f"written {out / 'pareto.png'}")


def _max_rel(diff: dict) -> float | None:
    """Largest |relative difference| [-] over a row's numeric metrics; inf for a different state (label)."""
    vals = []
    for v in diff.values():
        if isinstance(v, str) and v.endswith("%"):
            vals.append(abs(float(v.split()[0])) / 100.0)
        elif isinstance(v, str) and " vs " in v and "inversions" not in v:
            return float("inf")
    return max(vals) if vals else None


def pareto_png(rows, path: Path, budget: float = 0.02):
    """Each candidate level: its largest difference from the twice-resolution run against its CPU time
    relative to the preset default (5 mm, 10 ms); a different pattern state is drawn at the top as a cross."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    presets = sorted({r["preset"] for r in rows})
    top = 0.2
    for j, p in enumerate(presets):
        pts = [(r["cpu_vs_default"], _max_rel(r["diff"]), r["level"]) for r in rows
               if r["preset"] == p and r["cpu_vs_default"] is not None]
        for x, y, lv in pts:
            if y is None:
                continue
            fail = not np.isfinite(y)
            ax.semilogy([x], [top if fail else max(y, 1e-5)], "x" if fail else "o", color=f"C{j}", ms=8 if fail else 6,
                        label=p if (x, y, lv) == pts[0] else None)
            ax.annotate(f"{1e3 * lv[0]:g} mm, {1e3 * lv[1]:g} ms", (x, top if fail else max(y, 1e-5)),
                        textcoords="offset points", xytext=(4, 3), fontsize=6, color=f"C{j}")
    ax.axhline(budget, color="r", ls="--", lw=0.8, label=f"the resolution rule: {100 * budget:g} %")
    ax.axhline(top, color="0.6", ls=":", lw=0.8)
    ax.text(0.99, top * 1.1, "different pattern state (x)", fontsize=7, color="0.4", ha="right",
            transform=ax.get_yaxis_transform())
    ax.set_xlabel("CPU time relative to the preset default (5 mm, 10 ms) [-]")
    ax.set_ylabel("largest |difference| from the (dl/2, dt/2) run [-]")
    ax.set_title("DER belt presets: each level against twice its resolution", fontsize=9)
    ax.set_ylim(1e-3, 0.4)
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.0, 0.86))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=["run", "table"])
    ap.add_argument("preset", nargs="?")
    ap.add_argument("--levels", default="1e-2:2e-2,5e-3:1e-2", help="comma-separated dl:dt pairs [m:s]")
    ap.add_argument("--lgb", type=float, default=40.0, help="deposited length to reach [L_gb]")
    ap.add_argument("--seed", type=int, help="run.seed override (use another --out: runs are keyed by dl, dt)")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    a.out = a.out.resolve()
    if a.mode == "table":
        table(a.out)
        return
    if not a.preset:
        ap.error("run needs a PRESET")
    levels = []
    for lev in a.levels.split(","):
        try:
            dl, dt = (float(v) for v in lev.split(":"))
        except ValueError:
            ap.error(f"--levels: each level must be dl:dt in metres:seconds, e.g. 1e-2:2e-2, got {lev!r}")
        levels.append((dl, dt))
    for dl, dt in levels:
        ov = {"numerics.dl": dl, "numerics.dt": dt, **({} if a.seed is None else {"run.seed": a.seed})}
        r = run_one(a.preset, ov, run_dir(a.out, a.preset, dl, dt), lgb_dep=a.lgb)
        print(f"{a.preset} dl {dl:g} dt {dt:g}: {r['status']} {r['message']} CPU {r['cpu_s']:.1f} s, wall "
              f"{r['wall_s']:.1f} s, {r['steps']} steps, {r['deposited_lgb']:.1f} L_gb, max strain {r['max_strain']:.3g}",
              flush=True)


if __name__ == "__main__":
    main()
