#!/usr/bin/env python3
"""The perversion <-> DER cross-check: DER equilibria against the BVP orbits, at several tensions and dl.

    nice python tools/perversion_der_crosscheck.py [--tensions 0.8,0.6,0.4] [--dl 0.2,0.1,0.05] [--length 60]
                                                   [--no-nucleation] [--out runs/perversion-der]

Part 1 (the comparison). For each tension T/T_c the BVP orbit is computed (solvers.perversion, continuation
from 0.9 T_c); a DER rod of length L (kappa_hat = 1/m, EI = 1 N m^2, Gamma = 0.75) is laid on it, its ends
held against rotation at the orbit's end state (first edge clamped; last edge fixed in x, y and twist, free
in z, pulled by T e_z) and relaxed by static Newton, at every dl. Measured (coilbench.studies.perversion_der.measure):
asymptotic curvature and torsion (material curvatures and a geometric helix fit, in windows 6/rho_slow from
the centre and 1 m from the ends), total twist (whole rod and |s - s_c| <= 10 m), centreline RMS distance
over |s - s_c| <= 10 m after rigid alignment, observed orders of convergence in dl.

Part 2 (nucleation, --no-nucleation skips it), on straight rods clamped on the z axis with a 5 cm centred
Gaussian bump, damping 0.02/s:
* the table (--table-lengths, --table-ramps; dl = 0.25 m): T ramped linearly 1.02 -> 0.8 T_c over each ramp
  time, 200 s hold, static polish; and the mode-selection protocol (coilbench.studies.perversion_der.nucleate_single:
  hold between the DER rod's onsets of the first two clamped modes until the fundamental has grown, then static
  continuation); number of sign changes of kappa3 against L, ramp rate and L rho_slow;
* the comparison: nucleate_single on the rod of --length at every dl, lowered by static continuation to each
  tension and measured like part 1 (windows 6/rho_slow from the centre and from the clamped ends), next to the
  part 1 rod of the same L and dl measured in the same windows (the difference is the clamped ends' effect).
About 13 min wall on a loaded 2-core machine with the defaults (dl = 0.05 m alone about 6 min).

Writes OUT/table.md, OUT/results.json, OUT/profiles.png, OUT/centrelines.png, OUT/convergence.png,
OUT/nucleation.png (kappa3 of the nucleation and of the table's protocols) and OUT/nucleated_centrelines.png.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from coilbench.benchmarking import runs_dir
from coilbench.studies.perversion_der import (CrossCheckParams, Status, bvp_orbit, der_profiles, from_orbit,
                                              der_mode_onsets, lower_statically, make_straight, measure, mode_onsets,
                                              nucleate_single, run_schedule, sign_changes)

QUANTITIES = ("kappa_mat", "tau_mat", "kappa_fit", "tau_fit")


def _centreline_panel(fig, where, xb, label_b, x, label_x, title):
    """A 3-D panel at subplot position ``where`` with the BVP centreline ``xb`` (n, 3) [m] under the DER's ``x``."""
    ax = fig.add_subplot(*where, projection="3d")
    ax.plot(xb[:, 0], xb[:, 1], xb[:, 2], "k-", lw=3, alpha=0.35, label=label_b)
    ax.plot(x[:, 0], x[:, 1], x[:, 2], "C3-", lw=1, label=label_x)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    return ax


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


def figures(keep, tensions, dls, out: Path):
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
        x = exp.rod.x
        cl = reconstruct_centreline(orbit, s_max=0.5 * exp.params.length, n=4001)
        xb = cl.x - cl.x[0] + x[0]
        ax = _centreline_panel(fig, (1, len(tensions), i + 1), xb, "BVP", x, f"DER dl = {fine:g} m",
                               f"T = {f:g} T_c\nRMS (|s|<=10 m) = {c.rms_centreline:.1e} m")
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



NUC_DAMPING, NUC_BUMP = 0.02, 0.05  # [1/s], [m]: light damping (the fundamental mode grows slowly near onset)


def _nuc_params(length, dl, **kw):
    return CrossCheckParams(length=length, dl=dl, bump=NUC_BUMP, damping=NUC_DAMPING, **kw)


def _rho(f):
    from solvers.perversion import RodParams, helix_from_tension, slowest_rate
    rp = RodParams(kappa_hat=1.0, A=1.0, Gamma=0.75)
    return slowest_rate(helix_from_tension(f * rp.T_c, rp))  # [1/m] (kappa_hat = 1/m)


def nucleation_table(lengths, ramp_times, dl=0.25, f_end=0.8, hold=200.0):
    """Number of perversions against L and the ramp rate: straight rod at 1.02 T_c, T lowered linearly to
    f_end T_c over ramp_time, held for `hold` s, static polish; plus the mode-selection protocol (nucleate_single,
    then static continuation to f_end). T*: the tension at which the lateral amplitude first reaches 0.5 m."""
    rows, snaps = [], {}
    for L in lengths:
        t1, t2, t3 = mode_onsets(CrossCheckParams(length=L))
        d1, d2 = der_mode_onsets(CrossCheckParams(length=L, dl=dl))
        for rt in list(ramp_times) + ["mode"]:
            t0 = time.time()
            if rt == "mode":
                p = _nuc_params(L, dl, dt=2.0, ramp_time=60.0, hold_time=6000.0)
                exp = make_straight(p)
                log = nucleate_single(exp)
                status, msg = log.status, log.message
                if status is Status.OK:
                    for _, status, msg in lower_statically(exp, [f_end]):
                        pass
                rate = (p.T_start - 0.5 * (d1 + d2)) / p.ramp_time
            else:
                p = _nuc_params(L, dl, dt=min(2.0, rt / 50.0))
                exp = make_straight(p)
                log = run_schedule(exp, [0.0, rt, rt + hold], [p.T_start, f_end, f_end])
                status, msg = log.status, log.message
                if status is Status.OK:
                    rep = list(lower_statically(exp, [f_end]))[-1]
                    status, msg = rep[1], ("static polish: " + rep[2])
                rate = (p.T_start - f_end) / rt
            big = np.nonzero(log.amplitude >= 0.5)[0]
            f_star = float(log.T_over_Tc[big[0]]) if big.size else math.nan
            n_sign = int(sign_changes(exp).size)
            s, _, _, k3 = der_profiles(exp)
            snaps[(L, rt)] = (s, k3, n_sign)
            rows.append({"L_m": L, "ramp": rt if rt == "mode" else float(rt), "rate_Tc_per_s": rate,
                         "T1": t1, "T2": t2, "T3": t3, "T1_der": d1, "T2_der": d2, "T_star": f_star,
                         "L_rho_star": L * _rho(f_star) if math.isfinite(f_star) and f_star < 1 else math.nan,
                         "L_rho_end": L * _rho(f_end), "sign_changes": n_sign,
                         "centre_offset_m": (float(sign_changes(exp)[np.argmin(np.abs(sign_changes(exp) - L / 2))]
                                                   - L / 2) if n_sign else math.nan),
                         "status": status.value, "message": msg, "wall_s": time.time() - t0})
            print(f"L = {L:g} m, ramp {rt}: {n_sign} sign changes of kappa3, T* = {f_star:.4g} T_c ({msg}; "
                  f"{time.time() - t0:.1f} s)", flush=True)
    return rows, snaps


def nucleated_comparison(tensions, dls, length, part1):
    """Single nucleation (nucleate_single) then static continuation to each tension, at every dl; measured
    against the BVP orbit (windows n_decay/rho_slow from the centre and from the clamped ends)."""
    rows, keep = [], {}
    for dl in dls:
        t0 = time.time()
        p = _nuc_params(length, dl, dt=2.0, ramp_time=60.0, hold_time=6000.0)
        exp = make_straight(p)
        log = nucleate_single(exp)
        keep[("log", dl)] = log
        print(f"dl = {dl:g}: nucleation {log.status.value}: {log.message} ({time.time() - t0:.1f} s)", flush=True)
        if log.status is not Status.OK:
            rows.append({"dl": dl, "status": "failed", "message": log.message})
            continue
        s, _, _, k3 = der_profiles(exp)
        keep[("hold", dl)] = (s.copy(), k3.copy(), exp.tension / p.T_c)
        print(f"  T_hold = {exp.tension / p.T_c:.5f} T_c (DER onsets {der_mode_onsets(p)})", flush=True)
        for f, status, msg in lower_statically(exp, tensions):
            row = {"T_over_Tc": f, "dl": dl, "status": status.value, "message": msg,
                   "sign_changes": int(sign_changes(exp).size), "t_nucleation_s": log.t_stop}
            if status is Status.OK:
                orbit = part1[(f, "orbit")] if (f, "orbit") in part1 else bvp_orbit(p, f)
                keep[("orbit", f)] = orbit
                c = measure(exp, orbit)
                row.update({k: (float(v) if isinstance(v, (float, np.floating)) else v)
                            for k, v in asdict(c).items() if k not in ("T_over_Tc", "dl")})
                row["window"] = [float(v) for v in c.window]
                for q in QUANTITIES:
                    row[f"{q}_rel"] = c.rel(q)
                if (f, dl) in part1:  # the orbit-laid rod of the same L and dl, measured in the same windows
                    c1 = measure(part1[(f, dl)][0], orbit)
                    for q in QUANTITIES:
                        row[f"{q}_rel_part1_same_windows"] = c1.rel(q)
                    row["rms_part1"] = c1.rms_centreline
                keep[(f, dl)] = (_snapshot(exp), c)
            rows.append(row)
            print(f"  T = {f:g} T_c: {msg}; {row['sign_changes']} sign changes"
                  + (f"; kappa_mat {100 * row['kappa_mat_rel']:+.3f} %, tau_mat {100 * row['tau_mat_rel']:+.3f} %,"
                     f" RMS {row['rms_centreline']:.2e} m" if status is Status.OK else ""), flush=True)
        print(f"  dl = {dl:g} done in {time.time() - t0:.1f} s", flush=True)
    return rows, keep


def _snapshot(exp):
    """A copy of what the figures need from an experiment (the rod keeps moving)."""
    s, k1, k2, k3 = der_profiles(exp)
    return {"x": exp.rod.x.copy(), "s": s, "k1": k1, "k2": k2, "k3": k3, "L": exp.params.length}


def nucleation_markdown(table_rows, nuc_rows, tensions, dls) -> str:
    lines = ["", "## Nucleation from the straight rod: number of perversions", "",
             "Straight rod clamped on the z axis, 5 cm Gaussian bump at the centre, damping 0.02/s, dl = 0.25 m. "
             "Linear ramp 1.02 T_c -> 0.8 T_c over the ramp time, 200 s hold, static polish; 'mode': "
             "nucleate_single (ramp to T_hold midway between the DER rod's clamped-mode onsets T1, T2, hold until one sign change "
             "and amplitude >= helix radius), then static continuation to 0.8 T_c. T*: tension when the lateral "
             "amplitude first reached 0.5 m. rho_slow from the helix linearisation.", "",
             "| L [m] | ramp | rate [T_c/s] | T1, T2, T3 [T_c] (continuum) | T1, T2 DER [T_c] | T* [T_c] | "
             "L rho_slow(T*) | L rho_slow(0.8) | sign changes | centre offset [m] | status |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table_rows:
        ramp = "mode" if r["ramp"] == "mode" else f"{r['ramp']:g} s"
        lines.append(f"| {r['L_m']:g} | {ramp} | {r['rate_Tc_per_s']:.2e} | {r['T1']:.4f}, {r['T2']:.4f}, "
                     f"{r['T3']:.4f} | {r['T1_der']:.4f}, {r['T2_der']:.4f} | {r['T_star']:.4f} | {r['L_rho_star']:.2f} | {r['L_rho_end']:.1f} | "
                     f"{r['sign_changes']} | {r['centre_offset_m']:+.3f} | {r['status']} |")
    lines += ["", "## Nucleated single perversion vs BVP", "",
              "Relative errors against the BVP helix; windows n_decay/rho_slow = 6/rho_slow from the centre and from "
              "the clamped ends. 'part 1 same windows': the orbit-laid rod (part 1) of the same L and dl measured in "
              "the same windows (its difference from the nucleated rod is the effect of the clamped straight ends).", "",
              "| T/T_c | dl [m] | sign ch. | kappa_mat | kappa_fit | tau_mat | tau_fit | part 1 kappa_mat, tau_mat | "
              "twist total [rad] | twist centre [rad] | centre offset [m] | RMS [m] | RMS part 1 [m] | lateral F/T | "
              "Newton |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in nuc_rows:
        if r["status"] != "ok":
            lines.append(f"| {r.get('T_over_Tc', '-')} | {r['dl']:g} | FAILED: {r['message']} |" + " |" * 12)
            continue
        p1 = (f"{100 * r['kappa_mat_rel_part1_same_windows']:+.3f} %, {100 * r['tau_mat_rel_part1_same_windows']:+.3f} %"
              if "kappa_mat_rel_part1_same_windows" in r else "-")
        lines.append(
            f"| {r['T_over_Tc']:g} | {r['dl']:g} | {r['sign_changes']} | {100 * r['kappa_mat_rel']:+.3f} % | "
            f"{100 * r['kappa_fit_rel']:+.3f} % | {100 * r['tau_mat_rel']:+.3f} % | {100 * r['tau_fit_rel']:+.3f} % | "
            f"{p1} | {r['twist_total']:.1e} | {r['twist_centre']:.1e} | {r['centre_offset']:+.1e} | "
            f"{r['rms_centreline']:.2e} | {r.get('rms_part1', math.nan):.2e} | {r['lateral_force']:.1e} | "
            f"{r['message']} |")
    ords = orders([r for r in nuc_rows if r["status"] == "ok"], tensions, dls)
    lines += ["", "Observed orders (nucleated rods):", ""]
    for k, v in ords.items():
        lines.append(f"- {k}: " + ", ".join(f"{o:.2f}" for o in v))
    return "\n".join(lines) + "\n", ords


def nucleation_figures(out: Path, snaps, nkeep, tensions, dls, length):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from solvers.perversion import reconstruct_centreline

    dl = dls[-1]
    fig, axes = plt.subplots(3, 1, figsize=(10, 9))
    ax = axes[0]
    log = nkeep.get(("log", dl))
    if log is not None:
        ax.semilogy(log.t, np.maximum(log.amplitude, 1e-6), "C0-", label="lateral amplitude [m]")
        ax.semilogy(log.t, np.maximum(log.kinetic, 1e-12), "C2-", label="kinetic energy [J]")
        ax2 = ax.twinx()
        ax2.plot(log.t, log.T_over_Tc, "k--", lw=1)
        ax2.set_ylabel("T / T_c (dashed)")
        ax.set_xlabel("t [s]")
        ax.set_title(f"nucleate_single, L = {length:g} m, dl = {dl:g} m: hold at T_hold until one "
                     f"sign change (stopped at t = {log.t_stop:.0f} s)", fontsize=9)
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3)
    ax = axes[1]
    if ("hold", dl) in nkeep:
        s, k3, fh = nkeep[("hold", dl)]
        ax.plot(s[1:-1] - s[-1] / 2, k3[1:-1], "k-", lw=1, label=f"end of hold, {fh:.4f} T_c")
    for i, f in enumerate(tensions):
        if (f, dl) in nkeep:
            sn, c = nkeep[(f, dl)]
            ax.plot(sn["s"][1:-1] - sn["L"] / 2, sn["k3"][1:-1], f"C{i}-", label=f"{f:g} T_c (static)")
            ax.axhline(c.tau_bvp, color=f"C{i}", ls=":", lw=1)
            ax.axhline(-c.tau_bvp, color=f"C{i}", ls=":", lw=1)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("s - L/2 [m]")
    ax.set_ylabel("kappa3 [1/m]")
    ax.set_title("nucleated rod: kappa3 (dotted: +-tau of the BVP helix)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    ax = axes[2]
    if not snaps:
        ax.set_visible(False)
    for (L, rt), (s, k3, n) in snaps.items():
        if L != max(k[0] for k in snaps):
            continue
        lab = "mode selection" if rt == "mode" else f"ramp {rt:g} s"
        ax.plot(s[1:-1] - L / 2, k3[1:-1], label=f"{lab}: {n} sign changes")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("s - L/2 [m]")
    ax.set_ylabel("kappa3 [1/m]")
    ax.set_title(f"L = {max([k[0] for k in snaps] or [0]):g} m, dl = 0.25 m, at 0.8 T_c after each protocol",
                 fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "nucleation.png", dpi=110)
    plt.close(fig)

    present = [f for f in tensions if (f, dl) in nkeep]
    fig = plt.figure(figsize=(4 * max(1, len(present)), 7))
    for i, f in enumerate(present):
        sn, c = nkeep[(f, dl)]
        x, s = sn["x"], sn["s"]
        s_c = sn["L"] / 2 + c.centre_offset
        sgn = 1.0 if np.mean(sn["k3"][(s < s_c - 2) & (s > 2)]) > 0 else -1.0
        from coilbench.studies.perversion_der import bvp_orbit as _bo
        orbit = nkeep.get(("orbit", f)) or _bo(CrossCheckParams(length=sn["L"]), f)
        half = min(s_c, sn["L"] - s_c)
        cl = reconstruct_centreline(orbit, s_max=half, n=4001)
        from scipy.interpolate import interp1d
        r = s - s_c
        inside = np.abs(r) <= half - 1e-9
        xb = interp1d(cl.s, cl.x, axis=0, kind="cubic")(sgn * r[inside])
        cen = np.abs(r[inside]) <= 10.0
        P, Q = xb[cen], x[inside][cen]  # align the BVP onto the DER over |s - s_c| <= 10 m
        Pm, Qm = P.mean(0), Q.mean(0)
        U, _, Vt = np.linalg.svd((P - Pm).T @ (Q - Qm))
        d = np.sign(np.linalg.det(U @ Vt))
        Rm = U @ np.diag([1.0, 1.0, d]) @ Vt
        xa = (xb - Pm) @ Rm + Qm
        ax = _centreline_panel(fig, (1, len(present), i + 1), xa, "BVP (aligned on |s-s_c|<=10 m)", x,
                               f"DER nucleated, dl = {dl:g} m",
                               f"T = {f:g} T_c\nRMS (|s-s_c|<=10 m) = {c.rms_centreline:.1e} m")
        rxy = 1.3 * float(np.max(np.hypot(x[:, 0], x[:, 1])))
        ax.set_xlim(-rxy, rxy)
        ax.set_ylim(-rxy, rxy)
        ax.set_box_aspect((1, 1, min(6.0, np.ptp(x[:, 2]) / (2 * rxy))))
        if i == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "nucleated_centrelines.png", dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tensions", default="0.8,0.6,0.4", help="T/T_c values, comma separated")
    ap.add_argument("--dl", default="0.2,0.1,0.05", help="edge lengths [m], decreasing")
    ap.add_argument("--length", type=float, default=60.0, help="rod length [m] (= ring radii)")
    ap.add_argument("--no-nucleation", action="store_true", help="part 1 only")
    ap.add_argument("--table-lengths", default="20,40,60", help="rod lengths [m] of the nucleation table ('' skips)")
    ap.add_argument("--table-ramps", default="20,2000", help="ramp times [s] 1.02 -> 0.8 T_c of the table")
    ap.add_argument("--out", default=str(runs_dir("perversion-der")))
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
    md = table(rows, ords, tensions, dls)
    result = {"rows": rows, "orders": ords, "length_m": a.length}
    if not a.no_nucleation:
        trows, snaps = (nucleation_table(_floats(a.table_lengths), _floats(a.table_ramps)) if a.table_lengths
                        else ([], {}))
        nrows, nkeep = nucleated_comparison(tensions, dls, a.length, keep)
        nmd, nords = nucleation_markdown(trows, nrows, tensions, dls)
        md += nmd
        result.update({"nucleation_table": trows, "nucleated": nrows, "nucleated_orders": nords})
    result["wall_s"] = time.time() - t0
    (out / "table.md").write_text(md)
    (out / "results.json").write_text(json.dumps(result, indent=1, default=float))
    figures(keep, tensions, dls, out)
    if not a.no_nucleation:
        nucleation_figures(out, snaps, nkeep, tensions, dls, a.length)
    print(md)
    print(f"wrote {out} in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
