#!/usr/bin/env python3
"""Cross-check the perversion (a curved rod released from tension) in MuJoCo 4.x against the BVP orbit.

    nice -n 10 python tools/mujoco_perversion.py [--length 40] [--dl 0.2 0.1] [--dt 0.05] [--damping 0.05]
        [--bump 1e-2] [--targets 0.8 0.6] [--n-decay 4] [--window 10] [--out runs/mujoco-perversion]

Scene and protocol: coilbench/studies/perversion_mujoco.py (kappa_hat = 1/m, EI = 1 N m^2, Gamma = 0.75, first edge
clamped, last edge held on the z axis against rotation and pulled by T e_z; straight start at 1.02 T_c, ramp to
the hold tension midway between the clamped rod's first two mode onsets, hold until one kappa3 sign change and
the helix radius are reached, then ramp to each target and settle). For each dl and target: the tails' kappa and
tau (material: |kappa| and |kappa3| means; geometric: helix fit) against the BVP, the kappa3 sign changes, the
centreline RMS after alignment (|s - s_c| <= window). Writes OUT/table.md, OUT/results.json and OUT/profiles.png.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def _der_reference(sc, targets, orbits):
    """The DER rods of the same L, dl, windows: laid on the orbit (from_orbit: finite length + DER discretisation)
    and nucleated by coilbench.studies.perversion_der's own protocol (nucleate_single + lower_statically, as in
    tools/perversion_der_crosscheck.py: bump 1e-3 m, damping 0.02/s, dt 2 s), measured by perversion_der.measure."""
    from dataclasses import replace
    from coilbench.studies.perversion_der import (Status, from_orbit, lower_statically, make_straight, measure,
                                          nucleate_single, sign_changes)
    p = sc.crosscheck_params()
    rows = []

    def row(kind, f, exp):
        c = measure(exp, orbits[f])
        return {"kind": kind, "T_over_Tc": f, "dl": c.dl, "n_sign_changes": int(sign_changes(exp).size),
                "kappa_mat_rel": c.rel("kappa_mat"), "kappa_fit_rel": c.rel("kappa_fit"),
                "tau_mat_rel": c.rel("tau_mat"), "tau_fit_rel": c.rel("tau_fit"), "rms_centreline": c.rms_centreline,
                "twist_total": c.twist_total, "window": c.window}
    for f in targets:
        exp, status, msg = from_orbit(p, orbits[f], f)
        rows.append(row("orbit-laid", f, exp) if status is Status.OK else
                    {"kind": "orbit-laid", "T_over_Tc": f, "dl": p.dl, "error": msg})
    pn = replace(p, bump=1e-3, damping=0.02, dt=2.0, ramp_time=60.0, hold_time=6000.0)
    exp = make_straight(pn)
    log = nucleate_single(exp)
    if log.status is not Status.OK:
        return rows + [{"kind": "nucleated", "T_over_Tc": f, "dl": p.dl, "error": log.message} for f in targets]
    for f, status, msg in lower_statically(exp, targets):
        rows.append(row("nucleated", f, exp) if status is Status.OK else
                    {"kind": "nucleated", "T_over_Tc": f, "dl": p.dl, "error": msg})
    return rows


def _table(a, rows, der_rows, runs) -> list[str]:
    """The markdown table (a: the parsed arguments) of the MuJoCo rows, the DER rows and the run infos."""
    lines = [f"MuJoCo {__import__('mujoco').__version__} perversion vs BVP: L = {a.length:g} m, kappa_hat = 1/m, "
             f"EI = 1 N m^2, Gamma = 0.75, dt = {a.dt:g} s, damping {a.damping:g}/s, bump {a.bump:g} m, "
             f"windows n_decay = {a.n_decay:g} / rho_slow, centreline |s - s_c| <= {a.window:g} m", "",
             "| T/T_c | dl [m] | sign changes | centre offset [m] | kappa_mat | kappa_fit | tau_mat | tau_fit | "
             "handed | RMS [m] | total twist [rad] | settled |", "|" + "---|" * 12]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['T_over_Tc']:g} | {r['dl']:g} | {r['error']} |" + " |" * 9)
            continue
        lines.append(f"| {r['T_over_Tc']:g} | {r['dl']:g} | {r['n_sign_changes']} | {r['centre_offset']:+.2e} | "
                     f"{100 * r['kappa_mat_rel']:+.2f} % | {100 * r['kappa_fit_rel']:+.2f} % | "
                     f"{100 * r['tau_mat_rel']:+.2f} % | {100 * r['tau_fit_rel']:+.2f} % | {r['handedness_ok']} | "
                     f"{r['rms_centreline']:.2e} | {r['twist_total']:+.1e} | {r['settled']} |")
    if der_rows:
        lines += ["", "DER rods of the same L, dl, windows (coilbench.studies.perversion_der: orbit-laid = from_orbit; "
                  "nucleated = nucleate_single + lower_statically), against the same BVP:", "",
                  "| DER rod | T/T_c | dl [m] | sign changes | kappa_mat | kappa_fit | tau_mat | tau_fit | RMS [m] |",
                  "|" + "---|" * 9]
        for r in der_rows:
            if "error" in r:
                lines.append(f"| {r['kind']} | {r['T_over_Tc']:g} | {r['dl']:g} | {r['error']} | | | | | |")
                continue
            lines.append(f"| {r['kind']} | {r['T_over_Tc']:g} | {r['dl']:g} | {r['n_sign_changes']} | "
                         f"{100 * r['kappa_mat_rel']:+.2f} % | "
                         f"{100 * r['kappa_fit_rel']:+.2f} % | {100 * r['tau_mat_rel']:+.2f} % | "
                         f"{100 * r['tau_fit_rel']:+.2f} % | {r['rms_centreline']:.2e} |")
        nuc = {(r["T_over_Tc"], round(r["dl"], 6)): r for r in der_rows if r["kind"] == "nucleated" and "error" not in r}
        lines += ["", "MuJoCo minus the nucleated DER rod (percentage points; RMS as a ratio):", "",
                  "| T/T_c | dl [m] | kappa_mat | kappa_fit | tau_mat | tau_fit | RMS MuJoCo / DER |", "|" + "---|" * 7]
        for r in rows:
            d = nuc.get((r["T_over_Tc"], round(r["dl"], 6)))
            if d is None or "error" in r:
                continue
            q = [100 * (r[k] - d[k]) for k in ("kappa_mat_rel", "kappa_fit_rel", "tau_mat_rel", "tau_fit_rel")]
            lines.append(f"| {r['T_over_Tc']:g} | {r['dl']:g} | " + " | ".join(f"{v:+.2f}" for v in q)
                         + f" | {r['rms_centreline'] / d['rms_centreline']:.2f} |")
    for run in runs:
        i = run["info"]
        lines.append(f"\ndl = {run['dl']:g}: onsets T_1 = {i['T_1']:.4f}, T_2 = {i['T_2']:.4f} T_c, hold "
                     f"{i['T_hold']:.4f} T_c, nucleated = {i['nucleated']} after {i['nucleation_time']:.0f} s; "
                     f"wall {run['wall_s']:.0f} s")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--length", type=float, default=40.0)
    ap.add_argument("--dl", type=float, nargs="+", default=[0.2, 0.1])
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--damping", type=float, default=0.05)
    ap.add_argument("--bump", type=float, default=1e-2)
    ap.add_argument("--targets", type=float, nargs="+", default=[0.8, 0.6])
    ap.add_argument("--n-decay", type=float, default=4.0)
    ap.add_argument("--window", type=float, default=10.0)
    ap.add_argument("--hold-max", type=float, default=3000.0)
    ap.add_argument("--settle-max", type=float, default=2000.0)
    ap.add_argument("--no-der", action="store_true", help="skip the DER reference (orbit-laid rod, same L, dl, windows)")
    ap.add_argument("--table-only", action="store_true", help="rewrite OUT/table.md from OUT/results.json")
    ap.add_argument("--out", default="runs/mujoco-perversion")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from coilbench.studies.perversion_mujoco import PerversionScene, measure, run_protocol
    from coilbench.studies.perversion_der import bvp_orbit
    from solvers.perversion import reconstruct_centreline
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.table_only:
        res = json.loads((out / "results.json").read_text())
        lines = _table(a, res["mujoco"], res["der"], res["runs"])
        (out / "table.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
        return 0
    rows, runs, der_rows = [], [], []
    orbits = {}
    for dl in a.dl:
        sc = PerversionScene(length=a.length, dl=dl, dt=a.dt, damping=a.damping, bump=a.bump,
                             n_decay=a.n_decay, window=a.window, hold_max=a.hold_max, settle_max=a.settle_max)
        t0 = time.perf_counter()
        sim, states, info = run_protocol(sc, targets=a.targets, progress=lambda m: print(f"dl={dl:g}: {m}", flush=True))
        wall = time.perf_counter() - t0
        run = {"dl": dl, "info": info, "wall_s": wall, "results": []}
        for st in states:
            f = st["T_over_Tc"]
            if f not in orbits:
                orbits[f] = bvp_orbit(sc.crosscheck_params(), f)
            try:
                r = measure(sc, st, orbits[f])
            except RuntimeError as e:
                r = {"T_over_Tc": f, "dl": dl, "error": str(e)}
            run["results"].append(r)
            rows.append(r)
        if not a.no_der:
            der_rows += _der_reference(sc, a.targets, orbits)
        run["states"] = [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in st.items()} for st in states]
        runs.append(run)
    lines = _table(a, rows, der_rows, runs)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    (out / "results.json").write_text(json.dumps({"mujoco": rows, "der": der_rows,
                                                  "runs": [{k: v for k, v in r.items() if k != "states"} for r in runs]},
                                                 indent=1, default=float))
    np.savez_compressed(out / "states.npz", **{f"dl{run['dl']:g}_T{st['T_over_Tc']:g}_{k}": np.asarray(st[k])
                                               for run in runs for st in run["states"]
                                               for k in ("positions", "s", "kappa", "kappa3")})
    # figure: kappa3 profiles and centrelines (x(z), y(z)) vs the BVP, per target
    nt = len(a.targets)
    fig, ax = plt.subplots(2, nt, figsize=(6 * nt, 8), squeeze=False)
    for j, f in enumerate(a.targets):
        orb = orbits.get(f)
        for run in runs:
            st, r = run["states"][j], run["results"][j]
            s, k3 = np.array(st["s"]), np.array(st["kappa3"])
            s_c = r.get("centre_offset", 0.0) + 0.5 * a.length
            ax[0, j].plot(s - s_c, k3, lw=1.2, label=f"MuJoCo dl = {run['dl']:g} m")
            x = np.array(st["positions"])
            ax[1, j].plot(x[:, 2], x[:, 0], lw=1, label=f"MuJoCo dl = {run['dl']:g} m: x")
            ax[1, j].plot(x[:, 2], x[:, 1], lw=1, ls=":", label=f"MuJoCo dl = {run['dl']:g} m: y")
        if orb is not None and runs and "error" not in runs[0]["results"][j]:
            st, r = runs[0]["states"][j], runs[0]["results"][j]
            s, k3 = np.array(st["s"]), np.array(st["kappa3"])
            s_c = r["centre_offset"] + 0.5 * a.length
            left = s < s_c - 1.0
            sgn = 1.0 if np.mean(k3[left]) > 0 else -1.0
            rr = np.linspace(-0.5 * a.length, 0.5 * a.length, 2001)
            rr = rr[np.abs(rr) <= orb.S]
            ax[0, j].plot(rr, orb.interp(sgn * rr)[5], "k--", lw=1, label="BVP (same tension)")
            cl = reconstruct_centreline(orb, s_max=min(orb.S, 0.5 * a.length), n=4001)
            # BVP centreline aligned to the first MuJoCo run (Kabsch on |s - s_c| <= window)
            xm = np.array(st["positions"])
            sm = a.length / (len(xm) - 1) * np.arange(len(xm))
            cen = np.abs(sm - s_c) <= a.window
            xb = np.array([np.interp(sgn * (sm[cen] - s_c), cl.s, cl.x[:, k]) for k in range(3)]).T
            P, Q = xb - xb.mean(0), xm[cen] - xm[cen].mean(0)
            U, _, Vt = np.linalg.svd(P.T @ Q)
            dsg = np.sign(np.linalg.det(U @ Vt))
            Rm = U @ np.diag([1.0, 1.0, dsg]) @ Vt
            xa = (np.array([np.interp(sgn * (sm - s_c), cl.s, cl.x[:, k]) for k in range(3)]).T - xb.mean(0)) @ Rm \
                + xm[cen].mean(0)
            ax[1, j].plot(xa[:, 2], xa[:, 0], "k--", lw=0.8, label="BVP x (aligned on the centre window)")
            ax[1, j].plot(xa[:, 2], xa[:, 1], "k:", lw=0.8, label="BVP y")
        ax[0, j].set_xlabel("s - s_c [m]")
        ax[0, j].set_ylabel("kappa3 [1/m]")
        ax[0, j].set_title(f"T = {f:g} T_c: twist density")
        ax[0, j].legend(fontsize=7)
        ax[1, j].set_xlabel("z [m]")
        ax[1, j].set_ylabel("x, y [m]")
        ax[1, j].set_title(f"T = {f:g} T_c: centreline")
        ax[1, j].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "profiles.png", dpi=110)
    print(f"wrote {out / 'table.md'}, {out / 'results.json'}, {out / 'profiles.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
