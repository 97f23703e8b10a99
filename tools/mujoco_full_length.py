"""MuJoCo 4 (flexcomp) and MuJoCo 3.17 (cable plugin) against the DER at full length: belt-meander and
belt-static-curved, two resolutions.

    python tools/mujoco_full_length.py run --point meander --backend mujoco-cable --dl 0.01 [--duration 60]
        [--set KEY=VALUE --variant NAME]
    python tools/mujoco_full_length.py cost [--point meander] --dl 0.01 [--marks 40 60 120] [--every 5]
        [--set KEY=VALUE] [--steps N] [--variant NAME] [--cpu-limit S]   # the cable's rows at each mark, its cost
    python tools/mujoco_full_length.py damping --point meander --dl 0.01 --steps 10 3 1
    python tools/mujoco_full_length.py decay --dl 0.01 [--steps 10 3 1 0.5]
    python tools/mujoco_full_length.py twist                                   # static-curved: twist vs coiling
    python tools/mujoco_full_length.py report [--out docs/results/mujoco_full_length.md]

``run`` runs one row as ``PYTHON -m coilbench run PRESET --backend B --set numerics.dl=DL --set mujoco.dl=DL
[--set run.duration=T]`` in a child process, with the main environment's Python for der and mujoco and the cable
environment's (:func:`coilbench.benchmarking.cable_python`, ``COILBENCH_CABLE_VENV``) for mujoco-cable. Its folder
``runs/mujoco_full_length/POINT-dlDLmm/BACKEND/`` gets the run's outputs and ``cost.json``: the child's CPU time
(``resource.getrusage(RUSAGE_CHILDREN)``), its wall time, the commit and the command. Runs are made one at a
time; the wall time of a run depends on the machine's load, the CPU time much less.

``cost`` (the cable environment's Python) runs one cable belt run at dl to the last mark, writes the run so far
as a row at each mark and records its cost per simulated second and what the step's cost follows
(:func:`cmd_cost`), into ``runs/mujoco_full_length/cost-POINT-dlDLmm[-VARIANT].json``. ``damping`` runs belt scenes at other joint dampings, ``decay``
measures the damping ratio of a cantilever's free oscillation (cable at several dampings, the DER).

``report`` reads every run folder and writes the table: pattern, A, lambda, R_C (coil radius), contact distance
(lengths over L_gb; the metrics of :func:`coilbench.studies.crosscheck_table._row`, the analysis step's), heel
twist, wall and CPU time, the MuJoCo version of each row and its commit; then each MuJoCo row against the DER
at the same dl (:func:`coilbench.compare.compare`), and the cost files. Text below NOTES_MARK in the output is
kept.
"""
from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from coilbench.benchmarking import git_head

ROOT = Path(__file__).resolve().parents[1]

RUNS = ROOT / "runs" / "mujoco_full_length"
DEFAULT_OUT = ROOT / "docs" / "results" / "mujoco_full_length.md"
POINTS = {"meander": "belt-meander", "static-curved": "belt-static-curved"}
BACKENDS = ("der", "mujoco", "mujoco-cable")
#: report rewrites the file above this line and keeps what follows it (the notes written by hand)
NOTES_MARK = "<!-- notes: kept by tools/mujoco_full_length.py report -->"


def run_dir(point: str, dl: float, backend: str, variant: str = "") -> Path:
    """The folder of one row: ``POINT-dlDLmm[-VARIANT]/BACKEND`` (a variant: a row run with other settings)."""
    return RUNS / (f"{point}-dl{dl * 1e3:.3g}mm" + (f"-{variant}" if variant else "")) / backend


def _sets(pairs) -> dict:
    """--set KEY=VALUE pairs as scene overrides (:func:`coilbench.scene.parse_set`, as the CLI's)."""
    from coilbench.scene import parse_set
    return parse_set(pairs)


def _python(backend: str) -> Path:
    from coilbench.benchmarking import cable_python
    return cable_python() if backend == "mujoco-cable" else Path(sys.executable)


def cmd_run(a) -> int:
    from coilbench.schema import ConfigError
    if a.point not in POINTS or a.backend not in BACKENDS or not a.dl > 0 or (a.duration is not None
                                                                              and not a.duration > 0):
        raise ConfigError(f"--point {a.point!r} (one of {', '.join(POINTS)}), --backend {a.backend!r} (one of "
                          f"{', '.join(BACKENDS)}), --dl {a.dl!r} (> 0 [m]), --duration {a.duration!r} (> 0 [s])")
    py = _python(a.backend)
    if not py.exists():
        raise ConfigError(f"--backend {a.backend}: its Python {py} does not exist (tools/quickstart.py test makes it)")
    out = run_dir(a.point, a.dl, a.backend, a.variant)
    sets = [f"numerics.dl={a.dl!r}", f"mujoco.dl={a.dl!r}"] + ([f"run.duration={a.duration!r}"] if a.duration else [])
    sets += list(a.set or [])
    cmd = [str(py), "-m", "coilbench", "run", POINTS[a.point], "--backend", a.backend, "--out", str(out), "-q"]
    for s in sets:
        cmd += ["--set", s]
    out.mkdir(parents=True, exist_ok=True)
    commit = git_head()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(out / "run.log", "w") as log:
        rc = subprocess.run(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    from coilbench.paths import write_json
    write_json(out / "cost.json", {"cpu_s": cpu, "wall_s": wall, "returncode": rc, "commit": commit, "command": cmd})
    print(f"{a.point} dl={a.dl:g} {a.backend}: rc {rc}, wall {wall:.1f} s, CPU {cpu:.1f} s ({out})", flush=True)
    return rc


def cmd_cost(a) -> int:
    """The cable's belt rows of --point at dl and their cost, from one run to the last --marks time: at each mark
    the run so far is a row (outputs and analysis as ``coilbench run`` of that duration, into :func:`run_dir`
    (point, dl, 'mujoco-cable', VARIANT-T<mark>s), with its ``cost.json``: this process's CPU and wall time so far);
    the dynamics does not depend on run.duration (the cable's model holds no reservoir), so each is the run of that
    duration. Every --every simulated seconds it records what the step's cost follows: the CPU per simulated second
    of the interval, the model's vertices (and how many lie on the belt), contacts (d.ncon), constraint rows
    (d.nefc) and solver iterations per step, rebuilds and removed vertices still slipping over the belt. A 40 s
    run's cost per simulated second is CPU(40 s) / 40 s, a 120 s run's CPU(120 s) / 120 s: their ratio is the
    removal's target (within 1.25x). --set: scene overrides; --steps: the joint damping CABLE_DAMPING_STEPS;
    --snapshot T: the model and state at the first interval at or after T, pickled for stepping a frozen copy
    (solver options). --cpu-limit S: stop after S CPU seconds; the run so far is then a row of the time reached
    (run.duration = that time, to 0.1 s). Writes ``runs/mujoco_full_length/cost-POINT-dlDLmm[-VARIANT].json``. Runs in the cable
    environment's Python."""
    import mujoco
    import coilbench.mujoco.cable as cable
    from coilbench.analysis import analyse
    from coilbench.backends import mujoco_cable
    from coilbench.mujoco.belt import CONTACT_TOL
    from coilbench.mujoco.build import keep_run_model
    from coilbench.mujoco.settings import derive_settings
    from coilbench.paths import write_json
    from coilbench.result import write_outputs
    from coilbench.scene import load_scene
    if a.steps is not None:
        cable.CABLE_DAMPING_STEPS = float(a.steps)
    marks = sorted(a.marks)
    sc = load_scene(POINTS[a.point], {"numerics.dl": a.dl, "mujoco.dl": a.dl, "run.duration": marks[-1],
                                      **_sets(a.set)})
    mujoco_cable.check(sc)
    commit = git_head()
    cmd = ["tools/mujoco_full_length.py", "cost", "--point", a.point, "--dl", repr(a.dl), "--marks", *map(repr, marks)]
    cmd += [f"--set={kv}" for kv in a.set or []] + ([f"--steps={a.steps!r}"] if a.steps is not None else [])
    c0, t0 = time.process_time(), time.perf_counter()
    run = cable.cable_belt_run(derive_settings(sc))
    sim = run.sim
    rows, ivals = [], []
    acc = {"ncon": 0, "nefc": 0, "niter": 0, "nodes": 0, "n": 0}
    last = {"cpu": time.process_time(), "t": 0.0, "rebuilds": 0, "slip": 0, "next": a.every}
    def write_row(T: float, cpu: float, c0: float) -> float:
        """The run so far as the row of duration T; returns c0 moved by the time writing it took."""
        wall = time.perf_counter() - t0
        rows.append({"t_s": T, "cpu_s": cpu - c0, "cpu_per_sim_s": (cpu - c0) / T, "wall_s": wall,
                     "wall_per_sim_s": wall / T})
        print(json.dumps(rows[-1]), flush=True)
        res = cable.cable_belt_result(run)
        if res.status.value == "ok":
            res.message = f"ran {T:g} s of simulated time"
        sc_t = sc.with_overrides({"run.duration": T})
        res.metrics.update(analyse(sc_t, res))
        out = run_dir(a.point, a.dl, "mujoco-cable", "-".join(filter(None, [a.variant, f"T{T:g}s"])))
        keep_run_model(res, out)
        write_outputs(out, scene=sc_t, backend="mujoco-cable", result=res, wall_time_s=wall)
        write_json(out / "cost.json", {"cpu_s": cpu - c0, "wall_s": wall, "commit": commit, "command": cmd,
                                       "steps": cable.CABLE_DAMPING_STEPS, "from": f"the run to {marks[-1]:g} s"})
        return c0 + time.process_time() - cpu         # (writing a row is not the run's cost)

    stopped = False
    while not run.done:
        if a.cpu_limit is not None and time.process_time() - c0 > a.cpu_limit:
            stopped = True                          # the budget: the run so far is the last row
            break
        run.advance(1)
        d = sim.d
        acc["ncon"] += d.ncon
        acc["nefc"] += d.nefc
        acc["niter"] += int(np.sum(d.solver_niter[: max(d.nisland, 1)]))
        acc["nodes"] += sim.idx.n_nodes
        acc["n"] += 1
        cpu = time.process_time()
        if d.time >= last["next"] - 1e-9 or run.done:
            n = acc["n"]
            ic = sim.contact_index()
            z = sim.idx.positions(d)[:, 2]
            ivals.append({"t_s": round(d.time, 6), "cpu_per_sim_s": (cpu - last["cpu"]) / (d.time - last["t"]),
                          "model_nodes": acc["nodes"] / n,
                          "lying": int(np.sum(z < sim.settings.radius * (1.0 + CONTACT_TOL))),
                          "suspended": int(sim.i_low - ic) if ic >= 0 else None,
                          "ncon": acc["ncon"] / n, "nefc": acc["nefc"] / n, "solver_iter": acc["niter"] / n,
                          "rebuilds": sim.rebuilds - last["rebuilds"], "removed": sim.lo,
                          "removed_slipping": sim.n_removed_slipping - last["slip"]})
            print(json.dumps(ivals[-1]), flush=True)
            if a.snapshot is not None and d.time >= a.snapshot:
                _save_snapshot(sim, RUNS / f"snapshot-{a.point}-dl{a.dl * 1e3:.3g}mm-t{a.snapshot:g}.pkl")
                a.snapshot = None
            last.update(cpu=cpu, t=d.time, rebuilds=sim.rebuilds, slip=sim.n_removed_slipping,
                        next=last["next"] + a.every)
            acc.update(ncon=0, nefc=0, niter=0, nodes=0, n=0)
        while len(rows) < len(marks) and d.time >= marks[len(rows)] - 1e-9:
            c0 = write_row(marks[len(rows)], cpu, c0)
            last["cpu"] = time.process_time()
    if stopped and sim.t > (rows[-1]["t_s"] if rows else 0.0) + 1.0:
        c0 = write_row(math.floor(sim.t * 10.0) / 10.0, time.process_time(), c0)
    elif not stopped and len(rows) < len(marks):    # ended early: the run so far is the last mark's row
        c0 = write_row(marks[-1], time.process_time(), c0)
    m = run.result().metrics
    name = f"cost-{a.point}-dl{a.dl * 1e3:.3g}mm" + (f"-{a.variant}" if a.variant else "")
    write_json(RUNS / f"{name}.json", {
        "point": a.point, "variant": a.variant, "sets": _sets(a.set), "damping_steps": cable.CABLE_DAMPING_STEPS,
        "dl_m": a.dl, "timestep_s": m.get("timestep_s"), "mujoco_version": mujoco.__version__, "commit": commit,
        "status": run.status.value, "sim_time_s": sim.t,
        "message": f"stopped at t = {sim.t:.4g} s by --cpu-limit {a.cpu_limit:g} s" if stopped else run.message,
        "model_nodes_max": m.get("model_nodes_max"), "n_nodes": m.get("n_nodes"),
        "rebuilds": m.get("rebuilds"), "rebuild_cost_s": m.get("rebuild_cost_s"), "marks": rows, "intervals": ivals})
    print(f"{run.status.value}: {'stopped by --cpu-limit' if stopped else run.message} at t = {sim.t:.4g} s "
          f"(CPU {time.process_time() - c0:.0f} s)", flush=True)
    return 0


def _save_snapshot(sim, path: Path) -> None:
    """The cable model's MJCF and state (qpos, qvel, warm start, equality data, time, drive addresses) as a pickle,
    for stepping a frozen copy of the running model with other solver options."""
    import pickle
    d, m = sim.d, sim.m
    path.write_bytes(pickle.dumps({
        "xml": sim.xml, "qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "ws": d.qacc_warmstart.copy(),
        "eq_data": m.eq_data.copy(), "time": d.time, "timestep": m.opt.timestep, "feeder_q": sim.feeder_q,
        "feeder_v": sim.feeder_v, "sink_q": sim.sink_q, "sink_v": sim.sink_v, "v": sim.v, "vb": sim.vb}))


def coiling_twist(t, x, y, twist, *, window: float = 4.0, t_min: float = 10.0) -> dict:
    """The coiling sense and the heel twist of a static-belt run, from its series: the contact point's angle
    phi(t) about its mean position after t_min [s] (unwrapped), the coiling rate dphi/dt and the twist rate
    d(twist)/dt as least-squares slopes over windows of ``window`` [s] from t_min on, the times where the
    coiling rate changes sign (coiling inversions), and the twist per coiled angle d(twist)/d(phi) (median over
    the windows; a clamped nozzle injects -1 rad of twist per rad coiled when the rod's link is conserved).
    ``twist``: the heel's total twist [rad], or any quantity of the same sign (the DER series' twist rate times
    L_gb)."""
    t, x, y, tw = (np.asarray(v, dtype=float) for v in (t, x, y, twist))
    late = t >= t_min
    phi = np.unwrap(np.arctan2(y - np.mean(y[late]), x - np.mean(x[late])))
    edges = np.arange(t_min, t[-1] - 0.5 * window + 1e-9, window)
    rows = []
    for a in edges:
        m = (t >= a) & (t < a + window)
        if m.sum() < 3:
            continue
        rows.append((a + 0.5 * window, np.polyfit(t[m], phi[m], 1)[0], np.polyfit(t[m], tw[m], 1)[0]))
    tc, w, dtw = (np.array(v) for v in zip(*rows))
    flips = [float(0.5 * (tc[i] + tc[i + 1])) for i in range(len(w) - 1) if w[i] * w[i + 1] < 0]
    return {"coiling_rate_rad_s": w.tolist(), "twist_rate": dtw.tolist(), "window_t_s": tc.tolist(),
            "inversions_s": flips, "first_sense": "ccw" if w[0] > 0 else "cw",
            "twist_per_coil_angle": float(np.median(dtw / w)),
            "same_sign_fraction": float(np.mean(np.sign(dtw) == -np.sign(w)))}


def cmd_twist(a) -> int:
    """The heel twist of every belt-static-curved row against its coiling: :func:`coiling_twist` of its series
    (MuJoCo rows: the heel's total twist; the DER's: its twist rate times L_gb, of the same sign), printed and
    written to ``runs/mujoco_full_length/twist.json`` for the report."""
    from coilbench.paths import write_json
    out = []
    for d in sorted(RUNS.glob("static-curved-dl*mm*")):
        for b in BACKENDS:
            f = d / b / "series.npz"
            if not f.exists():
                continue
            z = np.load(f)
            tw = z["heel_twist_bar"] if b == "der" else z["heel_twist"]
            r = coiling_twist(z["t"], z["contact_x"], z["contact_y"], tw)
            summ = json.loads((d / b / "summary.json").read_text())
            r.update(row=d.name, backend=b, twist_unit="twist rate x L_gb [-]" if b == "der" else "rad",
                     heel_twist_final=summ["metrics"].get("heel_twist_final_rad"),
                     twist_extreme=float(tw[np.argmax(np.abs(tw))]), t_extreme_s=float(z["t"][np.argmax(np.abs(tw))]))
            out.append(r)
            print(json.dumps({k: r[k] for k in ("row", "backend", "first_sense", "inversions_s",
                                                "twist_per_coil_angle", "same_sign_fraction", "twist_extreme",
                                                "t_extreme_s", "heel_twist_final")}), flush=True)
    write_json(RUNS / "twist.json", {"rows": out, "commit": git_head()})
    return 0


def damping_dir(point: str, dl: float, steps: float) -> Path:
    return RUNS / "damping" / f"{point}-dl{dl * 1e3:.3g}mm-N{steps:g}" / "mujoco-cable"


def cmd_damping(a) -> int:
    """The cable's belt runs at joint damping CABLE_DAMPING_STEPS = N for each --steps N (this process, the cable
    environment's Python), through the runner (outputs and analysis as ``coilbench run``)."""
    import coilbench.mujoco.cable as cable
    from coilbench.paths import write_json
    from coilbench.runner import run_scene
    from coilbench.scene import load_scene
    for n in a.steps:
        cable.CABLE_DAMPING_STEPS = float(n)
        sc = load_scene(POINTS[a.point], {"numerics.dl": a.dl, "mujoco.dl": a.dl, "run.duration": a.duration})
        out = damping_dir(a.point, a.dl, n)
        c0, t0 = time.process_time(), time.perf_counter()
        run = run_scene(sc, "mujoco-cable", out, quiet=True)
        write_json(out / "cost.json", {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0,
                                       "commit": git_head(), "steps": n})
        print(f"N={n:g}: {run.result.status.value} {run.result.message} (CPU {time.process_time() - c0:.0f} s)",
              flush=True)
    return 0


def _decay_rate(t, z, omega):
    """(damping ratio, angular frequency [rad/s], extrema used) of a free oscillation z(t) about 0: the extrema of
    |z| after the first period (of the nominal ``omega``), their spacing (half periods) giving omega_d, log |z|
    fitted linearly in t giving the rate sigma; zeta = sigma / omega_d."""
    t, z = np.asarray(t), np.asarray(z)
    k = np.nonzero((np.abs(z[1:-1]) >= np.abs(z[:-2])) & (np.abs(z[1:-1]) > np.abs(z[2:])))[0] + 1
    k = k[t[k] > 2.0 * math.pi / omega]
    sigma = -np.polyfit(t[k], np.log(np.abs(z[k])), 1)[0]
    omega_d = math.pi / float(np.mean(np.diff(t[k])))
    return float(sigma / omega_d), omega_d, int(len(k))


def cmd_decay(a) -> int:
    """Free oscillation of a cantilever, zero gravity, released from a small static tip deflection (1 % of L):
    the damping ratio of its first mode from the decay of the tip's oscillation, for the cable at its belt step
    and joint damping CABLE_DAMPING_STEPS = N (each --steps), and for the DER at its belt step (implicit Euler).
    The cantilever's length makes its first frequency the heel's pendulum frequency sqrt(g / L_gb) of the belt
    presets' rod; the rod, dl and the time steps are belt-meander's at --dl."""
    import mujoco
    from dataclasses import replace
    from coilbench.mujoco.cable import CableRod, cable_damping, cable_rod_xml, cable_settings
    from coilbench.mujoco.settings import derive_settings
    from coilbench.paths import write_json
    from coilbench.scene import load_scene
    from solvers.der import Constraints, Environment, Loads, NewtonSettings, RodMaterial, solve_static, step, straight_rod
    sc = load_scene("belt-meander", {"numerics.dl": a.dl, "mujoco.dl": a.dl})
    s = replace(cable_settings(derive_settings(sc)), gravity=0.0)
    lgb = sc.derived()["Lgb_m"]
    EI, rhoA = s.bending_stiffness, s.density * math.pi * s.radius ** 2
    omega = math.sqrt(9.81 / lgb)
    L = math.sqrt(3.516 * math.sqrt(EI / rhoA) / omega)
    n_edges = max(2, int(round(L / a.dl)))
    F = 0.01 * L * 3.0 * EI / L ** 3                     # tip force of a 1 % tip deflection (linear beam)
    t_end = a.periods * 2.0 * math.pi / omega
    rows = []
    dl = L / n_edges
    pts = np.zeros((n_edges + 1, 3))
    pts[:, 0] = dl * np.arange(n_edges + 1)
    sc_c = replace(s, dl=dl)
    for n in a.steps:
        damping = cable_damping(sc_c, n)
        m = mujoco.MjModel.from_xml_string(cable_rod_xml(sc_c, pts, clamped=True, damping=damping))
        d = mujoco.MjData(m)
        rod = CableRod(m, n_edges + 1, dl)
        # the static deflection: the tip force with critical damping of mode 1, then released
        m.dof_damping[:] = 2.0 * EI / dl / omega
        d.xfrc_applied[rod.body[-1], 2] = -F
        mujoco.mj_step(m, d, int(round(30 * 2 * math.pi / omega / m.opt.timestep)))
        d.xfrc_applied[:] = 0.0
        d.qvel[:] = 0.0
        d.time = 0.0
        m.dof_damping[:] = damping
        ts, zs = [], []
        while d.time < t_end:
            mujoco.mj_step(m, d)
            ts.append(d.time)
            zs.append(rod.positions_top_first(d)[-1, 2])
        zeta, w, npk = _decay_rate(ts, zs, omega)
        rows.append({"model": f"cable N={n:g}", "dt_s": m.opt.timestep, "zeta": zeta, "omega_rad_s": w,
                     "extrema": npk, "zeta_model": n * m.opt.timestep * w / 2.0,
                     "model_rule": "stiffness-proportional: N dt omega / 2"})
        print(json.dumps(rows[-1]), flush=True)
    mat = RodMaterial(radius=s.radius, density=s.density, young=s.young, poisson=sc["rod.poisson"])
    dt = sc["numerics.dt"]
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n_edges, material=mat, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    env = Environment(gravity=0.0)
    tol = NewtonSettings(force_tol=1e-9 * EI / L ** 2)
    f = np.zeros((rod.n_nodes, 3))
    f[-1, 2] = -F
    solve_static(rod, constraints=c, env=env, loads=Loads(force=f), settings=tol)
    ts, zs, tt = [], [], 0.0
    while tt < t_end:
        rep = step(rod, dt, constraints=c, env=env, settings=tol)
        if rep.status != "converged":
            raise RuntimeError(rep.message)
        tt += dt
        ts.append(tt)
        zs.append(rod.x[-1, 2])
    zeta, w, npk = _decay_rate(ts, zs, omega)
    rows.append({"model": "DER (implicit Euler)", "dt_s": dt, "zeta": zeta, "omega_rad_s": w, "extrema": npk,
                 "zeta_model": 0.5 * math.log(1.0 + (w * dt) ** 2) / (w * dt),
                 "model_rule": "implicit Euler: ln(1 + (omega dt)^2) / (2 omega dt)"})
    print(json.dumps(rows[-1]), flush=True)
    write_json(RUNS / f"decay-dl{a.dl * 1e3:.3g}mm.json",
               {"dl_m": dl, "length_m": L, "omega_rad_s": omega, "n_edges": n_edges, "tip_force_N": F,
                "mujoco_version": mujoco.__version__, "commit": git_head(), "rows": rows})
    return 0


def _rows():
    """Every row folder's table row (its variant, solver and cable joint damping N with it) and its scene and run,
    keyed (point, dl, backend, variant)."""
    import re
    from coilbench.compare import load_run
    from coilbench.scene import load_scene
    from coilbench.studies.crosscheck_table import _row
    rows, runs = [], {}
    for point, preset in POINTS.items():
        base = load_scene(preset, {}).params
        for d in sorted(RUNS.glob(f"{point}-dl*mm*"), key=lambda q: [float(x) if x[:1].isdigit() else x
                                                                     for x in re.split(r"(\d+\.?\d*)", q.name)]):
            variant = re.fullmatch(rf"{point}-dl[0-9.]+mm(?:-(.+))?", d.name).group(1) or ""
            for b in BACKENDS:
                f = d / b / "summary.json"
                if not f.exists():
                    continue
                summ = json.loads(f.read_text())
                p = summ["params"]
                sc = load_scene(preset, {k: v for k, v in p.items() if k in base and base[k] != v})
                run = load_run(b, d / b, summ)
                row = _row(point, sc, p["mujoco.dl"] if b != "der" else p["numerics.dl"], run)
                cost = json.loads((d / b / "cost.json").read_text()) if (d / b / "cost.json").exists() else {}
                m = summ["metrics"]
                n_damp = None
                if b == "mujoco-cable" and m.get("heel_damping_ratio") and m.get("timestep_s"):
                    # heel_damping_ratio = N dt sqrt(g / L_gb) / 2
                    n_damp = 2.0 * m["heel_damping_ratio"] / (m["timestep_s"] * math.sqrt(
                        p["run.gravity"] / sc.derived()["Lgb_m"]))
                row.update(cpu_s=cost.get("cpu_s"), commit=cost.get("commit"), message=summ.get("message"),
                           sim_s=summ.get("sim_time_s"), variant=variant or "-",
                           solver=(m.get("solver") or p.get("mujoco.solver")) if b != "der" else "-", damping_n=n_damp,
                           version=("DER (coilbench " + summ["versions"].get("coilbench", "?") + ")") if b == "der"
                           else "MuJoCo " + summ["versions"].get("mujoco", "?"))
                rows.append(row)
                runs[(point, row["dl_m"], b, variant)] = (sc, run)
    return rows, runs


COLUMNS = (("point", "point"), ("variant", "variant"), ("backend", "backend"), ("version", "version"),
           ("solver", "solver"), ("N", "damping_n"), ("dl [mm]", None),
           ("T [s]", "duration_s"), ("reached [s]", "sim_s"), ("status", "status"), ("pattern", "pattern"),
           ("A", "amplitude_bar"), ("lambda", "wavelength_bar"), ("R_C", "coil_radius_bar"), ("R_loop", "loop_radius_bar"),
           ("contact", "contact_bar"), ("heel twist [rad]", "heel_twist_rad"), ("wall [s]", "wall_s"),
           ("CPU [s]", "cpu_s"), ("commit", "commit"))


def cmd_report(a) -> int:
    from coilbench.benchmarking import fmt, markdown_table
    from coilbench.compare import compare
    from coilbench.paths import write_text
    rows, runs = _rows()
    text = ["# MuJoCo at full length: MuJoCo 4 (flexcomp) and the MuJoCo 3.17 cable plugin against the DER", "",
            "Made by `tools/mujoco_full_length.py` (run / cost / report); every row is one `coilbench run` in a child",
            "process, the cable's in the cable environment. Lengths over L_gb (3.30 cm). A, lambda: meander",
            "amplitude and wavelength; R_C: coil radius; contact: distance of the contact point from below the",
            "nozzle; heel twist: total twist of the suspended rod at the end. Wall time depends on the machine's",
            "load (two cores shared by several jobs), CPU time much less. `reached` < T: the run stopped early",
            "(its status and message say why). Each row names the version it ran on and the commit.", ""]
    text.append(markdown_table([h for h, _ in COLUMNS],
                               [[r["dl_m"] * 1e3 if k is None else r.get(k) for _, k in COLUMNS] for r in rows]))
    comp_rows = []
    for (point, dl, b, variant), (sc, run) in sorted(runs.items()):
        # the DER row of the same point, dl and duration
        ref = next((v for (p2, dl2, b2, _), v in runs.items() if b2 == "der" and (p2, dl2) == (point, dl)
                    and v[0]["run.duration"] == sc["run.duration"]), None)
        if b == "der" or ref is None:
            continue
        comps, _ = compare(sc, [ref[1], run])
        for c in comps:
            result = "info" if c.passed is None else ("PASS" if c.passed else "FAIL")
            comp_rows.append([point, dl * 1e3, b, variant or "-", c.name, "; ".join(f"{k}: {fmt(v)}" for k, v in c.values.items()),
                              c.rel_diff, result])
    if comp_rows:
        text += ["", "## Each MuJoCo row against the DER at the same dl (coilbench.compare)", "",
                 markdown_table(["point", "dl [mm]", "backend", "variant", "quantity", "values", "rel. diff", "result"],
                                comp_rows)]
    drows = []
    for f in sorted((RUNS / "damping").glob("*/mujoco-cable/summary.json")):
        summ = json.loads(f.read_text())
        cost = json.loads((f.parent / "cost.json").read_text()) if (f.parent / "cost.json").exists() else {}
        p = summ["params"]
        drows.append([f.parent.parent.name, cost.get("steps"), p["mujoco.dl"] * 1e3, p["run.duration"],
                      summ["sim_time_s"], summ["status"], summ["message"], summ["metrics"].get("heel_damping_ratio"),
                      "MuJoCo " + summ["versions"].get("mujoco", "?"), cost.get("commit")])
    if drows:
        text += ["", "## Cable belt runs at other joint dampings (N = CABLE_DAMPING_STEPS; the table above is N = 10)",
                 "", markdown_table(["run", "N", "dl [mm]", "T [s]", "reached [s]", "status", "message",
                                     "heel damping ratio", "version", "commit"], drows)]
    for f in sorted(RUNS.glob("decay-dl*mm.json")):
        c = json.loads(f.read_text())
        text += ["", f"## Free oscillation of a cantilever: damping ratio of its first mode, dl {c['dl_m'] * 1e3:.3g} mm "
                 f"(MuJoCo {c['mujoco_version']}, commit {c['commit']})", "",
                 f"Length {c['length_m']:.4g} m ({c['n_edges']} edges), first frequency nominally sqrt(g / L_gb) = "
                 f"{c['omega_rad_s']:.4g} rad/s, zero gravity, released from a 1 % tip deflection; zeta from the "
                 "decay of the tip's extrema after the first period, omega from their spacing.", "",
                 markdown_table(["model", "dt [s]", "omega [rad/s]", "zeta measured", "zeta model", "model"],
                                [[r["model"], r["dt_s"], r.get("omega_rad_s"), r["zeta"], r["zeta_model"],
                                  r["model_rule"]] for r in c["rows"]])]
    for f in sorted(RUNS.glob("cost-*.json")):
        c = json.loads(f.read_text())
        mk = c["marks"]
        # the removal's target compares a 40 s run with a longer one: the 40 s mark when there is one
        ref = next((m for m in mk if m["t_s"] == 40.0), mk[0] if mk else None)
        sets = ", ".join(f"{k}={v}" for k, v in (c.get("sets") or {}).items()) or "preset defaults"
        if "sets" not in c:
            sets += " of its commit (mujoco.solver Newton)"
        text += ["", f"## Cable cost per simulated second, {POINTS[c.get('point', 'meander')]}, dl "
                 f"{c['dl_m'] * 1e3:g} mm, {sets}, N = {c.get('damping_steps', 10.0):g}, deposited rod removed "
                 f"(MuJoCo {c['mujoco_version']}, commit {c['commit']}; one run, CPU and wall time so far at each "
                 "mark)", "",
                 f"Run: {c['status']}, {c['message']}; model at most {c['model_nodes_max']} of {c['n_nodes']} "
                 f"vertices, {c['rebuilds']} rebuilds ({fmt(c['rebuild_cost_s'])} s wall). "
                 + (f"CPU per simulated second at {mk[-1]['t_s']:g} s over at {ref['t_s']:g} s: "
                    f"{fmt(mk[-1]['cpu_per_sim_s'] / ref['cpu_per_sim_s'])}x." if mk and ref is not mk[-1] else "")]
        if mk:
            text += ["", markdown_table(["t [s]", "CPU [s]", "CPU / sim s", "CPU / sim s since the previous mark",
                                         "wall [s]", "wall / sim s"],
                                        [[m["t_s"], m["cpu_s"], m["cpu_per_sim_s"],
                                          (m["cpu_s"] - p["cpu_s"]) / (m["t_s"] - p["t_s"]) if p else None,
                                          m["wall_s"], m["wall_per_sim_s"]]
                                         for p, m in zip([None] + mk[:-1], mk)])]
        if c.get("intervals"):
            text += ["", "Per interval of simulated time (means over its steps; lying, suspended: at its end; "
                     "removed: vertices out of the model so far, slipping: those of the interval still sliding over "
                     "the belt when removed):", "",
                     markdown_table(["t [s]", "CPU / sim s", "model vertices", "lying", "suspended", "contacts",
                                     "constraint rows", "solver iterations", "rebuilds", "removed", "slipping"],
                                    [[r["t_s"], r["cpu_per_sim_s"], r["model_nodes"], r["lying"], r["suspended"],
                                      r["ncon"], r["nefc"], r["solver_iter"], r["rebuilds"], r["removed"],
                                      r["removed_slipping"]] for r in c["intervals"]])]
    tw = RUNS / "twist.json"
    if tw.exists():
        c = json.loads(tw.read_text())
        text += ["", f"## belt-static-curved: heel twist against the coiling (`twist`, commit {c['commit']})", "",
                 "Coiling rate dphi/dt: the contact point's angle about its mean position after 10 s, slopes over 4 s "
                 "windows; inversions: where it changes sign; twist per coiled angle: median of d(twist)/dphi over "
                 "the windows (the DER's series holds the heel's twist rate times L_gb, so its value is that over "
                 "the heel's length in L_gb); same sign: the fraction of windows where the twist rate has the sign "
                 "of -dphi/dt.", "",
                 markdown_table(["row", "backend", "first sense", "inversions [s]", "twist per coiled angle",
                                 "unit", "same sign", "extreme twist", "at [s]", "heel twist at the end [rad]"],
                                [[r["row"], r["backend"], r["first_sense"],
                                  ", ".join(f"{x:g}" for x in r["inversions_s"]) or "-", r["twist_per_coil_angle"],
                                  r["twist_unit"], r["same_sign_fraction"], r["twist_extreme"], r["t_extreme_s"],
                                  r["heel_twist_final"]] for r in c["rows"]])]
    out = Path(a.out)
    notes = out.read_text().split(NOTES_MARK, 1)[1] if out.exists() and NOTES_MARK in out.read_text() else "\n"
    write_text(out, "\n".join(text) + "\n\n" + NOTES_MARK + notes)
    print(f"wrote {a.out}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--point", required=True)
    r.add_argument("--backend", required=True)
    r.add_argument("--dl", type=float, required=True)
    r.add_argument("--duration", type=float, default=None)
    r.add_argument("--set", action="append", help="KEY=VALUE scene override (a variant row: with --variant)")
    r.add_argument("--variant", default="", help="the row's folder suffix, for a row run with --set")
    c = sub.add_parser("cost")
    c.add_argument("--point", default="meander")
    c.add_argument("--dl", type=float, default=0.01)
    c.add_argument("--marks", type=float, nargs="+", default=[40.0, 60.0, 120.0])
    c.add_argument("--every", type=float, default=5.0)
    c.add_argument("--set", action="append")
    c.add_argument("--steps", type=float, default=None)
    c.add_argument("--variant", default="")
    c.add_argument("--snapshot", type=float, default=None)
    c.add_argument("--cpu-limit", type=float, default=None,
                   help="CPU seconds after which the run stops; the run so far is then a row of the time reached")
    g = sub.add_parser("damping")
    g.add_argument("--point", default="meander")
    g.add_argument("--dl", type=float, default=0.01)
    g.add_argument("--duration", type=float, default=60.0)
    g.add_argument("--steps", type=float, nargs="+", default=[10.0, 3.0, 1.0])
    e = sub.add_parser("decay")
    e.add_argument("--dl", type=float, default=0.01)
    e.add_argument("--periods", type=float, default=8.0)
    e.add_argument("--steps", type=float, nargs="+", default=[10.0, 3.0, 1.0, 0.5])
    sub.add_parser("twist")
    p = sub.add_parser("report")
    p.add_argument("--out", default=str(DEFAULT_OUT))
    a = ap.parse_args(argv)
    from coilbench.schema import ConfigError
    try:
        return {"run": cmd_run, "cost": cmd_cost, "damping": cmd_damping, "decay": cmd_decay,
                "twist": cmd_twist, "report": cmd_report}[a.cmd](a)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
