#!/usr/bin/env python3
"""What sets the floor of MuJoCo's heel under refinement: one part of the belt scene at a time.

    nice python tools/mujoco_heel_convergence.py [--parts rod,floor,belt,landing] [--dl 10e-3,5e-3,2.5e-3,1.25e-3]
                                                 [--belt-dl 10e-3,5e-3,2.5e-3] [--belt-duration 10]
                                                 [--out runs/mujoco-heel]

Parts (each a ladder of edge lengths dl, coarse to fine; MuJoCo 4 at the generator's settings,
coilbench.mujoco.settings.derive_settings, unless a variant changes one of them):

- ``rod`` (the rod model, no contact): the hanging cantilever of the 'cantilever' scene at L = 0.1 m (3 L_gb),
  clamped horizontally, MuJoCo and the DER (each backend's own run) against the large-deflection BVP
  solvers.closed_forms.hanging_cantilever_tip; error |tip - tip_ref| / L of the tip relative to the first vertex.
- ``floor`` (rod and contact, static): the belt scene's heel at rest, coilbench.mujoco.heel (a rod clamped
  vertically at H = 0.2 m resting on the belt plane, frictionless), against solvers.closed_forms.heel_on_floor.
  Variants, one change each: the belt geom's solref/solimp left at MuJoCo's defaults (which MuJoCo averages with
  the rod's; the generator gives the belt the rod contact's), the contact's time constant fixed (not 2 timestep),
  MuJoCo's default solimp (both geoms), a contact margin of r0 / 4, 100 times stiffer edge constraints, the time step fixed at 0.5 ms, the RK4 and Euler
  integrators at 0.5 ms, and Coulomb friction (condim 6, mu = belt.mu: the static state then depends on the path).
- ``belt`` (the whole belt scene at eps = 0, belt.speed = deploy.speed, as tools/belt_matched_accuracy.py): MuJoCo
  and the DER, run.duration --belt-duration; variants that leave the static heel unchanged (H = 0.4933 m: the
  MuJoCo start pose's tip 3.3 mm above the belt at every dl instead of 3.2 + (0 .. dl) mm; the time step and
  contact time constant fixed; the belt geom's solref/solimp at MuJoCo's defaults; the contact time constant fixed
  at 12.9 ms or 30 ms instead of 2 timestep).
- ``landing`` (the belt scene at eps = 0 as ``belt``, what its start-up sets): rho_1 averaged over T_MEAN (every
  10 ms) for the DER (both belt.friction laws) and MuJoCo: at the generator's settings, with the contact time
  constant held at 12.9 ms through the landing, with other belt friction coefficients, and started from the DER's
  rod at T_FROM (coilbench.mujoco.heel.place_belt_rod); --landing-dl, --landing-variants.

Observable: rho_1, the horizontal distance from the nozzle axis at which the suspended centreline, walked down from
the nozzle, crosses z = L_gb (coilbench.compare.crossing_distance); rho_half and rho_2 at L_gb / 2 and 2 L_gb.
Observed order from three consecutive levels: log2(|q(2h) - q(h)| / |q(h) - q(h/2)|) (self-convergence, no
reference needed), and against the reference where there is one: log2(|e(2h)| / |e(h)|).

Writes OUT/heel.json and OUT/heel.md (the tables; parts already in OUT/heel.json and not run again are kept);
CPU time per run beside each row. The belt part runs at run.perturbation = --belt-perturbation (0: planar).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import time

import numpy as np

from coilbench.benchmarking import fmt, markdown_table, runs_dir

H_FLOOR = 0.2            # [m] nozzle height of the static heel (its shape near the plane is that of H = 0.5 m to 0.1 %)
LYING = 0.15             # [m] rod beyond the nozzle height's worth in the static heel
T_RELAX, DAMPING = 4.0, 10.0    # [s], [1/s] dynamic relaxation of the static heel (speeds left < 1e-9 m/s)
L_CANTILEVER = 0.1       # [m]
FIXED_DT = 5e-4          # [s] the fixed time step of the variants


def orders(values):
    """Observed orders log2(|q0 - q1| / |q1 - q2|) of consecutive triples of a ladder halving dl (None where a
    difference is 0 or a value missing)."""
    out = [None, None]
    for a, b, c in zip(values, values[1:], values[2:]):
        if None in (a, b, c) or b == c or a == b:
            out.append(None)
        else:
            out.append(math.log2(abs(a - b) / abs(b - c)))
    return out


def ref_orders(errors):
    """log2(|e(2h)| / |e(h)|) of consecutive levels (None for the first or a zero error)."""
    return [None] + [None if None in (a, b) or b == 0 else math.log2(abs(a) / abs(b))
                     for a, b in zip(errors, errors[1:])]


# ------------------------------------------------------------------------------------------------- rod
def part_rod(dls) -> dict:
    from coilbench.runner import run_scene
    from coilbench.scene import load_scene
    from solvers.closed_forms import hanging_cantilever_tip
    import tempfile
    sc0 = load_scene("cantilever", {"rod.length": L_CANTILEVER})
    ref = hanging_cantilever_tip(length=L_CANTILEVER, radius=sc0["rod.radius"], young=sc0["rod.young"],
                                 density=sc0["rod.density"])
    rows = []
    for backend in ("mujoco", "der"):
        errs = []
        for dl in dls:
            sc = load_scene("cantilever", {"rod.length": L_CANTILEVER, "numerics.dl": dl, "run.duration": 20.0})
            with tempfile.TemporaryDirectory() as tmp:
                c0 = time.process_time()
                r = run_scene(sc, backend, tmp, quiet=True)
                cpu = time.process_time() - c0
            x = np.asarray(r.positions)
            tip = x[-1] - x[0]
            e = float(np.linalg.norm(np.array([tip[0], tip[2]]) - ref) / L_CANTILEVER)
            errs.append(e)
            rows.append({"backend": backend, "dl_m": dl, "status": r.status, "tip_x_m": float(tip[0]),
                         "tip_z_m": float(tip[2]), "error_over_L": e, "cpu_s": cpu})
            print(f"[rod] {backend} dl={dl:g}: error/L {e:.3e}", flush=True)
        for row, p in zip([r for r in rows if r["backend"] == backend], ref_orders(errs)):
            row["order_vs_ref"] = p
    return {"reference_tip_m": ref.tolist(), "length_m": L_CANTILEVER, "rows": rows}


# ------------------------------------------------------------------------------------------------- floor
FLOOR_VARIANTS = {          # name: (what changes, scene overrides, relax_floor_heel keywords)
    "rule": ("the generator's settings", {}, {}),
    "averaged": ("the belt geom's solref/solimp at MuJoCo's defaults (averaged with the rod's)", {},
                 {"belt_defaults": True}),
    "timeconst": ("contact time constant fixed at 5.8 ms", {"mujoco.contact_timeconst": 5.8e-3}, {}),
    "solimp": ("MuJoCo's default solimp 0.9 0.95 0.001 (both geoms)", {}, {"solimp": "0.9 0.95 0.001"}),
    "margin": ("contact margin r0 / 4", {}, {"margin": "QUARTER_R0"}),
    "edges": ("edge constraints 100x stiffer (max_stretch 1e-5)", {"mujoco.max_stretch": 1e-5}, {}),
    "dt": ("time step fixed at 0.5 ms", {"mujoco.timestep": FIXED_DT}, {}),
    "rk4": ("RK4, time step 0.5 ms", {"mujoco.timestep": FIXED_DT}, {"integrator": "RK4"}),
    "euler": ("Euler, time step 0.5 ms", {"mujoco.timestep": FIXED_DT}, {"integrator": "Euler"}),
    "friction": ("Coulomb friction, condim 6, mu = belt.mu", {}, {"condim": 6}),
}


def floor_settings(dl, over=None):
    from coilbench.mujoco.settings import derive_settings
    from coilbench.scene import load_scene
    base = load_scene("belt-meander")
    return derive_settings(load_scene("belt-meander", {"deploy.height": H_FLOOR, "numerics.dl": dl,
                                                        "belt.speed": base["deploy.speed"], **(over or {})}))


def part_floor(dls, variants) -> dict:
    from coilbench.mujoco.heel import floor_reference, relax_floor_heel
    s0 = floor_settings(dls[0])
    ref = floor_reference(s0)
    rows = []
    for name in variants:
        _, over, kw = FLOOR_VARIANTS[name]
        kw = dict(kw)
        if kw.get("margin") == "QUARTER_R0":
            kw["margin"] = 0.25 * s0.radius
        vals, errs, vrows = [], [], []
        for dl in dls:
            if vrows and not vrows[-1]["finite"] and "integrator" in kw:
                break       # an explicit integrator that diverged at a coarser dl: its limit only falls with dl
            s = floor_settings(dl, over)
            r = relax_floor_heel(s, lying=LYING, t_relax=T_RELAX, damping=DAMPING, **kw)
            row = {"variant": name, "dl_m": dl, "timestep_s": s.timestep, "contact_timeconst_s": s.contact_timeconst,
                   "finite": r["finite"], "cpu_s": r["cpu_s"], "n_nodes": r["n_nodes"]}
            if r["finite"]:
                z_ref = floor_reference(s, z_rest=s.radius - r["penetration_m"])
                row.update({k: r[k] for k in ("rho_half", "rho_1", "rho_2", "penetration_m", "speed_max_m_s",
                                              "max_strain")})
                row["error_rho_1"] = r["rho_1"] / ref["rho_1"] - 1.0
                row["error_rho_1_at_own_rest_height"] = r["rho_1"] / z_ref["rho_1"] - 1.0
            vals.append(row.get("rho_1"))
            errs.append(row.get("error_rho_1"))
            vrows.append(row)
            print(f"[floor] {name} dl={dl:g}: rho_1 {fmt(row.get('rho_1'), 6)} error {fmt(row.get('error_rho_1'))}"
                  f" cpu {r['cpu_s']:.2f} s", flush=True)
        for row, p, q in zip(vrows, orders(vals), ref_orders(errs)):
            row["order_self"], row["order_vs_ref"] = p, q
        rows += vrows
    return {"reference": ref, "height_m": H_FLOOR, "lying_m": LYING, "t_relax_s": T_RELAX, "damping_per_s": DAMPING,
            "rows": rows}


# ------------------------------------------------------------------------------------------------- belt
AVERAGED = "belt_defaults"    # not a scene key: the belt geom's solref/solimp left at MuJoCo's defaults for that run


@contextlib.contextmanager
def averaged_belt_contact(on: bool):
    """While active (on), the belt generator leaves the belt geom's solref and solimp at MuJoCo's defaults, which
    MuJoCo averages with the rod contact's (coilbench.mujoco.heel.floor_heel_xml's belt_defaults, for the whole
    belt scene): the contact the generator made before it gave the belt the rod's parameters."""
    from coilbench.mujoco import build
    orig = build._belt_template

    def averaged(s):
        root, wb, belt, fric = orig(s)
        belt.attrib.pop("solref")
        belt.attrib.pop("solimp")
        return root, wb, belt, fric
    if on:
        build._belt_template = averaged
    try:
        yield
    finally:
        build._belt_template = orig


BELT_VARIANTS = {           # name: (what changes, backend, scene overrides)
    "mujoco": ("MuJoCo, the generator's settings", "mujoco", {}),
    "mujoco-h": ("MuJoCo, H = 0.4933 m: the start pose's tip 3.3 mm above the belt at every dl", "mujoco",
                 {"deploy.height": 0.4933}),
    "mujoco-h-dt": ("MuJoCo, H = 0.4933 m, time step 0.5 ms, contact time constant 1 ms", "mujoco",
                    {"deploy.height": 0.4933, "mujoco.timestep": FIXED_DT, "mujoco.contact_timeconst": 1e-3}),
    "mujoco-averaged": ("MuJoCo, the belt geom's solref/solimp at MuJoCo's defaults (averaged)", "mujoco",
                        {AVERAGED: True}),
    "mujoco-tc13": ("MuJoCo, contact time constant fixed at 12.9 ms", "mujoco", {"mujoco.contact_timeconst": 0.0129}),
    "mujoco-tc30": ("MuJoCo, contact time constant fixed at 30 ms", "mujoco", {"mujoco.contact_timeconst": 0.03}),
    "mujoco-h-averaged": ("MuJoCo, H = 0.4933 m, the belt geom's solref/solimp at MuJoCo's defaults", "mujoco",
                          {"deploy.height": 0.4933, AVERAGED: True}),
    "der": ("DER, the preset's settings", "der", {}),
    "der-h": ("DER, H = 0.4933 m", "der", {"deploy.height": 0.4933}),
}


def part_belt(dls, variants, duration, perturbation) -> dict:
    import tempfile
    from coilbench.compare import heel_observables
    from coilbench.runner import run_scene
    from coilbench.scene import load_scene
    rows = []
    for name in variants:
        _, backend, over = BELT_VARIANTS[name]
        over = dict(over)
        averaged = bool(over.pop(AVERAGED, False))
        vals, vrows = [], []
        for dl in dls:
            base = load_scene("belt-meander")
            sc = load_scene("belt-meander", {"run.duration": duration, "belt.speed": base["deploy.speed"],
                                             "numerics.dl": dl, "run.perturbation": perturbation, **over})
            with tempfile.TemporaryDirectory() as tmp, averaged_belt_contact(averaged):
                c0 = time.process_time()
                r = run_scene(sc, backend, tmp, quiet=True)
                cpu = time.process_time() - c0
            row = {"variant": name, "dl_m": dl, "status": r.status, "cpu_s": cpu,
                   "timestep_s": r.metrics.get("timestep_s", sc["numerics.dt"])}
            if r.positions is not None:
                row.update(heel_observables(np.asarray(r.positions), height=sc["deploy.height"],
                                            radius=sc["rod.radius"], lgb=sc.derived()["Lgb_m"]))
            vals.append(row.get("rho_1"))
            vrows.append(row)
            print(f"[belt] {name} dl={dl:g}: rho_1 {fmt(row.get('rho_1'), 6)} cpu {cpu:.1f} s", flush=True)
        for row, p in zip(vrows, orders(vals)):
            row["order_self"] = p
        rows += vrows
    return {"duration_s": duration, "perturbation_m": perturbation, "rows": rows}


# ------------------------------------------------------------------------------------------------- landing
T_MEAN = (7.0, 12.0)     # [s] window of the time-averaged heel (the clamp's sawtooth, period dl / v, averages out)
T_FROM = 5.0             # [s] the DER's time whose rod a 'from-der' run starts from
LAND = (0.0129, 3.0, 4.0)   # contact time constant [s] held to LAND[1] [s], ramped linearly to 2 timestep by LAND[2]

LANDING_VARIANTS = {        # name: (what changes, backend, scene overrides, how the run starts)
    "der": ("DER, the preset's settings", "der", {}, None),
    "der-coulomb": ("DER, belt.friction = 'coulomb' (mu = belt.mu)", "der", {"belt.friction": "coulomb"}, None),
    "mujoco": ("MuJoCo, the generator's settings", "mujoco", {}, None),
    "mujoco-land13": (f"MuJoCo, contact time constant {1e3 * LAND[0]:g} ms to {LAND[1]:g} s, then ramped to 2 dt by "
                      f"{LAND[2]:g} s", "mujoco", {}, "land"),
    "mujoco-from-der": (f"MuJoCo from the DER's rod at {T_FROM:g} s (same dl), the generator's settings", "mujoco", {},
                        "from-der"),
    "mujoco-mu0.25": ("MuJoCo, belt friction 0.25", "mujoco", {"mujoco.friction": 0.25}, None),
    "mujoco-mu1": ("MuJoCo, belt friction 1.0", "mujoco", {"mujoco.friction": 1.0}, None),
}


def _belt_scene(dl, duration, over=None):
    from coilbench.scene import load_scene
    base = load_scene("belt-meander")
    return load_scene("belt-meander", {"run.duration": duration, "belt.speed": base["deploy.speed"],
                                       "numerics.dl": dl, "run.perturbation": 0.0, **(over or {})})


def _der_heel_series(sc, t_end, t_from=0.0):
    """The DER belt run of scene ``sc`` to t_end: (times, rho_1 [m] at every step from t_from on, final rod)."""
    from coilbench.backends.der import belt_params
    from coilbench.compare import heel_observables
    from solvers.der.belt import BeltSimulation
    mat, bp = belt_params(sc)
    sim = BeltSimulation(mat, bp)
    lgb = sc.derived()["Lgb_m"]
    ts, vals = [], []

    def on_step(q):
        if q.t >= t_from - 1e-9:
            ts.append(q.t)
            vals.append(heel_observables(q.rod.x, height=sc["deploy.height"], radius=sc["rod.radius"],
                                         lgb=lgb)["rho_1"])
    sim.run(t_end, on_step=on_step)
    return ts, vals, sim.rod.x.copy()


def _contact_timeconst_hook(sim, s):
    """Per step: the belt contact's time constant (rod and belt geom) from LAND, the settings' after LAND[2]."""
    import mujoco
    tc0, t0, t1 = LAND
    t = sim.t
    tc = tc0 if t < t0 else (s.contact_timeconst if t >= t1 else tc0 + (s.contact_timeconst - tc0) * (t - t0) / (t1 - t0))
    g = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_GEOM, "belt")
    sim.m.geom_solref[g, 0] = tc
    sim.m.flex_solref[:, 0] = tc


def landing_run(name, dl) -> dict:
    """Time-averaged rho_1 over T_MEAN of one variant at edge length dl (rho_1 sampled every 10 ms)."""
    from coilbench.mujoco.belt import BeltSim
    from coilbench.mujoco.heel import belt_heel_series, flow_lag, place_belt_rod
    from coilbench.mujoco.settings import derive_settings
    _, backend, over, start = LANDING_VARIANTS[name]
    t1, t2 = T_MEAN
    c0 = time.process_time()
    row = {"variant": name, "dl_m": dl}
    if backend == "der":
        sc = _belt_scene(dl, t2, over)
        ts, vals, _ = _der_heel_series(sc, t2, t1)
        row["timestep_s"] = sc["numerics.dt"]
    else:
        sc = _belt_scene(dl, t2 + 1.0, over)
        s = derive_settings(sc)
        sim = BeltSim.build(s)
        lag = 0.0
        if start == "from-der":
            lag = flow_lag(sim)
            _, _, x_der = _der_heel_series(_belt_scene(dl, T_FROM), T_FROM, T_FROM)
            while sim.t < T_FROM + lag - 1e-9:
                sim.step()
            row["strain_after_placing"] = place_belt_rod(sim, x_der)
        hook = (lambda q: _contact_timeconst_hook(q, s)) if start == "land" else None
        ts, vals = belt_heel_series(sim, t2, t1, lag=lag, before_step=hook)
        row["timestep_s"] = s.timestep
        row["status"] = sim.failure or "ok"
    v = np.array([x for x in vals if x is not None])
    row.update({"rho_1_mean": float(v.mean()) if v.size else None, "rho_1_std": float(v.std()) if v.size else None,
                "rho_1_end": vals[-1] if vals else None, "samples": int(v.size), "cpu_s": time.process_time() - c0})
    print(f"[landing] {name} dl={dl:g}: mean rho_1 {fmt(mm(row['rho_1_mean']), 6)} mm, std "
          f"{fmt(mm(row['rho_1_std']), 3)} mm, cpu {row['cpu_s']:.1f} s", flush=True)
    return row


def part_landing(dls, variants) -> dict:
    rows = []
    for name in variants:
        vrows = [landing_run(name, dl) for dl in dls]
        for row, p in zip(vrows, orders([r["rho_1_mean"] for r in vrows])):
            row["order_self"] = p
        rows += vrows
    ref = {r["dl_m"]: r["rho_1_mean"] for r in rows if r["variant"] == "der"}
    for r in rows:
        if ref.get(r["dl_m"]) and r["rho_1_mean"] is not None:
            r["vs_der_same_dl"] = r["rho_1_mean"] / ref[r["dl_m"]] - 1.0
    return {"window_s": list(T_MEAN), "from_der_s": T_FROM, "land": list(LAND), "rows": rows}


# ------------------------------------------------------------------------------------------------- report
def mm(v):
    return None if v is None else 1e3 * v


def report(res: dict) -> str:
    import mujoco
    lines = [f"# MuJoCo {mujoco.__version__}: heel convergence, one part at a time", ""]
    if "rod" in res:
        r = res["rod"]
        lines += [f"## rod: hanging cantilever, L = {r['length_m']:g} m, BVP tip (x, z) = "
                  f"({r['reference_tip_m'][0]:.6f}, {r['reference_tip_m'][1]:.6f}) m", ""]
        lines.append(markdown_table(["backend", "dl [mm]", "status", "tip error / L", "order vs BVP", "cpu [s]"], [
            [x["backend"], mm(x["dl_m"]), x["status"], x["error_over_L"], x["order_vs_ref"], x["cpu_s"]]
            for x in r["rows"]]))
        lines.append("")
    if "floor" in res:
        f = res["floor"]
        ref = f["reference"]
        lines += [f"## floor: static heel, H = {f['height_m']:g} m, frictionless unless stated; BVP rho_half / rho_1 / "
                  f"rho_2 = {mm(ref['rho_half']):.4f} / {mm(ref['rho_1']):.4f} / {mm(ref['rho_2']):.4f} mm, touchdown "
                  f"x = {mm(ref['touchdown_x_m']):.3f} mm", ""]
        lines.append(markdown_table(
            ["variant", "dl [mm]", "dt [ms]", "rho_1 [mm]", "error vs BVP", "error vs BVP at own rest height",
             "penetration [mm]", "order (self)", "order vs BVP", "cpu [s]"],
            [[FLOOR_VARIANTS[x["variant"]][0], mm(x["dl_m"]), mm(x["timestep_s"]),
              fmt(mm(x.get("rho_1")), 6) if x["finite"] else "diverged",
              x.get("error_rho_1"), x.get("error_rho_1_at_own_rest_height"), mm(x.get("penetration_m")),
              x.get("order_self"), x.get("order_vs_ref"), x["cpu_s"]] for x in f["rows"]], nd=4))
        lines.append("")
    if "belt" in res:
        b = res["belt"]
        lines += [f"## belt: belt-meander at eps = 0, {b['duration_s']:g} s, run.perturbation = {b['perturbation_m']:g} m",
                  ""]
        lines.append(markdown_table(
            ["variant", "dl [mm]", "dt [ms]", "status", "rho_half [mm]", "rho_1 [mm]", "rho_2 [mm]", "contact [mm]",
             "order (self)", "cpu [s]"],
            [[BELT_VARIANTS[x["variant"]][0], mm(x["dl_m"]), mm(x["timestep_s"]), x["status"], mm(x.get("rho_half")),
              fmt(mm(x.get("rho_1")), 6),
              mm(x.get("rho_2")), mm(x.get("contact_distance")), x.get("order_self"), x["cpu_s"]]
             for x in b["rows"]], nd=4))
        lines.append("")
    if "landing" in res:
        b = res["landing"]
        lines += [f"## landing: belt-meander at eps = 0, planar, rho_1 averaged over t = {b['window_s'][0]:g}-"
                  f"{b['window_s'][1]:g} s (every 10 ms; the DER every step)", ""]
        lines.append(markdown_table(
            ["variant", "dl [mm]", "dt [ms]", "mean rho_1 [mm]", "std [mm]", "rho_1 at the end [mm]",
             "vs DER (same dl)", "order (self)", "cpu [s]"],
            [[LANDING_VARIANTS[x["variant"]][0], mm(x["dl_m"]), mm(x["timestep_s"]), fmt(mm(x.get("rho_1_mean")), 6),
              mm(x.get("rho_1_std")), mm(x.get("rho_1_end")), x.get("vs_der_same_dl"), x.get("order_self"), x["cpu_s"]]
             for x in b["rows"]], nd=4))
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    from coilbench.paths import write_json, write_text
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parts", default="rod,floor,belt")
    ap.add_argument("--dl", default="10e-3,5e-3,2.5e-3,1.25e-3", help="edge lengths of rod and floor [m], halving")
    ap.add_argument("--floor-variants", default=",".join(FLOOR_VARIANTS), help="comma separated names")
    ap.add_argument("--belt-dl", default="10e-3,5e-3,2.5e-3", help="edge lengths of the belt part [m], halving")
    ap.add_argument("--belt-variants", default=",".join(BELT_VARIANTS))
    ap.add_argument("--belt-duration", type=float, default=10.0, help="run.duration of the belt part [s]")
    ap.add_argument("--belt-perturbation", type=float, default=0.0, help="run.perturbation of the belt part [m] "
                    "(0: planar, as docs/results/belt_matched_accuracy.md)")
    ap.add_argument("--landing-dl", default="10e-3,5e-3,2.5e-3", help="edge lengths of the landing part [m], halving")
    ap.add_argument("--landing-variants", default=",".join(LANDING_VARIANTS))
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    parts = [p for p in a.parts.split(",") if p]
    out = runs_dir("mujoco-heel") if a.out is None else __import__("pathlib").Path(a.out)
    for p in parts:
        if p not in ("rod", "floor", "belt", "landing", "report"):
            ap.error(f"--parts: each must be rod, floor, belt, landing or report (only rewrite OUT/heel.md), got {p!r}")
    dls = [float(x) for x in a.dl.split(",") if x]
    bdls = [float(x) for x in a.belt_dl.split(",") if x]
    fv = [x for x in a.floor_variants.split(",") if x]
    bv = [x for x in a.belt_variants.split(",") if x]
    lv = [x for x in a.landing_variants.split(",") if x]
    ldls = [float(x) for x in a.landing_dl.split(",") if x]
    for v, known, opt in ((fv, FLOOR_VARIANTS, "--floor-variants"), (bv, BELT_VARIANTS, "--belt-variants"),
                          (lv, LANDING_VARIANTS, "--landing-variants")):
        bad = [x for x in v if x not in known]
        if bad:
            ap.error(f"{opt}: unknown {bad!r}; known: {list(known)}")
    res = {}
    if "rod" in parts:
        res["rod"] = part_rod(dls)
    if "floor" in parts:
        res["floor"] = part_floor(dls, fv)
    if "belt" in parts:
        res["belt"] = part_belt(bdls, bv, a.belt_duration, a.belt_perturbation)
    if "landing" in parts:
        res["landing"] = part_landing(ldls, lv)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "heel.json").exists():      # parts run before into this folder are kept (the report holds all)
        res = {**json.loads((out / "heel.json").read_text()), **res}
    text = report(res)
    write_json(out / "heel.json", res)
    write_text(out / "heel.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
