#!/usr/bin/env python3
"""MuJoCo 4 belt: the cost of the deposited rod, and what taking it out of the model changes.

    python tools/mujoco_bench.py [--scene belt-meander] [--duration 60] [--variants keep,remove]
                                 [--keep-behind 5,2] [--checkpoints 40,120] [--set KEY=VALUE ...]
                                 [--out runs/bench-mujoco]

Runs the variants side by side in one process, alternating chunks of 0.5 s of simulated time, each timed with the
process CPU clock (and the wall clock), so that load from other processes affects them alike:

- ``keep``: mujoco.deposited = 'keep', the model holds the whole rod;
- ``remove``: mujoco.deposited = 'remove' at each --keep-behind value [L_gb] (rod lying further behind the
  contact point leaves the model, coilbench.mujoco.belt);
- ``remove-free``: as ``remove`` at the first --keep-behind, with the new first vertex a free end instead of the
  sink clamp (the alternative measured against it);
- ``keep-perturbed``: ``keep`` with the initial perturbation's amplitude changed by 1e-4 (relative): the noise
  floor of the metrics, how much they move under a change that is not the deposited rod's.

Reports per variant the CPU and wall time per simulated second, cumulative at each checkpoint [s] and over each
interval between checkpoints, the model's size, the rebuilds, and the run's metrics (coilbench.runner's analysis of
the trace: pattern, amplitude, wavelength, coil radius; the backend's contact distance and heel twist), with the
relative change of each against ``keep`` when it ran. Writes OUT/bench.json and OUT/bench.md.
"""
from __future__ import annotations

import argparse
import json
import time

from coilbench.benchmarking import fmt, markdown_table, runs_dir

CHUNK_S = 0.5        # simulated seconds per chunk of the alternation
METRICS = ("pattern", "amplitude_bar", "wavelength_bar", "coil_radius_bar", "loop_radius_bar",
           "contact_distance_mean_m", "contact_y_rms_m", "heel_twist_rms_rad", "max_strain")


def variants(names, keep_behind, lgb):
    """[(label, overrides, free_end)] of the requested variants."""
    out = []
    for name in names:
        if name == "keep":
            out.append(("keep", {"mujoco.deposited": "keep"}, False))
        elif name == "remove":
            out += [(f"remove {kb:g} L_gb", {"mujoco.deposited": "remove", "mujoco.keep_behind": kb * lgb}, False)
                    for kb in keep_behind]
        elif name == "keep-perturbed":
            out.append(("keep-perturbed", {"mujoco.deposited": "keep", "mujoco.perturbation": "PERTURBED"}, False))
        elif name == "remove-free":
            out.append((f"remove {keep_behind[0]:g} L_gb, free end",
                        {"mujoco.deposited": "remove", "mujoco.keep_behind": keep_behind[0] * lgb}, True))
        else:
            raise SystemExit(f"--variants: each must be keep, keep-perturbed, remove or remove-free [-], got {name!r}")
    return out


def run(scene_name, duration, names, keep_behind, checkpoints, sets):
    import mujoco
    from coilbench.analysis import trace_analysis
    from coilbench.mujoco.run import BeltRun
    from coilbench.mujoco.settings import derive_settings
    from coilbench.scene import load_scene
    base = load_scene(scene_name, {**sets, "run.duration": duration})
    lgb = base.derived()["Lgb_m"]
    runs = []
    for label, over, free in variants(names, keep_behind, lgb):
        if over.get("mujoco.perturbation") == "PERTURBED":
            over["mujoco.perturbation"] = (1.0 + 1e-4) * base["run.perturbation"]
        r = BeltRun(derive_settings(base.with_overrides({**sets, "run.duration": duration, **over})))
        r.sim.sink_clamp = not free
        runs.append({"label": label, "run": r, "cpu": 0.0, "wall": 0.0, "marks": [], "nodes": [], "ncon": []})
    chunk = max(1, int(round(CHUNK_S / runs[0]["run"].s.timestep)))
    marks = sorted(c for c in checkpoints if c <= duration)
    live = list(runs)
    while live:
        for v in list(live):
            r = v["run"]
            c0, w0 = time.process_time(), time.perf_counter()
            going = r.advance(chunk)
            v["cpu"] += time.process_time() - c0
            v["wall"] += time.perf_counter() - w0
            v["nodes"].append(r.sim.idx.n_nodes)
            v["ncon"].append(int(r.sim.d.ncon))
            t = r.sim.t
            while len(v["marks"]) < len(marks) and t >= marks[len(v["marks"])] - 1e-9:
                v["marks"].append({"t": t, "cpu_s": v["cpu"], "wall_s": v["wall"]})
            if not going:
                live.remove(v)
    print(f"MuJoCo {mujoco.__version__}, {scene_name}, {duration:g} s, dl = {runs[0]['run'].s.dl:g} m, "
          f"dt = {runs[0]['run'].s.timestep:.4g} s", flush=True)
    rows = []
    for v in runs:
        res = v["run"].result()
        m = dict(res.metrics)
        m.update(trace_analysis(res.trace, lgb))
        prev = {"t": 0.0, "cpu_s": 0.0, "wall_s": 0.0}
        per = []
        for mk in v["marks"]:
            dt = mk["t"] - prev["t"]
            per.append({"t": mk["t"], "cpu_per_sim_s": mk["cpu_s"] / mk["t"], "wall_per_sim_s": mk["wall_s"] / mk["t"],
                        "interval_cpu_per_sim_s": (mk["cpu_s"] - prev["cpu_s"]) / dt if dt > 0 else None})
            prev = mk
        rows.append({"variant": v["label"], "status": res.status.value, "message": res.message,
                     "sim_time_s": res.sim_time_s, "cpu_s": v["cpu"], "wall_s": v["wall"],
                     "cpu_per_sim_s": v["cpu"] / max(res.sim_time_s, 1e-12),
                     "wall_per_sim_s": v["wall"] / max(res.sim_time_s, 1e-12), "checkpoints": per,
                     "model_nodes_max": m["model_nodes_max"], "model_nodes_final": m["model_nodes_final"],
                     "n_nodes": m["n_nodes"], "n_removed_final": m["n_removed_final"],
                     "n_removed_slipping": m["n_removed_slipping"], "rebuilds": m["rebuilds"],
                     "rebuild_wall_s": m["rebuild_cost_s"], "contacts_max": max(v["ncon"]),
                     "metrics": {k: m.get(k) for k in METRICS}, "trace_points": m["trace_points"]})
    ref = next((r for r in rows if r["variant"] == "keep"), None)
    for r in rows:
        r["change_vs_keep"] = None if ref is None or r is ref else {
            k: (r["metrics"][k] / ref["metrics"][k] - 1.0) if isinstance(r["metrics"][k], float)
            and isinstance(ref["metrics"][k], float) and ref["metrics"][k] != 0 else
            (r["metrics"][k] == ref["metrics"][k] if k == "pattern" else None) for k in METRICS}
    return {"mujoco": mujoco.__version__, "scene": scene_name, "duration_s": duration, "sets": sets,
            "dl_m": runs[0]["run"].s.dl, "timestep_s": runs[0]["run"].s.timestep, "lgb_m": lgb, "rows": rows}


def report(out: dict) -> str:
    lines = [f"# MuJoCo {out['mujoco']}: {out['scene']}, {out['duration_s']:g} s, dl = {out['dl_m']:g} m, "
             f"dt = {out['timestep_s']:.4g} s", ""]
    head = ["variant", "status", "CPU s / sim s", "wall s / sim s", "model nodes max", "rebuilds", "removed",
            "removed slipping", "contacts max"]
    lines.append(markdown_table(head, [[r["variant"], r["status"], r["cpu_per_sim_s"], r["wall_per_sim_s"],
                                        r["model_nodes_max"], r["rebuilds"], r["n_removed_final"],
                                        r["n_removed_slipping"], r["contacts_max"]] for r in out["rows"]]))
    lines += ["", "CPU s per simulated second, cumulative to the checkpoint (and over the interval ending there):", ""]
    ts = [c["t"] for c in out["rows"][0]["checkpoints"]]
    lines.append(markdown_table(["variant"] + [f"t = {t:.0f} s" for t in ts],
                                [[r["variant"]] + [f"{fmt(c['cpu_per_sim_s'])} ({fmt(c['interval_cpu_per_sim_s'])})"
                                                   for c in r["checkpoints"]] for r in out["rows"]]))
    lines += ["", "Metrics at the end of the run (relative change against keep):", ""]
    lines.append(markdown_table(["variant"] + list(METRICS), [
        [r["variant"]] + [fmt(r["metrics"][k]) + ("" if not r["change_vs_keep"] or r["change_vs_keep"][k] is None
                                                  or k == "pattern" else f" ({100 * r['change_vs_keep'][k]:+.2f} %)")
                          for k in METRICS] for r in out["rows"]]))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from coilbench.paths import write_json, write_text
    from coilbench.scene import parse_set
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="belt-meander")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    ap.add_argument("--variants", default="keep,remove", help="keep, keep-perturbed, remove, remove-free (comma "
                    "separated)")
    ap.add_argument("--keep-behind", default="5,2", help="mujoco.keep_behind values of 'remove' [L_gb]")
    ap.add_argument("--checkpoints", default="40,60,120,300", help="times of the cost readings [s]")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene overrides")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    out_dir = runs_dir("bench-mujoco") if a.out is None else __import__("pathlib").Path(a.out)
    kb = [float(x) for x in a.keep_behind.split(",") if x]
    res = run(a.scene, a.duration, [x for x in a.variants.split(",") if x], kb,
              [float(x) for x in a.checkpoints.split(",") if x], parse_set(a.set))
    text = report(res)
    print(text)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "bench.json", res)
    write_text(out_dir / "bench.md", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
