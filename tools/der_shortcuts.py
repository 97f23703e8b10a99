#!/usr/bin/env python3
"""DER modelling shortcuts, each as a pair (time saved, metric change), side by side in one run.

Shortcuts: ``run.planar`` (y and all angles held, twist off) and ``run.quasi_static`` (inertia dropped, a
static solve per step, so a larger numerics.dt). Cases:

* ``cantilever``: the cantilever preset (own weight, 1 cm, 50 segments) and a 1 m tip-force cantilever (200
  segments, small deflection) -- full / planar / quasi-static / both: solve time and tip error against the
  closed form (q L^4/8EI, P L^3/3EI).
* ``eps0``: belt-meander at eps = 0 (belt.speed = deploy.speed = 0.023, run.perturbation = 0), dl = 0.01:
  full / planar at the preset dt, quasi-static at several dt: wall and CPU time, contact point distance from
  the nozzle, heel shape RMS against the full run (nodes counted from the nozzle, the suspended part).
* ``meander``: belt-meander eps = 0.13, dl = 0.01: full at dt = 0.01 against quasi-static at the same dt and at
  larger dt: amplitude/wavelength (coilbench.patterns, via the runner's analysis step), wall and CPU time.

Every run is in this process (numba kernels warmed up first), one after the other, so times are comparable
within one invocation; CPU (process) time is printed beside wall time because the machine is shared. The time
is the backend's solve; the runner's analysis step (coilbench.analysis.analyse: pattern metrics, closed form)
is applied after it, outside the timing.

    nice -n 10 python tools/der_shortcuts.py all                     # ~10 min on an idle core
    nice -n 10 python tools/der_shortcuts.py eps0 --duration 36 --qs-dt 0.1,0.2,0.4
    nice -n 10 python tools/der_shortcuts.py meander --duration 80 --qs-dt 0.01,0.05,0.1

Output: tables on stdout and JSON in --out (default runs/der_shortcuts.json).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from coilbench.analysis import analyse
from coilbench.backends import der as B
from coilbench.benchmarking import markdown_table, runs_dir, timed, warm_numba
from coilbench.scene import load_scene


def _solve(run, sc):
    """(result with the analysis metrics, wall [s], CPU [s]) of ``run(sc)``, the analysis not timed."""
    res, cpu, wall = timed(run, sc)
    res.metrics.update(analyse(sc, res))
    return res, wall, cpu


def cantilever(args):
    cases = [("preset (own weight, 1 cm, 50 seg)", "cantilever", {}),
             ("tip force, 1 m, 200 seg", "cantilever", {"rod.length": 1.0, "numerics.dl": 5e-3,
                                                       "cantilever.load": "tip-force", "cantilever.tip_force": 1e-7})]
    modes = [("full", {}), ("planar", {"run.planar": True}), ("quasi-static", {"run.quasi_static": True}),
             ("planar + quasi-static", {"run.planar": True, "run.quasi_static": True})]
    rows = []
    warm_numba("der")
    for cname, preset, base in cases:
        for mname, ov in modes:
            sc = load_scene(preset, {**base, **ov})
            times, res = [], None
            for _ in range(args.repeat):
                res, wall, cpu = _solve(B.run_cantilever, sc)
                times.append((wall, cpu))
            wall, cpu = min(t[0] for t in times), min(t[1] for t in times)
            m = res.metrics
            rows.append({"case": cname, "mode": mname, "status": res.status.value, "wall_s": wall, "cpu_s": cpu,
                         "tip_m": m["tip_deflection_m"], "rel_error": m["tip_deflection_rel_error"],
                         "newton": m["newton_iterations"], "positions": res.positions})
    print("\n## cantilever (best of %d; times of the solve only)" % args.repeat)
    cells = []
    for r in rows:
        full = next(f for f in rows if f["case"] == r["case"] and f["mode"] == "full")
        L = 1.0 if "1 m" in r["case"] else 0.01
        dx = float(np.max(np.abs(r["positions"] - full["positions"]))) / L
        r["max_dx_over_L_vs_full"] = dx
        cells.append([r["case"], r["mode"], f"{1e3 * r['wall_s']:.1f}", f"{1e3 * r['cpu_s']:.1f}",
                      f"{r['cpu_s'] / full['cpu_s']:.2f}", f"{100 * r['rel_error']:+.4f} %", f"{dx:.2e}"])
    print(markdown_table(["case", "mode", "wall ms", "CPU ms", "CPU vs full", "tip error vs closed form",
                          "max abs(x - x_full) / L"], cells), end="")
    for r in rows:
        r.pop("positions")
    return rows


def _belt(overrides, duration):
    sc = load_scene("belt-meander", {"numerics.dl": 0.01, "run.duration": duration, **overrides})
    return _solve(B.run_belt, sc)


def _heel(res):
    """Suspended nodes counted from the nozzle (top) down to the first node within 1.01 r0 of the belt."""
    x = res.positions[::-1]
    low = np.flatnonzero(x[:, 2] <= 1.01 * 1.6e-3)
    return x[: (low[0] + 1 if low.size else x.shape[0])]


def eps0(args):
    warm_numba("der")
    base = {"belt.speed": 0.023, "run.perturbation": 0.0}
    modes = [("full", {}), ("planar", {"run.planar": True})]
    modes += [(f"full dt={dt:g}", {"numerics.dt": dt}) for dt in args.full_dt]
    for dt in args.qs_dt:
        modes.append((f"quasi-static dt={dt:g}", {"run.quasi_static": True, "numerics.dt": dt}))
    modes.append((f"planar + quasi-static dt={args.qs_dt[-1]:g}",
                  {"run.planar": True, "run.quasi_static": True, "numerics.dt": args.qs_dt[-1]}))
    rows, heel_full = [], None
    for name, ov in modes:
        res, wall, cpu = _belt({**base, **ov}, args.duration)
        h = _heel(res)
        if heel_full is None:
            heel_full = h
        n = min(h.shape[0], heel_full.shape[0])
        rms = float(np.sqrt(np.mean(np.sum((h[:n] - heel_full[:n]) ** 2, axis=1))))
        m = res.metrics
        # contact point in the lab frame: the last stuck node is the lowest heel node
        contact = float(np.hypot(h[-1, 0], h[-1, 1]))
        rows.append({"mode": name, "status": res.status.value, "message": res.message, "steps": res.steps,
                     "wall_s": wall, "cpu_s": cpu, "newton_per_step": m["newton_iterations_per_step"],
                     "contact_dist_m": contact, "heel_nodes": int(h.shape[0]), "heel_rms_m": rms,
                     "deposited_length_bar": m["deposited_length_bar"]})
        print(f"  {name}: {res.status.value} {res.message[:160]} wall {wall:.1f} s", flush=True)
    lgb = load_scene("belt-meander").derived()["Lgb_m"]
    print(f"\n## belt eps = 0, dl = 0.01, {args.duration:g} s (deposited after the initial rod: "
          f"{rows[0]['deposited_length_bar']} L_gb of trace)")
    f = rows[0]
    print(markdown_table(["mode", "status", "steps", "Newton/step", "wall s", "CPU s", "CPU vs full",
                          "contact dist / L_gb", "heel RMS vs full / L_gb", "heel nodes"],
                         [[r["mode"], r["status"], r["steps"], f"{r['newton_per_step']:.2f}", f"{r['wall_s']:.1f}",
                           f"{r['cpu_s']:.1f}", f"{r['cpu_s'] / f['cpu_s']:.3f}", f"{r['contact_dist_m'] / lgb:.3f}",
                           f"{r['heel_rms_m'] / lgb:.2e}", r["heel_nodes"]] for r in rows]), end="")
    return rows


def meander(args):
    warm_numba("der")
    traces = {}
    modes = [("full dt=0.01", {})]
    modes += [(f"full dt={dt:g}", {"numerics.dt": dt}) for dt in args.full_dt]
    for dt in args.qs_dt:
        modes.append((f"quasi-static dt={dt:g}", {"run.quasi_static": True, "numerics.dt": dt}))
    rows = []
    for name, ov in modes:
        res, wall, cpu = _belt(ov, args.duration)
        m = res.metrics
        traces[name] = res.trace
        rows.append({"mode": name, "status": res.status.value, "message": res.message, "steps": res.steps,
                     "wall_s": wall, "cpu_s": cpu, "newton_per_step": m["newton_iterations_per_step"],
                     "pattern": m["pattern"], "amplitude_bar": m["amplitude_bar"],
                     "wavelength_bar": m["wavelength_bar"], "deposited_length_bar": m["deposited_length_bar"]})
        print(f"  {name}: {res.status.value} {res.message[:160]} wall {wall:.1f} s", flush=True)
    print(f"\n## belt-meander eps = 0.13, dl = 0.01, {args.duration:g} s")
    f = rows[0]

    def g(v):
        return "-" if v is None else f"{v:.3f}"
    print(markdown_table(["mode", "status", "steps", "Newton/step", "wall s", "CPU s", "CPU vs full", "pattern",
                          "deposited / L_gb", "A / L_gb", "lambda / L_gb"],
                         [[r["mode"], r["status"], r["steps"], f"{r['newton_per_step']:.2f}", f"{r['wall_s']:.1f}",
                           f"{r['cpu_s']:.1f}", f"{r['cpu_s'] / f['cpu_s']:.3f}", r["pattern"],
                           g(r["deposited_length_bar"]), g(r["amplitude_bar"]), g(r["wavelength_bar"])]
                          for r in rows]), end="")
    _plot_traces(traces, Path(args.out).with_name("der_shortcuts_meander.png"))
    return rows


def _plot_traces(traces, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lgb = load_scene("belt-meander").derived()["Lgb_m"]
    fig, axes = plt.subplots(len(traces), 1, figsize=(10, 1.6 * len(traces) + 0.6), sharex=True)
    for ax, (name, tr) in zip(np.atleast_1d(axes), traces.items()):
        ax.plot(tr[:, 0] / lgb, tr[:, 1] / lgb, lw=0.8)
        ax.set_ylabel("y / L_gb")
        ax.set_title(f"belt-meander eps = 0.13, {name}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
    np.atleast_1d(axes)[-1].set_xlabel("x (belt frame) / L_gb")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    print(f"PNG: {png}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", choices=("cantilever", "eps0", "meander", "all"))
    ap.add_argument("--duration", type=float, default=None, help="belt run time [s] (eps0: 36, meander: 80)")
    ap.add_argument("--qs-dt", default=None, help="quasi-static time steps [s], comma-separated")
    ap.add_argument("--full-dt", default=None, help="larger time steps [s] of the full (dynamic) run, comma-separated "
                    "(is the saving the quasi-static mode's, or only the larger dt's?)")
    ap.add_argument("--repeat", type=int, default=5, help="cantilever: best of N")
    ap.add_argument("--out", default=str(runs_dir("der_shortcuts.json")))
    a = ap.parse_args(argv)
    out = {}
    for case in (("cantilever", "eps0", "meander") if a.case == "all" else (a.case,)):
        sub = argparse.Namespace(**vars(a))
        if case == "eps0":
            sub.duration = a.duration or 36.0
            sub.qs_dt = [float(v) for v in (a.qs_dt or "0.01,0.1,0.2,0.4").split(",")]
            sub.full_dt = [float(v) for v in (a.full_dt or "0.1,0.2,0.4").split(",") if v and v != "none"]
        elif case == "meander":
            sub.duration = a.duration or 80.0
            sub.qs_dt = [float(v) for v in (a.qs_dt or "0.01,0.05,0.1").split(",")]
            sub.full_dt = [float(v) for v in (a.full_dt or "0.05,0.1").split(",") if v and v != "none"]
        out[case] = {"cantilever": cantilever, "eps0": eps0, "meander": meander}[case](sub)
    p = Path(a.out)
    p.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(p.read_text()) if p.is_file() else {}
    old.update(out)
    p.write_text(json.dumps(old, indent=1, default=float))
    print(f"\nJSON: {p}")


if __name__ == "__main__":
    main()
