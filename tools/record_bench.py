#!/usr/bin/env python3
"""Recording overhead and file size of a belt run.

    nice python tools/record_bench.py                          # belt-meander, DER, 10 s of sim time
    nice python tools/record_bench.py --backend mujoco --duration 3 --repeat 2
    nice python tools/record_bench.py --record-options stride=1

Runs the scene without and with ``--record`` (default stride unless --record-options), alternating
(plain, recorded, plain, recorded, ...) so that load on a shared machine hits both alike, and reports
the smallest wall and process-CPU time of each (CPU time counts rerun's encoder thread and is less
sensitive to other users of a shared machine), their ratios, the time spent inside the sink, and the .rrd size per
simulated second. It also reads the file back and reports how long that takes. Nothing is asserted:
these are measurements of one machine at one moment.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default="belt-meander")
    ap.add_argument("--backend", default="der")
    ap.add_argument("--duration", type=float, default=10.0, help="run.duration [s] (default 10)")
    ap.add_argument("--repeat", type=int, default=2, help="pairs of runs (default 2)")
    ap.add_argument("--record-options", default=None, help="as for coilbench run --record-options")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--solver-direct", action="store_true",
                    help="DER belt only: drive solvers.der.belt directly, with the sink called from its "
                         "on_step hook as a backend would (rod + directors + twist, energies, heel twist, "
                         "trace, nozzle, contact point, belt origin); for use before the DER belt backend exists")
    args = ap.parse_args(argv)
    if args.solver_direct:
        return solver_direct(args)

    from coilbench import record as record_mod
    from coilbench.runner import run_scene
    from coilbench.rerun_sink import RecordOptions
    from coilbench.replay import read_recording
    from coilbench.scene import load_scene, parse_set

    overrides = parse_set(args.set)
    overrides["run.duration"] = args.duration
    scene = load_scene(args.scene, overrides)
    opts = RecordOptions.from_spec(args.record_options)

    # keep a handle on the recorder to read its own timer
    made = []
    orig = record_mod.make_recorder

    def spy(*a, **kw):
        r = orig(*a, **kw)
        made.append(r)
        return r

    record_mod.make_recorder = spy
    walls = {"plain": [], "recorded": []}
    cpus = {"plain": [], "recorded": []}  # process CPU time, all threads (rerun encodes in its own thread)
    sink_s, size, summ = [], None, None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # warm-up (imports, numba compilation) outside the timings: a short run, recorded
        short = load_scene(args.scene, {**overrides, "run.duration": min(args.duration, 0.2)})
        run_scene(short, args.backend, tmp / "warmup", record=tmp / "warmup" / "w.rrd", quiet=True,
                  record_options=opts)
        made.clear()
        for i in range(args.repeat):
            for mode in ("plain", "recorded"):
                out = tmp / f"{mode}{i}"
                rec_path = out / "recording.rrd" if mode == "recorded" else None
                t0, c0 = time.perf_counter(), time.process_time()
                summ = run_scene(scene, args.backend, out, record=rec_path, quiet=True,
                                 record_options=opts if mode == "recorded" else None).summary
                walls[mode].append(time.perf_counter() - t0)
                cpus[mode].append(time.process_time() - c0)
                if summ["status"] != "ok":
                    print(f"run {mode}{i} ended with status {summ['status']}: {summ['message']}")
                if mode == "recorded":
                    sink_s.append(made[-1].cpu_seconds_in_sink)
                    size = rec_path.stat().st_size
                    rrd = rec_path
                print(f"  {mode:<8} run {i}: {walls[mode][-1]:.3f} s wall, {cpus[mode][-1]:.3f} s CPU", flush=True)
        t0 = time.perf_counter()
        rec = read_recording(rrd)
        t_read = time.perf_counter() - t0
        n_frames = len(rec.rods["rod"].positions.steps) if "rod" in rec.rods else 0
        n_nodes = rec.rods["rod"].positions.data[-1].shape[0] if n_frames else 0
    sim = summ["sim_time_s"] or args.duration
    a, b = min(walls["plain"]), min(walls["recorded"])
    ca, cb = min(cpus["plain"]), min(cpus["recorded"])
    res = {
        "scene": args.scene, "backend": args.backend, "sim_time_s": sim, "steps": summ["steps"],
        "record_options": opts.__dict__, "wall_plain_s": a, "wall_recorded_s": b,
        "overhead_ratio": b / a - 1.0, "cpu_plain_s": ca, "cpu_recorded_s": cb, "cpu_overhead_ratio": cb / ca - 1.0,
        "sink_cpu_s": min(sink_s), "sink_cpu_fraction_of_plain_cpu": min(sink_s) / ca,
        "rrd_bytes": size, "rrd_bytes_per_sim_s": size / sim, "rod_frames": n_frames, "rod_nodes_last": n_nodes,
        "read_back_s": t_read, "all_walls": walls, "all_cpu": cpus,
    }
    print(json.dumps(res, indent=2))
    print(f"\n{args.scene}/{args.backend}, {sim:g} s simulated, {summ['steps']} steps, stride {opts.stride}: "
          f"wall: plain {a:.2f} s, recorded {b:.2f} s -> {100 * (b / a - 1):+.1f}%; "
          f"CPU: plain {ca:.2f} s, recorded {cb:.2f} s -> {100 * (cb / ca - 1):+.1f}% "
          f"(CPU time inside the sink {min(sink_s):.3f} s = {100 * min(sink_s) / ca:.1f}% of the plain CPU time); "
          f"file {size / 1e6:.2f} MB = {size / sim / 1e3:.0f} kB per simulated second; "
          f"{n_frames} rod frames of {n_nodes} nodes; read back in {t_read:.2f} s")
    return 0


def solver_direct(args) -> int:
    import numpy as np

    from coilbench.rerun_sink import RecordOptions, RerunRecorder
    from coilbench.replay import read_recording
    from coilbench.scene import load_scene, parse_set
    from solvers.der import RodMaterial
    from solvers.der.belt import BeltParams, BeltSimulation

    overrides = parse_set(args.set)
    overrides["run.duration"] = args.duration
    scene = load_scene(args.scene, overrides)
    p = scene.params
    opts = RecordOptions.from_spec(args.record_options)

    def make():
        mat = RodMaterial(radius=p["rod.radius"], density=p["rod.density"], young=p["rod.young"],
                          poisson=p["rod.poisson"], kappa_n=p["rod.kappa_n"])
        return BeltSimulation(mat, BeltParams(height=p["deploy.height"], speed=p["deploy.speed"],
                                              belt_speed=p["belt.speed"], dl=p["numerics.dl"],
                                              dt=p["numerics.dt"]))

    def hook(rec):
        g = p["run.gravity"]

        def on_step(sim):
            k = sim.steps
            if not rec.wants(k):
                return
            rod, t = sim.rod, sim.t
            m1, m2 = rod.material_frames()
            rec.rod(k, t, rod.x, np.stack([m1, m2, rod.tangent], axis=1), twist=rod.theta)
            se, be, te = rod.elastic_energies()
            rec.scalars(k, t, "energy", {"stretch": se, "bend": be, "twist": te,
                                         "gravity": rod.gravity_energy(g), "kinetic": rod.kinetic_energy()})
            rec.scalars(k, t, "heel", {"twist_bar": sim.heel_twist_bar()})
            rec.trace(k, t, sim.trace_array())
            rec.belt(k, t, [p["belt.speed"] * t, 0.0, 0.0])
            rec.points(k, t, "nozzle", [0.0, 0.0, p["deploy.height"]])
            ic = sim.contact_index()
            if ic >= 0:
                rec.points(k, t, "contact", rod.x[ic])
        return on_step

    make().run(0.05)  # numba compile outside the timings
    walls = {"plain": [], "recorded": []}
    cpus = {"plain": [], "recorded": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for mode in ("plain", "recorded"):
                sim = make()
                rec = RerunRecorder(Path(tmp) / f"r{i}.rrd", scene=scene, backend="der", options=opts) \
                    if mode == "recorded" else None
                t0, c0 = time.perf_counter(), time.process_time()
                res = sim.run(args.duration, on_step=hook(rec) if rec else None)
                if rec:
                    rec.close()
                walls[mode].append(time.perf_counter() - t0)
                cpus[mode].append(time.process_time() - c0)
                print(f"  {mode:<8} run {i}: {walls[mode][-1]:.3f} s wall, {cpus[mode][-1]:.3f} s CPU, "
                      f"status {res.status.value}", flush=True)
                if rec:
                    sink, size, path = rec.cpu_seconds_in_sink, rec.path.stat().st_size, rec.path
        t0 = time.perf_counter()
        r = read_recording(path)
        t_read = time.perf_counter() - t0
        rod = r.rods["rod"]
    sim_s = res.t
    a, b = min(walls["plain"]), min(walls["recorded"])
    ca, cb = min(cpus["plain"]), min(cpus["recorded"])
    print(json.dumps({"walls": walls, "cpus": cpus}, indent=1))
    print(f"\n{args.scene} via solvers.der.belt (sink called from on_step), {sim_s:g} s simulated, {res.steps} steps, "
          f"stride {opts.stride}: wall: plain {a:.2f} s, recorded {b:.2f} s -> {100 * (b / a - 1):+.1f}%; "
          f"CPU: plain {ca:.2f} s, recorded {cb:.2f} s -> {100 * (cb / ca - 1):+.1f}% "
          f"(CPU time inside the sink {sink:.3f} s = {100 * sink / ca:.2f}% of the plain CPU time); "
          f"file {size / 1e6:.2f} MB = {size / sim_s / 1e3:.0f} kB per simulated second; "
          f"{len(rod.positions.steps)} rod frames, last of {len(rod.positions.data[-1])} nodes; "
          f"read back in {t_read:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
