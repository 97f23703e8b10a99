#!/usr/bin/env python3
"""Full-size reproductions of the coiling study with the DER backend (issue 3, list items 1, 3, 4, 6).

Each case is a belt preset with overrides; results (metrics, wall time) go to OUT/results.json, traces
to OUT/CASE.npy, and figures to OUT/*.png.

    nice python tools/der_belt_repro.py meander            # belt-meander, 40 L_gb deposited
    nice python tools/der_belt_repro.py static             # belt-static: R_C/L_gb (paper: 2)
    nice python tools/der_belt_repro.py eps 0.1 0.2 0.4    # amplitude/wavelength against eps (Fig. 4C, D)
    nice python tools/der_belt_repro.py curved             # belt-static-curved (kappa_n_bar = 0.69): inversions
    nice python tools/der_belt_repro.py notwist            # belt-meander with run.twist = false
    nice python tools/der_belt_repro.py kappa 0.17 0.43 0.69 --dl 0.01 --lgb-deposited 100
                                                           # vb = 0 coiling of curved rods (Fig. 2C-E)
    nice python tools/der_belt_repro.py plot               # figures from the stored results
    nice python tools/der_belt_repro.py plot-static --from DIR1 --from DIR2   # Fig. 2C + inversion panels
    nice python tools/der_belt_repro.py plot-eps --from DIR1 --from DIR2      # Fig. 4C/D + meander traces
Options: --dl, --dt, --lgb-deposited (default 40), --out (default runs/der_repro), --set KEY=VALUE (any
scene override, repeatable), --name SUFFIX (stored case name). Static cases are measured with
solvers.der.traces.coil_analysis (R_C, inversions, L_inv), belt cases also with meander_analysis (last
40 L_gb), both stored under "coil" in results.json.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coilbench.backends.der import run_belt  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from solvers import scales  # noqa: E402
from solvers.der.traces import coil_analysis, eq3_coil_radius_bar, meander_analysis  # noqa: E402

C1, C2, D1, BETA = -2.48, 3.20, 1.22, 7.14
LGB_PRESET = scales.gravito_bending_length(1.6e-3, 1.3e6, 1180.0)  # [m] L_gb of the presets' rod


def f_eps(eps):
    """Eq. S12: lambda/A0 as a function of eps."""
    return 3 * math.pi * (1 - eps) * math.sqrt(eps) / math.sqrt(-1 + 6 * eps - 3 * eps ** 2 + math.sqrt(1 + 6 * eps - 3 * eps ** 2))


def run_case(name, preset, overrides, out: Path, lgb_deposited: float):
    sc = load_scene(preset, overrides)
    lgb = sc.derived()["Lgb_m"]
    v = sc["deploy.speed"]
    dur = lgb_deposited * lgb / v + sc["deploy.height"] / v  # deposit + the initial heel
    sc = sc.with_overrides({**overrides, "run.duration": dur})
    t0 = time.perf_counter()
    res = run_belt(sc)
    wall = time.perf_counter() - t0
    np.save(out / f"{name}.npy", res.trace)
    np.savez(out / f"{name}_series.npz", **res.series)
    coil = coil_analysis(res.trace, lgb, res.series) if res.trace.shape[0] > 20 else {}
    if sc["belt.speed"] > 0.0 and res.trace.shape[0] > 20:
        coil["meander"] = meander_analysis(res.trace, lgb)
    if sc["belt.speed"] == 0.0:
        coil["eq3_coil_radius_bar"] = eq3_coil_radius_bar(sc.derived()["kappa_n_bar"])
    rec = {"name": name, "preset": preset, "overrides": overrides, "derived": sc.derived(), "wall_s": wall,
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
        lam0 = D1 * math.log(H_bar) + BETA
        A0 = lam0 / C2
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
        ee = np.linspace(0.02, 0.5, 100)
        a1.loglog(e, A, "o", label="DER")
        a1.loglog(ee, A0 * np.sqrt(ee), "-", label=r"$\bar A_0\,\epsilon^{1/2}$ (Eq. 4, 6)")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        a1.xaxis.set_minor_formatter(NullFormatter())
        a1.xaxis.set_major_formatter(ScalarFormatter())
        a1.set_xticks([0.05, 0.1, 0.2, 0.4])
        a1.set_xlabel("eps")
        a1.set_ylabel("A / L_gb (semi-amplitude)")
        a1.set_title("DER at 40 L_gb deposited: not steady (see report)", fontsize=8)
        a1.legend(fontsize=8)
        a2.plot(e, lam, "o", label="DER")
        a2.plot(ee, A0 * np.array([f_eps(x) for x in ee]), "-", label=r"$\bar A_0 f(\epsilon)$ (Eq. S12)")
        a2.plot(ee, A0 * (C1 * ee + C2), "--", label="Eq. 5")
        a2.set_xlabel("eps")
        a2.set_ylabel("lambda / L_gb")
        a2.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "meander_eps.png", dpi=90)
    print(f"figures in {out}")


def plot_eps(dirs, out: Path):
    """Fig. 4C/D from the stored belt cases of the given folders: semi-amplitude and wavelength of the last
    40 L_gb (solvers.der.traces.meander_analysis) against Eq. 4/6 and Eq. S12, fitted exponent, traces."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    for d in dirs:
        d = Path(d)
        if not (d / "results.json").exists():
            continue
        for n, rec in json.loads((d / "results.json").read_text()).items():
            eps = rec["derived"]["epsilon"]
            if not (0 < eps < 1) or not (d / f"{n}.npy").exists():
                continue
            tr = np.load(d / f"{n}.npy")
            lgb = rec["derived"]["Lgb_m"]
            m = meander_analysis(tr, lgb)
            lam0 = D1 * math.log(rec["derived"]["H_bar"]) + BETA
            A0 = lam0 / C2
            rows.append({"case": f"{d.name}/{n}", "eps": eps, "dl_bar": rec["overrides"].get("numerics.dl", 5e-3) / lgb,
                         "deposited_bar": float(np.sum(np.linalg.norm(np.diff(tr, axis=0), axis=1)) / lgb),
                         "A_bar": m["amplitude_bar"], "A_halves": m["amplitude_halves_bar"],
                         "A_paper": A0 * math.sqrt(eps), "lambda_bar": m["wavelength_bar"],
                         "lambda_S12": A0 * f_eps(eps), "lambda_eq5": A0 * (C1 * eps + C2), "tr": tr / lgb})
    rows.sort(key=lambda r: r["eps"])
    for r in rows:
        print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items() if k != "tr"})
    good = [r for r in rows if r["A_bar"] is not None]
    if len(good) >= 2:
        e = np.array([r["eps"] for r in good])
        A = np.array([r["A_bar"] for r in good])
        slope, icpt = np.polyfit(np.log(e), np.log(A), 1)
        print(f"fitted A ~ eps^{slope:.3f} (A0 = {math.exp(icpt):.3f}) over eps = {e.min():.3f}..{e.max():.3f}")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    ee = np.linspace(0.03, 0.5, 100)
    A0 = (D1 * math.log(15.15) + BETA) / C2
    a1.loglog([r["eps"] for r in good], [r["A_bar"] for r in good], "o", label="DER, last 40 L_gb")
    a1.loglog(ee, A0 * np.sqrt(ee), "-", label=r"$\bar A_0\,\epsilon^{1/2}$ (Eq. 4, 6)")
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    a1.xaxis.set_minor_formatter(NullFormatter())
    a1.xaxis.set_major_formatter(ScalarFormatter())
    a1.set_xticks([0.05, 0.1, 0.2, 0.4])
    a1.yaxis.set_minor_formatter(NullFormatter())
    a1.yaxis.set_major_formatter(ScalarFormatter())
    a1.set_yticks([0.6, 1.0, 1.5, 2.0])
    a1.set_xlabel("eps")
    a1.set_ylabel("A / L_gb (semi-amplitude)")
    a1.legend(fontsize=8)
    a2.plot([r["eps"] for r in good], [r["lambda_bar"] for r in good], "o", label="DER, last 40 L_gb")
    a2.plot(ee, A0 * np.array([f_eps(x) for x in ee]), "-", label=r"$\bar A_0 f(\epsilon)$ (Eq. S12)")
    a2.plot(ee, A0 * (C1 * ee + C2), "--", label="Eq. 5")
    a2.set_xlabel("eps")
    a2.set_ylabel("lambda / L_gb")
    a2.legend(fontsize=8)
    fig.tight_layout()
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
        rows.append({"case": n, "dl_bar": rec["overrides"].get("numerics.dl", 5e-3) / rec["derived"]["Lgb_m"],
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
    ax.set_xlabel("R_n / L_gb  (kappa_n = 0 plotted at 12)")
    ax.set_ylabel("R_C / L_gb (1/mean|curvature|; bars 5-95 %)")
    ax.set_title("Fig. 2C, H_bar = 15: DER vs Eq. 3", fontsize=9)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "fig2c_radius.png", dpi=90)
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


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["meander", "static", "curved", "notwist", "eps", "kappa", "plot", "plot-static",
                                     "plot-eps"])
    ap.add_argument("eps", nargs="*", type=float, help="eps values (eps) or kappa_n_bar values (kappa)")
    ap.add_argument("--dl", type=float)
    ap.add_argument("--dt", type=float)
    ap.add_argument("--lgb-deposited", type=float, default=40.0)
    ap.add_argument("--out", default="runs/der_repro")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra scene override (float or true/false), e.g. --set belt.stick_speed=1e-5")
    ap.add_argument("--from", dest="src", action="append", default=[], help="plot-static: result folders")
    ap.add_argument("--name", help="case name suffix for the stored results (diagnostic runs)")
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
    elif a.what == "plot-eps":
        plot_eps(a.src or [out], out)
    elif a.what == "plot-static":
        plot_static(a.src or [out], out)
    else:
        plot(out)


if __name__ == "__main__":
    main()
