#!/usr/bin/env python3
"""Full-size reproductions of the coiling study with the DER backend.

Each case is a belt preset with overrides; results (metrics, wall time) go to OUT/results.json, traces
to OUT/CASE.npy, and figures to OUT/*.png.

    nice python tools/der_belt_repro.py meander            # belt-meander, 40 L_gb deposited
    nice python tools/der_belt_repro.py static             # belt-static: R_C/L_gb (paper: 2)
    nice python tools/der_belt_repro.py eps 0.1 0.2 0.4    # amplitude/wavelength against eps (Fig. 4C, D)
    nice python tools/der_belt_repro.py curved             # belt-static-curved (kappa_n_bar = 0.69): inversions
    nice python tools/der_belt_repro.py notwist            # belt-meander with run.twist = false
    nice python tools/der_belt_repro.py kappa 0.17 0.43 0.69 --dl 0.01 --lgb-deposited 100
                                                           # vb = 0 coiling of curved rods (Fig. 2C-E)
    nice python tools/der_belt_repro.py kappa 0 0.1 0.17 0.25 0.43 0.69 1.0 --dl 0.01 --dt 0.01 --lgb-deposited 90 \
        --out runs/fig2c/h15                               # Fig. 2C points (H_bar = 15)
    python tools/der_belt_repro.py fig2c --from runs/fig2c/h15 --from runs/fig2c/diag --out runs/der_repro
                                # Fig. 2C with every R_C definition of
                                # coilbench.patterns.reproduction.loop_analysis: fig2c_radius.png, fig2c_twist.png,
                                # fig2c_table.json (stored variants tabulated; a free-nozzle one also plotted)
    nice python tools/der_belt_repro.py plot               # figures from the stored results
    nice python tools/der_belt_repro.py plot-static --from DIR1 --from DIR2   # Fig. 2C + inversion panels
    nice python tools/der_belt_repro.py plot-eps --from DIR1 --from DIR2      # Fig. 4C/D + meander traces
    nice python tools/der_belt_repro.py tau 0.1 0.2 0.3 0.4 --dl 0.01 --dt 0.01 --out runs/der_repro/tau
                                           # Fig. 4E critical slowing down: steady meanders, then eps -> 0;
                                           # tau-plot re-analyses the stored runs (see tau() for the protocol)
Options: --dl, --dt, --lgb-deposited (default 40), --out (default runs/der_repro), --set KEY=VALUE (any
scene override, repeatable), --name SUFFIX (stored case name). Every case runs through
coilbench.runner.run_scene (its run folder OUT/CASE/); static cases are measured with
coilbench.patterns.reproduction.coil_analysis (R_C, inversions, L_inv), belt cases also with meander_analysis
(last 40 L_gb), both stored under "coil" in results.json.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from coilbench.benchmarking import Stopwatch
from coilbench.patterns.reproduction import coil_analysis, loop_analysis, meander_analysis
from coilbench.runner import run_scene
from coilbench.scene import load_scene
from solvers import scales
from solvers.closed_forms import amplitude_eq4, coil_radius_eq3, f_eps, wavelength_eq6

LGB_PRESET = scales.gravito_bending_length(1.6e-3, 1.3e6, 1180.0)  # [m] L_gb of the presets' rod


def _finish(fig, ax, path, xlabel, ylabel, title, *, legend_size=7, dpi=90):
    """Label the panel, add its legend, lay out and save the figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=legend_size)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)


def eq3_coil_radius_bar(kappa_n_bar: float) -> float:
    """R_C / L_gb of Eq. 3 (c = 0.5) at one kappa_n_bar."""
    return float(coil_radius_eq3(kappa_n_bar)[0])


def run_case(name, preset, overrides, out: Path, lgb_deposited: float):
    sc = load_scene(preset, overrides)
    lgb = sc.derived()["Lgb_m"]
    v = sc["deploy.speed"]
    dur = lgb_deposited * lgb / v + sc["deploy.height"] / v  # deposit + the initial heel
    sc = sc.with_overrides({**overrides, "run.duration": dur})
    with Stopwatch() as sw:
        res = run_scene(sc, "der", out / name, quiet=True).result
    wall = sw.wall_s
    np.save(out / f"{name}.npy", res.trace)
    np.savez(out / f"{name}_series.npz", **res.series)
    coil = coil_analysis(res.trace, lgb, res.series) if res.trace.shape[0] > 20 else {}
    if sc["belt.speed"] > 0.0 and res.trace.shape[0] > 20:
        coil["meander"] = meander_analysis(res.trace, lgb)
    if sc["belt.speed"] == 0.0:
        coil["eq3_coil_radius_bar"] = eq3_coil_radius_bar(sc.derived()["kappa_n_bar"])
    if sc["belt.speed"] == 0.0 and res.trace.shape[0] > 20:
        ser = res.series if sc["run.twist"] else {k: v for k, v in res.series.items() if k != "heel_twist_bar"}
        la = loop_analysis(res.trace, lgb, ser, sc["numerics.dl"])  # twist off: no material heel twist
        coil["R_definitions"] = la["R"]
    rec = {"name": name, "preset": preset, "overrides": overrides, "derived": sc.derived(), "wall_s": wall,
           "cpu_s": sw.cpu_s, "numerics": {"dl": sc["numerics.dl"], "dt": sc["numerics.dt"]},
           "coil": coil,
           "sim_time_s": res.sim_time_s, "steps": res.steps, "status": res.status.value, "message": res.message,
           "metrics": {k: v for k, v in res.metrics.items() if not isinstance(v, (list, dict))}}
    print(json.dumps(rec, indent=1, default=str), flush=True)
    path = out / "results.json"
    allr = json.loads(path.read_text()) if path.exists() else {}
    allr[name] = rec
    path.write_text(json.dumps(allr, indent=1, default=str))
    return rec


def plot(out: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    allr = json.loads((out / "results.json").read_text())
    lgb = scales.gravito_bending_length(1.6e-3, 1.3e6, 1180.0)
    names = [n for n in allr if (out / f"{n}.npy").exists()]
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)), squeeze=False)
    for ax, n in zip(axes[:, 0], names):
        tr = np.load(out / f"{n}.npy") / lgb
        ax.plot(tr[:, 0], tr[:, 1], lw=0.8)
        ax.set_aspect("equal")
        m = allr[n]["metrics"]
        ax.set_title(f"{n}: eps = {allr[n]['derived']['epsilon']:.2f}, pattern = {m.get('pattern')}, "
                     f"A = {m.get('amplitude_bar')}, lambda = {m.get('wavelength_bar')}", fontsize=8)
        ax.set_xlabel("x / L_gb (belt frame)")
        ax.set_ylabel("y / L_gb")
    fig.tight_layout()
    fig.savefig(out / "traces.png", dpi=90)
    eps_cases = [n for n in names if (n.startswith("eps_") or n == "meander")
                 and allr[n]["metrics"].get("amplitude_bar")]
    if eps_cases:
        e = np.array([allr[n]["derived"]["epsilon"] for n in eps_cases])
        A = np.array([allr[n]["metrics"]["amplitude_bar"] for n in eps_cases])
        lam = np.array([allr[n]["metrics"]["wavelength_bar"] for n in eps_cases])
        H_bar = allr[eps_cases[0]]["derived"]["H_bar"]
        fig = _eps_panels(e, A, lam, H_bar, "DER", eps_min=0.02, title="DER at 40 L_gb deposited: not steady (see report)")
        fig.savefig(out / "meander_eps.png", dpi=90)
    print(f"figures in {out}")


def _eps_panels(e, A, lam, h_bar: float, label: str, *, eps_min: float, a_ticks=None, title: str | None = None):
    """Fig. 4C-D: the DER's semi-amplitude A and wavelength lambda [L_gb] against eps over Eqs. 4 and 6 (A),
    Eq. S12 and Eq. 5 (lambda) at H_bar; a_ticks: the A axis ticks. Returns the figure."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ee = np.linspace(eps_min, 0.5, 100)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    a1.loglog(e, A, "o", label=label)
    a1.loglog(ee, amplitude_eq4(ee, h_bar), "-", label=r"$\bar A_0\,\epsilon^{1/2}$ (Eq. 4, 6)")
    a1.xaxis.set_minor_formatter(NullFormatter())
    a1.xaxis.set_major_formatter(ScalarFormatter())
    a1.set_xticks([0.05, 0.1, 0.2, 0.4])
    if a_ticks:
        a1.yaxis.set_minor_formatter(NullFormatter())
        a1.yaxis.set_major_formatter(ScalarFormatter())
        a1.set_yticks(a_ticks)
    a1.set_xlabel("eps")
    a1.set_ylabel("A / L_gb (semi-amplitude)")
    if title:
        a1.set_title(title, fontsize=8)
    a1.legend(fontsize=8)
    a2.plot(e, lam, "o", label=label)
    a2.plot(ee, amplitude_eq4(1.0, h_bar) * f_eps(ee), "-", label=r"$\bar A_0 f(\epsilon)$ (Eq. S12)")
    a2.plot(ee, wavelength_eq6(ee, h_bar), "--", label="Eq. 5")
    a2.set_xlabel("eps")
    a2.set_ylabel("lambda / L_gb")
    a2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _stored_cases(dirs):
    """(folder, case name, record) of every case in the folders' results.json that has its trace (NAME.npy)."""
    for d in map(Path, dirs):
        if not (d / "results.json").exists():
            continue
        for n, rec in json.loads((d / "results.json").read_text()).items():
            if (d / f"{n}.npy").exists():
                yield d, n, rec


def _case_dl(rec) -> float:
    """numerics.dl [m] a stored case ran at: recorded since the presets moved to 10 mm; for older records the
    override, else the preset default of that time (5 mm)."""
    return rec.get("numerics", {}).get("dl") or rec["overrides"].get("numerics.dl", 5e-3)


def plot_eps(dirs, out: Path):
    """Fig. 4C/D from the stored belt cases of the given folders: semi-amplitude and wavelength of the last
    40 L_gb (coilbench.patterns.reproduction.meander_analysis) against Eq. 4/6 and Eq. S12, fitted exponent, traces."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    for d, n, rec in _stored_cases(dirs):
        eps = rec["derived"]["epsilon"]
        if not 0 < eps < 1:
            continue
        tr = np.load(d / f"{n}.npy")
        lgb = rec["derived"]["Lgb_m"]
        m = meander_analysis(tr, lgb)
        h_bar = rec["derived"]["H_bar"]
        rows.append({"case": f"{d.name}/{n}", "eps": eps, "dl_bar": _case_dl(rec) / lgb,
                     "deposited_bar": float(np.sum(np.linalg.norm(np.diff(tr, axis=0), axis=1)) / lgb),
                     "A_bar": m["amplitude_bar"], "A_halves": m["amplitude_halves_bar"],
                     "A_paper": float(amplitude_eq4(eps, h_bar)), "lambda_bar": m["wavelength_bar"],
                     "lambda_S12": float(amplitude_eq4(1.0, h_bar) * f_eps(eps)),
                     "lambda_eq5": float(wavelength_eq6(eps, h_bar)), "tr": tr / lgb})
    rows.sort(key=lambda r: r["eps"])
    for r in rows:
        print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items() if k != "tr"})
    good = [r for r in rows if r["A_bar"] is not None]
    if len(good) >= 2:
        e = np.array([r["eps"] for r in good])
        A = np.array([r["A_bar"] for r in good])
        slope, icpt = np.polyfit(np.log(e), np.log(A), 1)
        print(f"fitted A ~ eps^{slope:.3f} (A0 = {math.exp(icpt):.3f}) over eps = {e.min():.3f}..{e.max():.3f}")
    fig = _eps_panels([r["eps"] for r in good], [r["A_bar"] for r in good], [r["lambda_bar"] for r in good], 15.15,
                      "DER, last 40 L_gb", eps_min=0.03, a_ticks=[0.6, 1.0, 1.5, 2.0])
    fig.savefig(out / "fig4cd_meander.png", dpi=90)
    if rows:
        fig, axes = plt.subplots(len(rows), 1, figsize=(11, 1.6 * len(rows)), squeeze=False)
        for ax, r in zip(axes[:, 0], rows):
            ax.plot(r["tr"][:, 0], r["tr"][:, 1], lw=0.6)
            ax.set_aspect("equal")
            ax.set_title(f"{r['case']}: eps = {r['eps']:.3f}, A = {r['A_bar']}, lambda = {r['lambda_bar']}", fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "meander_traces.png", dpi=80)
    print(f"figures in {out}")


def plot_static(dirs, out: Path):
    """Fig. 2C (R_C against R_n with Eq. 3) and the inversion diagnostics (trace curvature, heel twist) of
    every stored vb = 0 case (static*, kappa_*) in the given result folders."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = []
    for d in dirs:
        d = Path(d)
        allr = json.loads((d / "results.json").read_text()) if (d / "results.json").exists() else {}
        for n, rec in allr.items():
            if rec["derived"]["epsilon"] != 1.0 or not (d / f"{n}.npy").exists():
                continue
            lgb = rec["derived"]["Lgb_m"]
            ser = dict(np.load(d / f"{n}_series.npz"))
            c = coil_analysis(np.load(d / f"{n}.npy"), lgb, ser)
            cases.append((n, rec, c, np.load(d / f"{n}.npy") / lgb, ser))
    if not cases:
        print("no static cases")
        return
    rows = []
    for n, rec, c, _, _ in cases:
        kb = rec["derived"]["kappa_n_bar"]
        rows.append({"case": n, "dl_bar": _case_dl(rec) / rec["derived"]["Lgb_m"],
                     "H_bar": rec["derived"]["H_bar"], "kappa_n_bar": kb, "R_C_bar": c["coil_radius_bar"],
                     "R_C_range": [c["coil_radius_min_bar"], c["coil_radius_max_bar"]],
                     "eq3_R_C_bar": eq3_coil_radius_bar(kb), "inversions": c["inversions"],
                     "inversion_s_bar": c["inversion_s_bar"], "L_inv_bar": c["inversion_length_bar"],
                     "heel_twist_abs_max_bar": c.get("heel_twist_abs_max_bar"), "deposited_bar": c["deposited_bar"]})
        print(json.dumps(rows[-1]))
    (out / "static_table.json").write_text(json.dumps(rows, indent=1))
    fig, ax = plt.subplots(figsize=(5, 4))
    rn = np.linspace(0.9, 12, 200)
    ax.plot(rn, [eq3_coil_radius_bar(1 / r) for r in rn], "-", label="Eq. 3")
    for r in rows:
        if abs(r["H_bar"] - 15.15) > 0.5:  # Fig. 2C is at H_bar = 15
            continue
        kb = r["kappa_n_bar"]
        x = 1 / kb if kb > 0 else 12.0
        ax.errorbar([x], [r["R_C_bar"]], yerr=[[r["R_C_bar"] - r["R_C_range"][0]], [r["R_C_range"][1] - r["R_C_bar"]]],
                    fmt="o", capsize=3, label=f"DER {r['case']} (dl = L_gb/{1 / r['dl_bar']:.1f})")
    _finish(fig, ax, out / "fig2c_radius_mean_curvature.png", "R_n / L_gb  (kappa_n = 0 plotted at 12)",
            "R_C / L_gb (1/mean|curvature|; bars 5-95 %)", "Fig. 2C, H_bar = 15: DER vs Eq. 3", legend_size=6)
    fig, axes = plt.subplots(len(cases), 3, figsize=(12, 2.6 * len(cases)), squeeze=False)
    for ax, (n, rec, c, tr, ser) in zip(axes, cases):
        ax[0].plot(tr[:, 0], tr[:, 1], lw=0.5)
        ax[0].set_aspect("equal")
        ax[0].set_title(f"{n}: kappa_n_bar = {rec['derived']['kappa_n_bar']:.2f}, trace / L_gb", fontsize=8)
        ax[1].plot(ser["t"], ser["heel_twist_bar"])
        ax[1].set_xlabel("t [s]", fontsize=8)
        ax[1].set_title("heel twist * L_gb", fontsize=8)
        d = np.diff(tr, axis=0)
        ds = np.linalg.norm(d, axis=1)
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        s = np.cumsum(ds)
        w = max(1, int(round(1 / ds.mean())))
        ax[2].plot(0.5 * (s[w:] + s[:-w]), (ang[w:] - ang[:-w]) / (s[w:] - s[:-w]), lw=0.8)
        for si in c["inversion_s_bar"]:
            ax[2].axvline(si, color="r", lw=0.6)
        ax[2].set_xlabel("deposited arclength / L_gb", fontsize=8)
        ax[2].set_title(f"trace curvature * L_gb; {c['inversions']} inversions (red)", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "static_inversions.png", dpi=80)
    print(f"figures in {out}")


FIG2C_DEFS = (("mean_abs_curvature", "1 / mean|k| (1 L_gb window)", "o"),
              ("loop_fit", "circle fit per loop (geometric radius)", "s"),
              ("loop_half_extent", "half the loop's largest extent", "^"),
              ("zero_twist", "zero coiling-sense heel twist (linear fit of |k|)", "D"))


def fig2c_table(dirs, h_bar=15.15, tol=0.5):
    """Every stored vb = 0 case at H_bar = h_bar (+- tol) of the folders: coilbench.patterns.reproduction.loop_analysis
    (all R_C definitions) against Eq. 3. Diagnostic variants (gj_factor, nozzle, twist off, other seeds) are
    returned too, flagged by ``variant`` (None for the paper's model at the preset's seed)."""
    rows = []
    for d, n, rec in _stored_cases(dirs):
        if rec["derived"]["epsilon"] != 1.0:
            continue
        if abs(rec["derived"]["H_bar"] - h_bar) > tol:
            continue
        ov = rec["overrides"]
        diag = rec.get("diagnostic", {"gj_factor": 1.0, "nozzle": "clamped"})
        var = []
        if diag["gj_factor"] != 1.0:
            var.append(f"GJ x {diag['gj_factor']:g}")
        if diag["nozzle"] != "clamped":
            var.append(f"nozzle {diag['nozzle']}")
        for k, val in ov.items():
            if k not in ("numerics.dl", "numerics.dt", "rod.kappa_n"):
                var.append(f"{k}={val}")
        lgb = rec["derived"]["Lgb_m"]
        ser = dict(np.load(d / f"{n}_series.npz"))
        twist_ok = ov.get("run.twist", True) is not False  # twist off: the heel "twist" is no material twist
        la = loop_analysis(np.load(d / f"{n}.npy"), lgb,
                           ser if twist_ok else {k: v for k, v in ser.items() if k != "heel_twist_bar"},
                           ov.get("numerics.dl"))
        kb = rec["derived"]["kappa_n_bar"]
        eq3 = eq3_coil_radius_bar(kb)
        row = {"case": f"{d.name}/{n}", "variant": ", ".join(var) or None, "kappa_n_bar": kb,
               "R_n_bar": (1 / kb) if kb > 0 else None, "H_bar": rec["derived"]["H_bar"],
               "dl_bar": ov.get("numerics.dl", float("nan")) / lgb, "dt_s": ov.get("numerics.dt"),
               "deposited_bar": la["coil"]["deposited_bar"], "inversions": la["coil"]["inversions"],
               "inversion_s_bar": la["coil"]["inversion_s_bar"], "eq3_R_C_bar": eq3, "R": la["R"],
               "err_pct": {k: (100 * (v["value"] / eq3 - 1) if v.get("value") else None) for k, v in la["R"].items()},
               "heel_twist_abs_max_bar": float(np.max(np.abs(ser["heel_twist_bar"]))) if twist_ok else None,
               "loops": la["loops"], "samples": la.get("samples")}
        rows.append(row)
    rows.sort(key=lambda r: (r["variant"] or "", r["kappa_n_bar"]))
    return rows


def plot_fig2c(dirs, out: Path, h_bar=15.15):
    """Fig. 2C: R_C against R_n at H_bar = 15 for the paper's model (no diagnostic variant), each definition of
    FIG2C_DEFS with its 5-95 % range as error bars (zero_twist only where zero twist was inside the measured
    range), over Eq. 3, and the free-nozzle diagnostic variant (open circles) if present; the table of every
    case (all variants) to
    out/fig2c_table.json, and the per-sample curvature against the coiling-sense heel twist to
    out/fig2c_twist.png."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = fig2c_table(dirs, h_bar)
    if not rows:
        print("no static cases")
        return rows
    keys = ("mean_abs_curvature", "median_abs_curvature", "loop_turn", "loop_fit", "loop_half_extent",
            "first_loop_after_inversion", "zero_twist", "contact_distance")
    print(f"{'case':34s} {'variant':28s} kn    Eq3   " + " ".join(f"{k[:12]:>14s}" for k in keys))
    for r in rows:
        cells = []
        for k in keys:
            v = r["R"].get(k, {}).get("value")
            cells.append(f"{v:6.3f} ({r['err_pct'][k]:+4.0f}%)" if v else f"{'-':>14s}")
        print(f"{r['case'][-34:]:34s} {str(r['variant'])[:28]:28s} {r['kappa_n_bar']:.2f} {r['eq3_R_C_bar']:.3f} "
              + " ".join(cells))
    (out / "fig2c_table.json").write_text(json.dumps([{k: v for k, v in r.items() if k != "samples"} for r in rows],
                                                      indent=1))
    def longest(variant):  # of several runs of one variant at one kappa_n_bar, the longest
        best = {}
        for r in rows:
            if r["variant"] == variant and (r["kappa_n_bar"] not in best
                                            or r["deposited_bar"] > best[r["kappa_n_bar"]]["deposited_bar"]):
                best[r["kappa_n_bar"]] = r
        return [best[k] for k in sorted(best)]
    base = longest(None)  # the paper's model
    x_inf = 14.0
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    rn = np.linspace(0.8, 12.5, 300)
    ax.plot(rn, [eq3_coil_radius_bar(1 / x) for x in rn], "k-", lw=1.2, label="Eq. 3 (c = 0.5)")
    ax.plot([x_inf], [2.0], "k*", ms=9, label="Eq. 3, straight rod (R_C = 2)")
    ax.fill_between(rn, [0.9 * eq3_coil_radius_bar(1 / x) for x in rn], [1.1 * eq3_coil_radius_bar(1 / x) for x in rn],
                    color="0.85", lw=0, label="Eq. 3 +- 10 % (issue's tolerance)")
    for j, (k, lab, mk) in enumerate(FIG2C_DEFS):
        xs, ys, lo, hi = [], [], [], []
        for r in base:
            v = r["R"].get(k)
            if not v or v.get("value") is None or v.get("extrapolated"):  # zero twist outside the measured range
                continue
            x = (r["R_n_bar"] if r["R_n_bar"] else x_inf) * (1 + 0.025 * (j - 1.5))
            xs.append(x)
            ys.append(v["value"])
            rg = v.get("range") or [None, None]
            lo.append(v["value"] - rg[0] if rg[0] is not None else 0.0)
            hi.append(rg[1] - v["value"] if rg[1] is not None else 0.0)
        if xs:
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt=mk, ms=5, capsize=2.5, lw=0.8, label=f"DER: {lab}")
    free = longest("nozzle free")
    if free:
        xs = [(r["R_n_bar"] if r["R_n_bar"] else x_inf) for r in free]
        v = [r["R"]["loop_fit"] for r in free]
        ax.errorbar(xs, [q["value"] for q in v], yerr=[[q["value"] - q["range"][0] for q in v],
                                                       [q["range"][1] - q["value"] for q in v]],
                    fmt="o", mfc="none", mec="m", ecolor="m", ms=7, capsize=2.5, lw=0.8,
                    label="DIAGNOSTIC (not the paper's nozzle): rod free to spin\nin the nozzle, circle fit per loop")
    ax.set_xscale("log")
    ticks = [1, 2, 3, 5, 10, x_inf]
    ax.set_xticks(ticks)
    ax.set_xticklabels(["1", "2", "3", "5", "10", "inf"])
    ax.minorticks_off()
    ax.set_xlim(0.85, 16)
    ax.set_ylim(0, 3.2)
    ax.set_xlabel("R_n / L_gb = 1 / kappa_n_bar  (straight rod at 'inf')")
    ax.set_ylabel("R_C / L_gb")
    dl = base[0]["dl_bar"] if base else float("nan")
    ax.set_title(f"Fig. 2C: DER static coiling, H_bar = {h_bar:.1f}, dl = L_gb/{1 / dl:.1f}, dt = 10 ms\n"
                 "bars: 5-95 % of the samples (curvature) or of the loops; zero twist: no bars, only where\n"
                 "zero was inside the measured twist range (kappa_n_bar >= 0.43: inversion cycles)",
                 fontsize=8)
    ax.legend(fontsize=6.5, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig2c_radius.png", dpi=110)
    plt.close(fig)
    # curvature against the coiling-sense heel twist
    tw_rows = [r for r in base if r["samples"]]
    if tw_rows:
        fig, ax = plt.subplots(figsize=(6.4, 4.6))
        for r in tw_rows:
            sm = r["samples"]
            far = np.asarray(sm["far_from_inversion"], dtype=bool)
            tw = np.asarray(sm["twist_coil_bar"])[far]
            ak = np.asarray(sm["abs_k_bar"])[far]
            l, = ax.plot(tw, ak, ".", ms=2.5, alpha=0.6, label=f"kappa_n_bar = {r['kappa_n_bar']:.2f}")
            z = r["R"].get("zero_twist")
            if z and z.get("value"):
                xx = np.array(z["tw_range"])
                ax.plot(xx, 1 / z["value"] + z["slope"] * xx, "-", color=l.get_color(), lw=1)
            ax.plot([0], [1 / r["eq3_R_C_bar"]], "*", color=l.get_color(), ms=10, mec="k", mew=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("coiling-sense heel twist  -theta'_heel L_gb sign(k)  at deposition")
        ax.set_ylabel("|trace curvature| L_gb (1 L_gb window)")
        ax.set_title("DER, H_bar = 15: curvature vs heel twist (>= 1 L_gb from inversions);\n"
                     "lines: least-squares fits; stars: Eq. 3 kappa_C (at zero twist)", fontsize=8)
        ax.legend(fontsize=6.5)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "fig2c_twist.png", dpi=110)
        plt.close(fig)
    print(f"figures: {out / 'fig2c_radius.png'}, {out / 'fig2c_twist.png'}")
    return rows


def _amplitude_envelope(tr_bar, x_switch, floor_bar):
    """Half peak-to-peak amplitudes (x'_k, a_k) of y along the trace after the switch point.

    tr_bar: trace (n, 2) / L_gb in deposition order; x' = x_switch - x (the deposited rod moves to -x in the
    belt frame, so x' is the distance along the belt from the switch point). Extrema of y by find_peaks
    (prominence 1e-4 L_gb); a_k = |y(e_k+1) - y(e_k)| / 2 at x'_k = midpoint of the two extrema (insensitive
    to a y offset of the final straight trace). Pairs are kept while a_k > floor_bar."""
    from scipy.signal import find_peaks
    y = tr_bar[:, 1]
    xp = x_switch - tr_bar[:, 0]
    ip, _ = find_peaks(y, prominence=1e-4)
    im, _ = find_peaks(-y, prominence=1e-4)
    ext = np.sort(np.concatenate([ip, im]))
    if ext.size < 2:
        return np.zeros(0), np.zeros(0)
    a = 0.5 * np.abs(np.diff(y[ext]))
    xm = 0.5 * (xp[ext[1:]] + xp[ext[:-1]])
    keep = a > floor_bar
    if not np.all(keep):  # stop at the first pair below the floor
        stop = int(np.argmin(keep))
        a, xm = a[:stop], xm[:stop]
    return xm, a


def fit_decay(xm, a, x_min=0.0, a_max=np.inf):
    """Least-squares line ln a = ln A - x'/tau over the pairs from the largest amplitude at x' >= x_min (and
    a <= a_max) to the end. Returns dict(tau, tau_err (1 sigma from the slope's standard error), A, n, x_range)
    or None."""
    sel = np.flatnonzero((xm >= x_min) & (a <= a_max))
    if sel.size < 3:
        return None
    i0 = sel[int(np.argmax(a[sel]))]
    xs, ys = xm[i0:], np.log(a[i0:])
    if xs.size < 3:
        return None
    (slope, icpt), cov = np.polyfit(xs, ys, 1, cov=True)
    tau = -1.0 / slope
    return {"tau_bar": float(tau), "tau_err_bar": float(np.sqrt(cov[0, 0]) / slope ** 2), "A_bar": float(np.exp(icpt)),
            "n_pairs": int(xs.size), "x_range_bar": [float(xs[0]), float(xs[-1])],
            "rms_log_residual": float(np.sqrt(np.mean((ys - (slope * xs + icpt)) ** 2)))}


def _run_or_reuse(name, overrides, out: Path):
    """coilbench.runner.run_scene of belt-meander with overrides into out/name, unless a finished ok run with the
    same parameters is there already. Returns its summary."""
    d = out / name
    sc = load_scene("belt-meander", overrides)
    f = d / "summary.json"
    if f.exists():
        old = json.loads(f.read_text())
        init = sc.params.get("run.initial_state")
        fresh = init is None or Path(init).stat().st_mtime < f.stat().st_mtime  # not continued from a newer state
        def der(params):  # the keys the DER reads (other backends' sections may change meanwhile)
            return {k: v for k, v in params.items() if not k.startswith("mujoco.")}
        if old.get("status") == "ok" and der(old.get("params", {})) == der(json.loads(json.dumps(sc.params))) and fresh:
            print(f"{name}: reusing {d}", flush=True)
            return old
    with Stopwatch() as sw:
        summ = run_scene(sc, "der", d, quiet=True).summary
    print(f"{name}: {summ['status']} in {sw.wall_s:.0f} s wall ({sw.cpu_s:.0f} s CPU), sim to {summ['sim_time_s']:.1f} s, "
          f"{summ['message']}", flush=True)
    if summ["status"] != "ok":
        raise SystemExit(f"{name}: run not ok: {summ['message']}")
    return summ


def tau(eps_list, num, out: Path, first_lgb: float, step_lgb: float, decay_lgb: float, sanity_lgb: float):
    """Fig. 4E protocol. A chain of steady meanders, largest eps first: the first from the initial rod
    (first_lgb L_gb deposited after the heel), each next eps continuing the previous one's state
    (run.initial_state) for step_lgb L_gb. From each steady state a decay run continues with belt.speed = v
    (eps = 0) for decay_lgb L_gb. Plus a from-scratch eps = 0 run (sanity: straight trace, steady heel).
    Runs are stored in out/NAME (reused when present with the same parameters); analysis: :func:`tau_plot`."""
    v = load_scene("belt-meander", num)["deploy.speed"]
    lgb = load_scene("belt-meander", num).derived()["Lgb_m"]
    H = load_scene("belt-meander", num)["deploy.height"]
    prev = None
    for e in sorted(eps_list, reverse=True):
        vb = scales.belt_speed_for_epsilon(e, v)
        name = f"eps_{e:.3f}_steady"
        if prev is None:
            ov = {**num, "belt.speed": vb, "run.duration": (first_lgb * lgb + H) / v}
        else:
            ov = {**num, "belt.speed": vb, "run.duration": step_lgb * lgb / v,
                  "run.initial_state": str((out / prev / "final_state.npz").resolve())}
        _run_or_reuse(name, ov, out)
        _run_or_reuse(f"eps_{e:.3f}_decay", {**num, "belt.speed": v, "run.duration": decay_lgb * lgb / v,
                                             "run.initial_state": str((out / name / "final_state.npz").resolve())}, out)
        prev = name
    if sanity_lgb > 0:
        _run_or_reuse("eps_0_scratch", {**num, "belt.speed": v, "run.duration": (sanity_lgb * lgb + H) / v}, out)
    tau_plot(out)


def _load_trace(d: Path):
    return np.loadtxt(d / "trace.csv", delimiter=",", skiprows=1).reshape(-1, 2)


def tau_plot(out: Path, floor_bar: float = 2e-3):
    """Analyse the runs of :func:`tau`: per eps the steadiness of the meander before the switch (meander_analysis
    on the last 30 L_gb, and on its halves), the decay fit (fit_decay on _amplitude_envelope) and the fit
    tau ~ eps^-a (least squares in log-log, 1-sigma from the slope's standard error); the eps = 0 sanity
    run (lateral extent of the trace, lab-frame motion of the contact point over the last half). Writes
    out/tau.json and out/fig4e_tau.png."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    for d in sorted(out.glob("eps_*_decay")):
        e = float(d.name.split("_")[1])
        sd = out / f"eps_{e:.3f}_steady"
        if not (d / "summary.json").exists():
            continue
        summ = json.loads((d / "summary.json").read_text())
        lgb = summ["derived"]["Lgb_m"]
        st, dec = _load_trace(sd) / lgb, _load_trace(d) / lgb
        x_sw = summ["metrics"]["start_contact_x_m"] / lgb
        steady = meander_analysis(st * lgb, lgb, last_bar=30.0)
        xm, a = _amplitude_envelope(np.vstack([st[-40:], dec]), x_sw, floor_bar)
        fit = fit_decay(xm, a)
        a_st = steady["amplitude_bar"] or np.inf
        fit_tail = fit_decay(xm, a, a_max=0.5 * a_st)  # only the pairs below half the steady amplitude
        rows.append({"eps": e, "steady": steady, "fit": fit, "fit_tail": fit_tail, "x_switch_bar": x_sw, "xm": xm, "a": a,
                     "st": st, "dec": dec, "decay_deposited_bar":
                         float(np.sum(np.linalg.norm(np.diff(dec, axis=0), axis=1)))})
    rows.sort(key=lambda r: r["eps"])
    res = {"cases": [], "exponent": None}
    for r in rows:
        f = r["fit"]
        print(f"eps = {r['eps']:.3f}: steady A (last 30 L_gb) = {r['steady']['amplitude_bar']}, halves "
              f"{r['steady']['amplitude_halves_bar']}; tau = {f and round(f['tau_bar'], 3)} +/- "
              f"{f and round(f['tau_err_bar'], 3)} L_gb over {f and f['n_pairs']} half-periods, x' in "
              f"{f and [round(x, 2) for x in f['x_range_bar']]}, rms log residual {f and round(f['rms_log_residual'], 3)}")
        ft = r["fit_tail"]
        print(f"    tail window (a < A_steady/2): tau = {ft and round(ft['tau_bar'], 3)} +/- "
              f"{ft and round(ft['tau_err_bar'], 3)} over {ft and ft['n_pairs']} half-periods")
        res["cases"].append({k: r[k] for k in ("eps", "steady", "fit", "fit_tail", "x_switch_bar",
                                               "decay_deposited_bar")})
        res["cases"][-1]["envelope"] = {"x_bar": r["xm"].tolist(), "a_bar": r["a"].tolist()}
    good = [r for r in rows if r["fit"] is not None]
    if len(good) >= 2:
        le = np.log([r["eps"] for r in good])
        lt = np.log([r["fit"]["tau_bar"] for r in good])
        w = None
        if len(good) >= 3:
            (sl, ic), cov = np.polyfit(le, lt, 1, cov=True)
            err = float(np.sqrt(cov[0, 0]))
        else:
            sl, ic = np.polyfit(le, lt, 1)
            err = None
        res["exponent"] = {"a": float(-sl), "a_err": err, "prefactor_bar": float(np.exp(ic)),
                           "eps": [r["eps"] for r in good], "paper": "0.47-0.49 (+/- 0.05-0.06)"}
        del w
        print(f"tau ~ eps^-a: a = {-sl:.3f} +/- {err if err is None else round(err, 3)} (1 sigma, {len(good)} points); "
              f"tau(eps) = {np.exp(ic):.3f} eps^{sl:.3f} L_gb  (paper a = 0.47-0.49)")
        tail = [r for r in rows if r["fit_tail"] is not None]
        if len(tail) >= 3:
            (sl2, ic2), cov2 = np.polyfit(np.log([r["eps"] for r in tail]),
                                          np.log([r["fit_tail"]["tau_bar"] for r in tail]), 1, cov=True)
            res["exponent_tail"] = {"a": float(-sl2), "a_err": float(np.sqrt(cov2[0, 0])),
                                    "eps": [r["eps"] for r in tail]}
            print(f"tail window: a = {-sl2:.3f} +/- {np.sqrt(cov2[0, 0]):.3f}")
    san = out / "eps_0_scratch"
    if (san / "summary.json").exists():
        ss = json.loads((san / "summary.json").read_text())
        lgb = ss["derived"]["Lgb_m"]
        tr = _load_trace(san) / lgb
        ser = dict(np.load(san / "series.npz"))
        half = ser["t"] >= 0.5 * ser["t"][-1]
        lab_x = ser["contact_x"][half] / lgb + ss["params"]["belt.speed"] * ser["t"][half] / lgb
        lab_y = ser["contact_y"][half] / lgb
        rest = tr[tr.shape[0] // 3:]
        s_tr = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr, axis=0), axis=1))])
        res["sanity_eps0"] = {"deposited_bar": float(np.sum(np.linalg.norm(np.diff(tr, axis=0), axis=1))),
                              "y_range_last_two_thirds_bar": float(np.ptp(rest[:, 1])),
                              "y_range_all_bar": float(np.ptp(tr[:, 1])),
                              "y_range_last_10_lgb_bar": float(np.ptp(tr[s_tr >= s_tr[-1] - 10.0][:, 1])),
                              "contact_lab_x_range_last_half_bar": float(np.ptp(lab_x)),
                              "contact_lab_x_mean_last_half_bar": float(np.mean(lab_x)),
                              "contact_y_range_last_half_bar": float(np.ptp(lab_y)),
                              "heel_twist_range_last_half": float(np.ptp(ser["heel_twist_bar"][half])),
                              "pattern": ss["metrics"].get("pattern")}
        print("eps = 0 from scratch:", json.dumps(res["sanity_eps0"]))
    (out / "tau.json").write_text(json.dumps(res, indent=1))
    if not rows:
        print("no decay runs")
        return res
    fig = plt.figure(figsize=(12, 7.5))
    gs = fig.add_gridspec(2, 2)
    ax0 = fig.add_subplot(gs[0, :])
    for k, r in enumerate(rows):
        tr = np.vstack([r["st"], r["dec"]])
        xp = r["x_switch_bar"] - tr[:, 0]
        m = (xp > -25) & (xp < 60)
        ax0.plot(xp[m], tr[m, 1] - 3.0 * k, lw=0.7, label=f"eps = {r['eps']:.2f} -> 0")
    ax0.axvline(0, color="k", lw=0.6)
    ax0.set_xlabel("x' / L_gb (belt frame, from the contact point at the switch)")
    ax0.set_ylabel("y / L_gb (offset 3 per case)")
    ax0.set_title("DER traces: steady meander, belt speed stepped to v (eps = 0) at x' = 0", fontsize=9)
    ax0.legend(fontsize=7, loc="upper right")
    ax1 = fig.add_subplot(gs[1, 0])
    for r in rows:
        l, = ax1.semilogy(r["xm"], r["a"], "o", ms=3, label=f"eps = {r['eps']:.2f}")
        f = r["fit"]
        if f:
            xx = np.linspace(*f["x_range_bar"], 50)
            ax1.semilogy(xx, f["A_bar"] * np.exp(-xx / f["tau_bar"]), "-", color=l.get_color(), lw=0.8)
    ax1.set_xlabel("x' / L_gb")
    ax1.set_ylabel("half peak-to-peak |y| / L_gb")
    ax1.set_title("amplitude after the switch; lines: A exp(-x'/tau) fits", fontsize=9)
    ax1.legend(fontsize=7)
    ax2 = fig.add_subplot(gs[1, 1])
    if good:
        ee = np.array([r["eps"] for r in good])
        tt = np.array([r["fit"]["tau_bar"] for r in good])
        te = np.array([r["fit"]["tau_err_bar"] for r in good])
        ax2.errorbar(ee, tt, yerr=te, fmt="o", capsize=3, label="DER")
        if res["exponent"]:
            x = np.linspace(ee.min() * 0.9, ee.max() * 1.1, 50)
            ex = res["exponent"]
            ax2.plot(x, ex["prefactor_bar"] * x ** (-ex["a"]), "-",
                     label=f"fit: a = {ex['a']:.2f}" + (f" +/- {ex['a_err']:.2f}" if ex["a_err"] else ""))
            gm = np.exp(np.mean(np.log(tt)) + 0.48 * np.mean(np.log(ee)))
            ax2.plot(x, gm * x ** -0.48, "--", label="slope a = 0.48 (paper 0.47-0.49)")
        ax2.set_xscale("log")
        ax2.set_yscale("log")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        for axis in (ax2.xaxis, ax2.yaxis):
            axis.set_minor_formatter(NullFormatter())
            axis.set_major_formatter(ScalarFormatter())
        ax2.set_xticks(list(ee))
        ax2.set_yticks([t for t in (2, 3, 4, 5, 6, 7, 8, 10, 12, 15, 20) if 0.7 * tt.min() <= t <= 1.4 * tt.max()])
    _finish(fig, ax2, out / "fig4e_tau.png", "eps before the switch", "tau / L_gb", "Fig. 4E: decay length against eps",
            legend_size=7)
    print(f"figure: {out / 'fig4e_tau.png'}")
    return res


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["meander", "static", "curved", "notwist", "eps", "kappa", "plot", "plot-static",
                                     "plot-eps", "tau", "tau-plot", "fig2c"])
    ap.add_argument("eps", nargs="*", type=float, help="eps values (eps) or kappa_n_bar values (kappa)")
    ap.add_argument("--dl", type=float)
    ap.add_argument("--dt", type=float)
    ap.add_argument("--lgb-deposited", type=float, default=40.0)
    ap.add_argument("--out", default="runs/der_repro")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra scene override (float or true/false), e.g. --set belt.stick_speed=1e-5")
    ap.add_argument("--from", dest="src", action="append", default=[], help="plot-static: result folders")
    ap.add_argument("--name", help="case name suffix for the stored results (variants of a case)")
    ap.add_argument("--h-bar", type=float, default=15.15, help="fig2c: the deployment height H/L_gb of the cases")
    ap.add_argument("--first-lgb", type=float, default=60.0, help="tau: L_gb deposited by the first (largest eps) meander")
    ap.add_argument("--step-lgb", type=float, default=30.0, help="tau: L_gb deposited after each eps step down the chain")
    ap.add_argument("--decay-lgb", type=float, default=25.0, help="tau: L_gb deposited after the switch to eps = 0")
    ap.add_argument("--sanity-lgb", type=float, default=20.0, help="tau: L_gb of the from-scratch eps = 0 run (0: none)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    num = {}
    if a.dl:
        num["numerics.dl"] = a.dl
    if a.dt:
        num["numerics.dt"] = a.dt
    for kv in a.set:
        k, _, val = kv.partition("=")
        num[k] = {"true": True, "false": False}.get(val.lower(), None) if val.lower() in ("true", "false") \
            else float(val)
    sfx = f"_{a.name}" if a.name else ""
    if a.what == "meander":
        run_case("meander" + sfx, "belt-meander", num, out, a.lgb_deposited)
    elif a.what == "static":
        run_case("static" + sfx, "belt-static", num, out, a.lgb_deposited)
    elif a.what == "curved":
        run_case("static_curved" + sfx, "belt-static-curved", num, out, a.lgb_deposited)
    elif a.what == "notwist":
        run_case("meander_notwist", "belt-meander", {**num, "run.twist": False}, out, a.lgb_deposited)
    elif a.what == "eps":
        for e in a.eps:
            vb = scales.belt_speed_for_epsilon(e, 0.023)
            run_case(f"eps_{e:.3f}", "belt-meander", {**num, "belt.speed": vb}, out, a.lgb_deposited)
    elif a.what == "kappa":
        for kb in a.eps:  # static coiling (vb = 0) of a rod of natural curvature kappa_n_bar = kb
            run_case(f"kappa_{kb:.3f}{sfx}", "belt-static-curved", {**num, "rod.kappa_n": kb / LGB_PRESET}, out,
                     a.lgb_deposited)
    elif a.what == "tau":
        tau(a.eps or [0.1, 0.2, 0.3, 0.4], num, out, a.first_lgb, a.step_lgb, a.decay_lgb, a.sanity_lgb)
    elif a.what == "tau-plot":
        tau_plot(out)
    elif a.what == "plot-eps":
        plot_eps(a.src or [out], out)
    elif a.what == "plot-static":
        plot_static(a.src or [out], out)
    elif a.what == "fig2c":
        plot_fig2c(a.src or [out], out, a.h_bar)
    else:
        plot(out)


if __name__ == "__main__":
    main()
