#!/usr/bin/env python3
"""MuJoCo 4 belt backend: step cost, the saving of freezing the rod far behind the contact point, and the
nozzle-height discretisation error. Ratios are measured in one run, side by side.

    python tools/mujoco_bench.py [--scene belt-meander] [--duration 20] [--dl 2.5e-3] [--out runs/bench-mujoco]
                                 [--scaling-only]

First the step cost against the number of vertices (a free hanging rod, and the same rod lying on the belt),
then freeze on / off side by side on the scene.

Writes OUT/bench.json and prints a table. Runs with nice on a shared machine; a 20 s belt-meander run
takes a few minutes for both settings.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def run_pair(scene_name: str, duration: float, chunk: int = 50, dl: float = 2.5e-3) -> list[dict]:
    """Run freeze on and off side by side in one process, alternating chunks of ``chunk`` steps, and time
    each with the process CPU clock, so that load from other processes affects both alike."""
    from coilbench.mujoco.belt import BeltSim
    from coilbench.scene import load_scene
    sims, scs = [], []
    for freeze in (True, False):
        sc = load_scene(scene_name, {"run.duration": duration, "mujoco.freeze": freeze, "numerics.dl": dl})
        scs.append(sc)
        sims.append(BeltSim.from_scene(sc))
    n = int(round(duration / sims[0].m.opt.timestep))
    cpu = [0.0, 0.0]
    stats = [{"ncon": [], "nefc": [], "clamp": [], "t": [], "cost": []} for _ in sims]
    k = 0
    while k < n:
        m_steps = min(chunk, n - k)
        for j, sim in enumerate(sims):
            c0 = time.process_time()
            for _ in range(m_steps):
                sim.step()
            dc = time.process_time() - c0
            cpu[j] += dc
            st = stats[j]
            st["ncon"].append(sim.d.ncon)
            st["nefc"].append(sim.d.nefc)
            st["clamp"].append(sim.clamp_height() - scs[j]["deploy.height"])
            st["t"].append(sim.t)
            st["cost"].append(1e3 * dc / m_steps)
        k += m_steps
    from coilbench.mujoco.run import pattern_metrics
    rows = []
    for j, sim in enumerate(sims):
        st = stats[j]
        clamp = np.array(st["clamp"])
        x = sim.positions()
        ic = sim.contact_index(x)
        pm = pattern_metrics(sim.trace(x), scs[j].derived()["Lgb_m"])
        rows.append({"freeze": j == 0, "n_nodes": sim.idx.n_nodes, "steps": sim.steps,
                     "step_cpu_ms": 1e3 * cpu[j] / sim.steps, "n_frozen": sim.n_frozen,
                     "step_cpu_ms_last_quarter": float(np.mean(st["cost"][3 * len(st["cost"]) // 4:])),
                     "mean_contacts": float(np.mean(st["ncon"])), "final_contacts": int(st["ncon"][-1]),
                     "final_rows": int(st["nefc"][-1]),
                     "nozzle_error_max_m": float(np.max(np.abs(clamp))), "nozzle_error_mean_m": float(np.mean(clamp)),
                     "nozzle_error_rms_m": float(np.sqrt(np.mean(np.square(clamp)))), "dl_m": sim.dl,
                     "heel": sim.heel().tolist(), "heel_twist_rad": sim.heel_twist(),
                     "trace": sim.trace().tolist(), "sim_time_s": sim.t,
                     "contact_distance_m": float(np.hypot(*x[ic, :2])) if ic >= 0 else None,
                     "pattern": pm.get("pattern"), "amplitude_bar": pm.get("amplitude_bar"),
                     "wavelength_bar": pm.get("wavelength_bar"), "max_strain": sim.max_strain(x)})
    return rows


def step_cost_scaling(sizes=(100, 200, 400, 800), steps: int = 300) -> list[dict]:
    """CPU time per mj_step of a free hanging rod (no contacts, no equalities) and of the same rod lying
    on the belt (every element in contact), against the number of vertices."""
    import mujoco
    from coilbench.mujoco.build import free_rod_xml, lying_rod_xml
    from coilbench.scene import load_scene
    out = []
    for n in sizes:
        dl = 2.5e-3
        pts = np.zeros((n, 3))
        pts[:, 2] = 1.0 + dl * np.arange(n)
        m = mujoco.MjModel.from_xml_string(free_rod_xml(pts, radius=1.6e-3, density=1180.0, young=1.3e6,
                                                        poisson=0.5, timestep=2.9e-3, gravity=9.81))
        d = mujoco.MjData(m)
        c0 = time.process_time()
        mujoco.mj_step(m, d, steps)
        free_ms = 1e3 * (time.process_time() - c0) / steps
        sc = load_scene("belt-meander", {"numerics.dl": dl})
        m = mujoco.MjModel.from_xml_string(lying_rod_xml(sc, direction="x", length=dl * (n - 1)))
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 50)
        c0 = time.process_time()
        mujoco.mj_step(m, d, steps)
        lying_ms = 1e3 * (time.process_time() - c0) / steps
        out.append({"n_nodes": n, "free_hanging_ms": free_ms, "lying_on_belt_ms": lying_ms, "contacts": int(d.ncon)})
        print(f"N={n:4d}: free {free_ms:.3f} ms/step, lying on the belt {lying_ms:.3f} ms/step "
              f"({d.ncon} contacts)", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="belt-meander")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default="runs/bench-mujoco")
    ap.add_argument("--scaling-only", action="store_true", help="only the step cost against N")
    ap.add_argument("--dl", type=float, default=2.5e-3, help="numerics.dl of the freeze pair [m]")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    scaling = step_cost_scaling()
    (out / "scaling.json").write_text(json.dumps(scaling, indent=2) + "\n")
    if a.scaling_only:
        return 0
    rows = run_pair(a.scene, a.duration, dl=a.dl)
    for r in rows:
        print(f"freeze={r['freeze']!s:<5} nodes={r['n_nodes']} frozen={r['n_frozen']} step={r['step_cpu_ms']:.3f} ms "
              f"(last quarter {r['step_cpu_ms_last_quarter']:.3f} ms) contacts(final)={r['final_contacts']} "
              f"rows={r['final_rows']}", flush=True)
    f, nf = rows
    hf, hn = np.array(f["heel"]), np.array(nf["heel"])
    from coilbench.compare import resample
    rms = float(np.sqrt(np.mean(np.sum((resample(hf, 50) - resample(hn, 50)) ** 2, axis=1))))
    summary = {"scene": a.scene, "duration_s": a.duration, "runs": rows,
               "freeze_speedup": nf["step_cpu_ms"] / f["step_cpu_ms"],
               "freeze_speedup_last_quarter": nf["step_cpu_ms_last_quarter"] / f["step_cpu_ms_last_quarter"],
               "freeze_heel_rms_change_m": rms,
               "nozzle_error": {k: f[k] for k in ("nozzle_error_max_m", "nozzle_error_mean_m", "nozzle_error_rms_m",
                                                   "dl_m")}}
    tf, tn = np.array(f["trace"]), np.array(nf["trace"])
    k = min(len(tf), len(tn))
    summary["freeze_trace_max_diff_m"] = float(np.max(np.linalg.norm(tf[:k] - tn[:k], axis=1))) if k else None
    print(f"freezing: step cost x{summary['freeze_speedup']:.2f} faster over the run, "
          f"x{summary['freeze_speedup_last_quarter']:.2f} in its last quarter; heel moved by RMS {rms:.3g} m; "
          f"traces differ by at most {summary['freeze_trace_max_diff_m']} m")
    print(f"nozzle height error: max {f['nozzle_error_max_m']:.3g} m, mean {f['nozzle_error_mean_m']:.3g} m, "
          f"rms {f['nozzle_error_rms_m']:.3g} m (dl = {f['dl_m']:.3g} m; a sawtooth, rms dl/sqrt(12) = "
          f"{f['dl_m'] / 12 ** 0.5:.3g} m)")
    for key in ("pattern", "amplitude_bar", "wavelength_bar", "contact_distance_m", "heel_twist_rad", "max_strain"):
        print(f"  {key}: freeze on {f[key]!r}, off {nf[key]!r}")
    summary["metric_change"] = {k: {"freeze": f[k], "no_freeze": nf[k]} for k in
                                ("pattern", "amplitude_bar", "wavelength_bar", "contact_distance_m",
                                 "heel_twist_rad", "max_strain", "n_frozen", "sim_time_s")}
    (out / "bench.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
