#!/usr/bin/env python3
"""Diagnose a MuJoCo belt run against the DER: feed rate, lay-down rate, slip, penetration, twist, stretch.

    python tools/mujoco_belt_diagnose.py SCENE [--set KEY=VALUE ...] [--backends mujoco,der]
                                         [--every 0.1] [--out runs/diagnose/NAME]

For the MuJoCo backend (coilbench.mujoco.belt.BeltSim, stepped here so that the internal state can be read)
it samples every ``--every`` seconds of simulated time:
- fed length (free arclength below the clamp, edges) against v t;
- laid-down material arclength (vertices 0 .. contact, in edges) and its rate, expected v in steady state;
- heel length (contact -> clamp, material) and the contact point (lab frame, relative to the nozzle axis);
- slip of the just-landed vertices (the 5 below the contact vertex) and of all lying vertices relative to
  the belt (speed of (vx - vb, vy));
- penetration (r0 - z) of the lying vertices; largest edge strain of the free and the lying parts;
- heel twist: total, and the part from the edge angles (sum of theta differences) vs the reference twist.
For the DER backend it runs the scene through coilbench and reads its series (deposited arclength,
contact point in the belt frame). Each backend writes OUT/diagnose-BACKEND.json; OUT/diagnose.png shows every backend diagnosed into OUT.
Steady-state rates are least-squares slopes over the second half of the run.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
# COILBENCH_SRC: import coilbench/solvers from another checkout (e.g. a snapshot of HEAD while the working
# tree's DER is being edited); default this repository
sys.path.insert(0, os.environ.get("COILBENCH_SRC", str(ROOT)))


def _slope(t, y):
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(y) & (t >= 0.5 * t[-1])
    if ok.sum() < 3:
        return None
    return float(np.polyfit(t[ok], y[ok], 1)[0])


def diagnose_mujoco(scene, every: float) -> dict:
    from coilbench.mujoco.belt import BeltSim
    from coilbench.mujoco.settings import derive_settings
    sim = BeltSim.build(derive_settings(scene))
    dt = sim.m.opt.timestep
    n = int(math.ceil(scene["run.duration"] / dt - 1e-9))
    stride = max(1, int(round(every / dt)))
    r0, vb, v, dl = sim.r0, sim.vb, sim.v, sim.dl
    L0 = sim.layout.i_nozzle * dl
    idx = sim.idx
    keys = ("t", "fed", "laid", "heel_len", "contact_x", "contact_y", "slip_landed", "slip_lying_max",
            "slip_lying_mean", "penetration_max", "strain_free", "strain_lying", "heel_twist", "heel_twist_theta",
            "heel_twist_ref", "ncon")
    ser = {k: [] for k in keys}
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        sim.step()
        if k % stride:
            continue
        x = sim.positions()
        ic = sim.contact_index(x)
        va = idx.vert_dadr
        vel = np.zeros((idx.n_nodes, 3))
        ok = va[:, 0] >= 0
        vel[ok] = sim.d.qvel[va[ok]]
        rel = np.hypot(vel[:, 0] - vb, vel[:, 1])
        le = np.linalg.norm(np.diff(x[: sim.i_low + 1], axis=0), axis=1) / dl - 1.0
        ser["t"].append(sim.t)
        ser["fed"].append(sim.fed_length() - L0)
        ser["ncon"].append(int(sim.d.ncon))
        if ic >= 0:
            lying = x[: ic + 1]
            ser["laid"].append(ic * dl)
            ser["heel_len"].append((sim.i_low - ic) * dl)
            ser["contact_x"].append(x[ic, 0])
            ser["contact_y"].append(x[ic, 1])
            lo = max(0, ic - 5)
            ser["slip_landed"].append(float(np.mean(rel[lo: ic + 1])))
            ser["slip_lying_max"].append(float(np.max(rel[: ic + 1])))
            ser["slip_lying_mean"].append(float(np.mean(rel[: ic + 1])))
            ser["penetration_max"].append(float(np.max(r0 - lying[:, 2])))
            ser["strain_lying"].append(float(np.max(np.abs(le[:ic]))) if ic > 0 else 0.0)
            ser["strain_free"].append(float(np.max(np.abs(le[ic:]))))
            th = idx.twist(sim.d)
            ref = idx.reference_twist(sim.d)
            lo_v, hi_v = max(ic, 1), min(sim.i_low, idx.n_nodes - 2)     # interior vertices ic .. i_low
            ser["heel_twist_theta"].append(float(np.sum(np.diff(th)[lo_v - 1: hi_v])))
            ser["heel_twist_ref"].append(float(np.sum(ref[lo_v - 1: hi_v])))
            ser["heel_twist"].append(sim.heel_twist())
        else:
            for key in keys[2:-1]:
                ser[key].append(np.nan)
    wall = time.perf_counter() - t0
    t = np.asarray(ser["t"])
    out = {"backend": "mujoco", "wall_s": wall, "timestep_s": dt, "settings": sim.settings.describe(),
           "series": {k: np.asarray(v, float).tolist() for k, v in ser.items()}}
    late = t >= 0.5 * t[-1]

    def lm(key, f=np.nanmean):
        a = np.asarray(ser[key], float)[late]
        return float(f(a)) if np.isfinite(a).any() else None
    out["summary"] = {
        "feed_rate_over_v": (_slope(t, ser["fed"]) or 0.0) / v,
        "laid_rate_over_v": (_slope(t, ser["laid"]) or float("nan")) / v,
        "laid_rate_over_vb": (_slope(t, ser["laid"]) or float("nan")) / vb if vb > 0 else None,
        "heel_length_growth_over_v": (_slope(t, ser["heel_len"]) or float("nan")) / v,
        "heel_length_final_m": ser["heel_len"][-1],
        "contact_distance_late_mean_m": float(np.nanmean(np.hypot(np.asarray(ser["contact_x"])[late],
                                                                  np.asarray(ser["contact_y"])[late]))),
        "contact_x_late_mean_m": lm("contact_x"),
        "slip_landed_late_mean_over_v": (lm("slip_landed") or 0.0) / v,
        "slip_lying_late_max_over_v": (lm("slip_lying_max", np.nanmax) or 0.0) / v,
        "slip_lying_late_mean_over_v": (lm("slip_lying_mean") or 0.0) / v,
        "penetration_max_over_r0": (lm("penetration_max", np.nanmax) or 0.0) / r0,
        "strain_free_max": lm("strain_free", np.nanmax), "strain_lying_max": lm("strain_lying", np.nanmax),
        "heel_twist_final_rad": ser["heel_twist"][-1], "heel_twist_theta_final_rad": ser["heel_twist_theta"][-1],
        "heel_twist_ref_final_rad": ser["heel_twist_ref"][-1],
        "heel_twist_late_min_max_rad": [lm("heel_twist", np.nanmin), lm("heel_twist", np.nanmax)],
        "sim_time_s": float(t[-1]),
    }
    out["trace"] = sim.trace().tolist()
    out["heel"] = sim.heel().tolist()
    return out


def diagnose_der(scene, out_dir: Path) -> dict:
    from coilbench.cli import run_scene
    summ = run_scene(scene, "der", out_dir / "der-run", quiet=True)
    with np.load(out_dir / "der-run" / "series.npz") as z:
        ser = {k: np.array(z[k]) for k in z.files}
    v, vb = scene["deploy.speed"], scene["belt.speed"]
    t = ser["t"]
    # contact point in the lab frame: the DER series store it in the belt frame
    cx_lab = ser["contact_x"] + vb * t
    late = t >= 0.5 * t[-1]
    tr = np.loadtxt(out_dir / "der-run" / "trace.csv", delimiter=",", skiprows=1, ndmin=2)
    m = summ["metrics"]
    return {"backend": "der", "wall_s": summ["wall_time_s"],
            "series": {"t": t.tolist(), "laid": ser["deposited_m"].tolist(), "contact_x": cx_lab.tolist(),
                       "contact_y": ser["contact_y"].tolist(),
                       "heel_twist_bar": ser.get("heel_twist_bar", np.zeros_like(t)).tolist()},
            "summary": {"laid_rate_over_v": (_slope(t, ser["deposited_m"]) or float("nan")) / v,
                        "laid_rate_over_vb": (_slope(t, ser["deposited_m"]) or float("nan")) / vb if vb > 0 else None,
                        "contact_distance_late_mean_m": float(np.mean(np.hypot(cx_lab[late], ser["contact_y"][late]))),
                        "contact_x_late_mean_m": float(np.mean(cx_lab[late])),
                        "heel_twist_final_rad": m.get("heel_twist_final_rad"),
                        "pattern": m.get("pattern"), "coil_radius_bar": m.get("coil_radius_bar"),
                        "amplitude_bar": m.get("amplitude_bar"), "wavelength_bar": m.get("wavelength_bar"),
                        "max_strain": m.get("max_strain"), "sim_time_s": summ["sim_time_s"]},
            "trace": tr.reshape(-1, 2).tolist()}


def plot(results: list[dict], scene, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lgb = scene.derived()["Lgb_m"]
    v = scene["deploy.speed"]
    fig, axs = plt.subplots(2, 2, figsize=(11, 7))
    for r in results:
        s, b = r["series"], r["backend"]
        t = np.asarray(s["t"])
        axs[0, 0].plot(t, np.asarray(s["laid"]) / lgb, label=f"{b}: laid arclength")
        if "fed" in s:
            axs[0, 0].plot(t, np.asarray(s["fed"]) / lgb, "--", label=f"{b}: fed")
        axs[0, 1].plot(t, np.asarray(s["contact_x"]) / lgb, label=f"{b}: contact x (lab)")
        axs[0, 1].plot(t, np.asarray(s["contact_y"]) / lgb, ":", label=f"{b}: contact y")
        tr = np.asarray(r["trace"])
        if len(tr):
            axs[1, 0].plot(tr[:, 0] / lgb, tr[:, 1] / lgb, lw=1, label=b)
        if "slip_landed" in s:
            axs[1, 1].semilogy(t, np.asarray(s["slip_landed"]) / v, label=f"{b}: slip of landed / v")
            axs[1, 1].semilogy(t, np.abs(np.asarray(s["penetration_max"])) / scene["rod.radius"],
                               label=f"{b}: |penetration| / r0")
    t_all = np.asarray(results[0]["series"]["t"])
    axs[0, 0].plot(t_all, v * t_all / lgb, "k:", lw=0.8, label="v t")
    if scene["belt.speed"] > 0:
        axs[0, 0].plot(t_all, scene["belt.speed"] * t_all / lgb, "k-.", lw=0.8, label="vb t")
    axs[0, 0].set_ylabel("L_gb")
    axs[0, 1].set_ylabel("L_gb")
    axs[1, 0].set_aspect("equal", adjustable="datalim")
    axs[1, 0].set_title("trace (belt frame) / L_gb")
    for ax in axs.ravel():
        ax.legend(fontsize=7)
    for ax in (axs[0, 0], axs[0, 1], axs[1, 1]):
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{scene.name}: " + ", ".join(f"{k} = {v:.3g}" for k, v in scene.derived().items()))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--backends", default="mujoco,der")
    ap.add_argument("--every", type=float, default=0.1, help="sampling interval [s] (MuJoCo)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    from coilbench.scene import parse_set
    from coilbench.scene import load_scene
    scene = load_scene(a.scene, parse_set(a.set))
    out = Path(a.out or f"runs/diagnose/{scene.name}")
    out.mkdir(parents=True, exist_ok=True)
    for b in [b for b in a.backends.split(",") if b]:     # --backends "" only redraws the figure
        if b not in ("mujoco", "der"):
            ap.error(f"--backends: each must be 'mujoco' or 'der', got {b!r}")
        r = diagnose_mujoco(scene, a.every) if b == "mujoco" else diagnose_der(scene, out)
        print(b, json.dumps(r["summary"], indent=1, default=str), flush=True)
        (out / f"diagnose-{b}.json").write_text(json.dumps({"scene": scene.name, "params": scene.params,
                                                            "result": r}, default=str) + "\n")
    # the figure shows every backend diagnosed into this folder (runs of the same scene)
    results = [json.loads(f.read_text())["result"] for f in sorted(out.glob("diagnose-*.json"))]
    plot(results, scene, out / "diagnose.png")
    print(f"wrote {out}/diagnose-*.json, {out / 'diagnose.png'}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
