#!/usr/bin/env python3
"""The perversion <-> DER cross-check (issue 5): DER equilibria against the BVP orbits, at several tensions and dl.

    nice python tools/perversion_der_crosscheck.py [--tensions 0.8,0.6,0.4] [--dl 0.2,0.1,0.05] [--length 60]
                                                   [--no-nucleation] [--out runs/perversion-der]

Part 1 (the comparison). For each tension T/T_c the BVP orbit is computed (solvers.perversion, continuation
from 0.9 T_c); a DER rod of length L (kappa_hat = 1/m, EI = 1 N m^2, Gamma = 0.75) is laid on it, its ends
held against rotation at the orbit's end state (first edge clamped; last edge fixed in x, y and twist, free
in z, pulled by T e_z) and relaxed by static Newton, at every dl. Measured (coilbench.perversion_der.measure):
asymptotic curvature and torsion (material curvatures and a geometric helix fit, in windows 6/rho_slow from
the centre and 1 m from the ends), total twist (whole rod and |s - s_c| <= 10 m), centreline RMS distance
over |s - s_c| <= 10 m after rigid alignment, observed orders of convergence in dl.

Part 2 (nucleation, --no-nucleation skips it). A straight rod (L = 50 m, dl = 0.25 m, ends clamped on the z
axis) at T = 1.02 T_c with a 5 cm lateral bump at the centre, the tension lowered to 0.5 T_c over 20 s with
damping 0.1/s and held for 100 s: the profile of kappa3 shows how many perversions form.

Writes OUT/table.md, OUT/results.json, OUT/profiles.png, OUT/centrelines.png, OUT/convergence.png and
OUT/nucleation.png.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from coilbench.perversion_der import (CrossCheckParams, Status, bvp_orbit, der_profiles, from_orbit,  # noqa: E402
                                      make_straight, measure, nucleate)

QUANTITIES = ("kappa_mat", "tau_mat", "kappa_fit", "tau_fit")


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def comparison(tensions, dls, length):
    rows, keep = [], {}
    for f in tensions:
        t0 = time.time()
        orbit = bvp_orbit(CrossCheckParams(length=length), f)
        for dl in dls:
            t1 = time.time()
            exp, status, msg = from_orbit(CrossCheckParams(length=length, dl=dl), orbit, f)
            row = {"T_over_Tc": f, "dl": dl, "status": status.value, "message": msg, "wall_s": time.time() - t1}
            if status is Status.OK:
                c = measure(exp, orbit, end_margin=1.0)
                row.update({k: (float(v) if isinstance(v, (float, np.floating)) else v)
                            for k, v in asdict(c).items() if k not in ("T_over_Tc", "dl")})
                row["window"] = [float(v) for v in c.window]
                for q in QUANTITIES:
                    row[f"{q}_rel"] = c.rel(q)
                keep[(f, dl)] = (exp, c)
            rows.append(row)
            print(f"T = {f:g} T_c, dl = {dl:g}: {msg} ({row['wall_s']:.1f} s)", flush=True)
        keep[(f, "orbit")] = orbit
        print(f"  T = {f:g} T_c done in {time.time() - t0:.1f} s", flush=True)
    return rows, keep


def orders(rows, tensions, dls):
    out = {}
    for f in tensions:
        r = {row["dl"]: row for row in rows if row["T_over_Tc"] == f and row["status"] == "ok"}
        for name in [f"{q}_rel" for q in QUANTITIES] + ["rms_centreline"]:
            ords = []
            for a, b in zip(dls[:-1], dls[1:]):
                if a in r and b in r and r[a][name] != 0 and r[b][name] != 0:
                    ords.append(math.log(abs(r[a][name] / r[b][name])) / math.log(a / b))
            out[f"{f:g}:{name}"] = ords
    return out


def table(rows, ords, tensions, dls) -> str:
    lines = ["# Perversion BVP vs DER equilibrium (kappa_hat = 1/m, Gamma = 0.75, EI = 1 N m^2)", "",
             "Relative errors against the BVP helix (quartic + ellipse); RMS over |s - s_c| <= 10 m.", "",
             "| T/T_c | dl [m] | kappa BVP | kappa DER mat (err) | kappa DER fit (err) | tau BVP | "
             "tau DER mat (err) | tau DER fit (err) | twist total [rad] | twist |s|<=10 [rad] | "
             "centreline RMS [m] | lateral F / T | Newton |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"| {r['T_over_Tc']:g} | {r['dl']:g} | FAILED: {r['message']} |" + " |" * 10)
            continue
        lines.append(
            f"| {r['T_over_Tc']:g} | {r['dl']:g} | {r['kappa_bvp']:.5f} | {r['kappa_mat']:.5f} "
            f"({100 * r['kappa_mat_rel']:+.3f} %) | {r['kappa_fit']:.5f} ({100 * r['kappa_fit_rel']:+.3f} %) | "
            f"{r['tau_bvp']:.5f} | {r['tau_mat']:.5f} ({100 * r['tau_mat_rel']:+.3f} %) | {r['tau_fit']:.5f} "
            f"({100 * r['tau_fit_rel']:+.3f} %) | {r['twist_total']:.2e} | {r['twist_centre']:.2e} | "
            f"{r['rms_centreline']:.2e} | {r['lateral_force']:.1e} | {r['message'].split(' in ')[-1]} |")
    lines += ["", "Observed orders of convergence log(err(dl)/err(dl/2))/log 2:", ""]
    for k, v in ords.items():
        lines.append(f"- {k}: " + ", ".join(f"{o:.2f}" for o in v))
    return "\n".join(lines) + "\n"


def figures(keep, tensions, dls, out: Path, nuc):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from solvers.perversion import reconstruct_centreline

    fine, coarse = dls[-1], dls[0]
    fig, axes = plt.subplots(len(tensions), 1, figsize=(9, 2.6 * len(tensions)), sharex=True, squeeze=False)
    for ax, f in zip(axes[:, 0], tensions):
        orbit = keep[(f, "orbit")]
        for dl, st in ((coarse, "o"), (fine, "-")):
            if (f, dl) not in keep:
                continue
            exp, c = keep[(f, dl)]
            s, k1, k2, k3 = der_profiles(exp)
            r = s - 0.5 * exp.params.length
            sl = slice(1, -1, max(1, int(round(0.4 / dl)))) if st == "o" else slice(1, -1)
            kw = dict(ms=3, mfc="none") if st == "o" else dict(lw=2.5, alpha=0.5)
            ax.plot(r[sl], k1[sl], "C0" + st, label=f"DER kappa1, dl = {dl:g} m", **kw)
            ax.plot(r[sl], k3[sl], "C1" + st, label=f"DER kappa3, dl = {dl:g} m", **kw)
        ss = np.linspace(-0.5 * exp.params.length, 0.5 * exp.params.length, 2001)
        X = orbit.interp(ss)
        ax.plot(ss, X[3], "k--", lw=1, label="BVP kappa1, kappa3")
        ax.plot(ss, X[5], "k--", lw=1)
        ax.set_ylabel("curvature [1/m]")
        ax.set_title(f"T = {f:g} T_c", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="lower left")
    axes[-1, 0].set_xlabel("s - s_c [m]")
    fig.tight_layout()
    fig.savefig(out / "profiles.png", dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(4 * len(tensions), 6))
    for i, f in enumerate(tensions):
        if (f, fine) not in keep:
            continue
        exp, c = keep[(f, fine)]
        orbit = keep[(f, "orbit")]
        ax = fig.add_subplot(1, len(tensions), i + 1, projection="3d")
        x = exp.rod.x
        cl = reconstruct_centreline(orbit, s_max=0.5 * exp.params.length, n=4001)
        xb = cl.x - cl.x[0] + x[0]
        ax.plot(xb[:, 0], xb[:, 1], xb[:, 2], "k-", lw=3, alpha=0.35, label="BVP")
        ax.plot(x[:, 0], x[:, 1], x[:, 2], "C3-", lw=1, label=f"DER dl = {fine:g} m")
        ax.set_title(f"T = {f:g} T_c\nRMS (|s|<=10 m) = {c.rms_centreline:.1e} m", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        lim = np.ptp(x[:, 2]) / 2
        mid = x.mean(0)
        ax.set_xlim(mid[0] - lim / 4, mid[0] + lim / 4)
        ax.set_ylim(mid[1] - lim / 4, mid[1] + lim / 4)
        ax.set_box_aspect((1, 1, 4))
        if i == 0:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "centrelines.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    d = np.array(dls)
    for j, f in enumerate(tensions):
        ok = [dl for dl in dls if (f, dl) in keep]
        e = {q: [abs(keep[(f, dl)][1].rel(q)) for dl in ok] for q in QUANTITIES}
        for q, mk in zip(QUANTITIES, "osD^"):
            axes[0].loglog(ok, e[q], f"C{j}{mk}-", ms=5, mfc="none", label=f"{q}, {f:g} T_c")
        axes[1].loglog(ok, [keep[(f, dl)][1].rms_centreline for dl in ok], f"C{j}o-", label=f"{f:g} T_c")
    for ax in axes:
        ax.loglog(d, 1e-2 * (d / d[0]) ** 2, "k:", label="slope 2")
        ax.set_xlabel("dl [m]")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("|relative error| vs BVP")
    axes[1].set_ylabel("centreline RMS [m]")
    axes[0].legend(fontsize=6, ncol=2)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=110)
    plt.close(fig)

    if nuc is not None:
        s, k3, n_perv, f = nuc
        fig, ax = plt.subplots(figsize=(9, 3))
        ax.plot(s, k3, "C1-")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("s [m]")
        ax.set_ylabel("kappa3 [1/m]")
        ax.set_title(f"damped DER from straight, T lowered 1.02 -> {f:g} T_c: {n_perv} sign changes of kappa3",
                     fontsize=10)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "nucleation.png", dpi=110)
        plt.close(fig)


def nucleation(f=0.5):
    p = CrossCheckParams(length=50.0, dl=0.25, bump=0.05, damping=0.1, dt=0.2, ramp_time=20.0, hold_time=100.0)
    exp = make_straight(p)
    t0 = time.time()
    log = nucleate(exp, f)
    s, _, _, k3 = der_profiles(exp)
    inner = k3[2:-2]
    n = int(np.sum(np.sign(inner[:-1]) * np.sign(inner[1:]) < 0))
    print(f"nucleation: {log.status.value}: {log.message}; {n} sign changes of kappa3 ({time.time() - t0:.1f} s)")
    return {"T_over_Tc": f, "status": log.status.value, "message": log.message, "sign_changes": n,
            "final_kinetic_J": float(log.kinetic[-1]), "peak_kinetic_J": float(log.kinetic.max()),
            "wall_s": time.time() - t0}, (s[1:-1], k3[1:-1], n, f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tensions", default="0.8,0.6,0.4", help="T/T_c values, comma separated")
    ap.add_argument("--dl", default="0.2,0.1,0.05", help="edge lengths [m], decreasing")
    ap.add_argument("--length", type=float, default=60.0, help="rod length [m] (= ring radii)")
    ap.add_argument("--no-nucleation", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "runs" / "perversion-der"))
    a = ap.parse_args(argv)
    tensions, dls = _floats(a.tensions), sorted(_floats(a.dl), reverse=True)
    for f in tensions:
        CrossCheckParams(length=a.length)  # validates length
        if not 0 < f < 1:
            raise SystemExit(f"--tensions: must be in (0, 1) [T_c], got {f}")
    for dl in dls:
        CrossCheckParams(length=a.length, dl=dl)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    rows, keep = comparison(tensions, dls, a.length)
    ords = orders(rows, tensions, dls)
    nuc_row, nuc = (None, None) if a.no_nucleation else nucleation()
    (out / "table.md").write_text(table(rows, ords, tensions, dls)
                                  + ("" if nuc_row is None else f"\nNucleation from straight: {json.dumps(nuc_row)}\n"))
    (out / "results.json").write_text(json.dumps({"rows": rows, "orders": ords, "nucleation": nuc_row,
                                                  "length_m": a.length, "wall_s": time.time() - t0}, indent=1))
    figures(keep, tensions, dls, out, nuc)
    print((out / "table.md").read_text())
    print(f"wrote {out} in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
