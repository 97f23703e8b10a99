#!/usr/bin/env python3
"""DER core benchmark: cost per Newton iteration and per step against node count, and PyElastica 1.0.

Part 1 (scaling): a 1 cm cantilever (coiling-study rod) released under gravity, implicit Euler with
dt = 1e-3 s, damping 50 1/s; n_nodes = 50 .. 1000. Reports wall time per step and per Newton iteration
(median of the timed steps, after a warm-up that compiles the numba kernels) and a log-log slope.

Part 2 (PyElastica): the same rod, L = 0.1 m (slender, so that Timoshenko shear is < 0.1 % of the tip
deflection; both codes use the same clamp convention, the clamped first element straddling x = 0) with a small tip force P (delta/L = 1e-3), 50 elements. Both codes start straight with the
load applied and run damped dynamics until the tip is within 0.5 % of P L^3 / (3 EI) and stays there;
we report the wall time of each (DER: implicit Euler dt = 2 ms; PyElastica: PositionVerlet with
AnalyticalLinearDamper, the largest stable dt found by halving from 2e-5 s) and their ratio. The DER
static solve (Newton, no dynamics) is reported as well.

    nice python tools/der_bench_core.py [--quick] [--no-elastica]

Part 3 (--static-twist [--old CHECKOUT]): Newton on the static twisted rod of tests/test_der_newton.py (20 cm,
40 edges, both ends clamped, the far end moved sideways by 10 % and 5 % of the length and turned by 5 turns over
8 load steps, no gravity): the Newton updates per load step and the residual after each update of the last
load step, for this checkout and (in a subprocess) for another one, e.g. a git worktree of an older commit.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from solvers.der import (Constraints, Environment, Loads, NewtonSettings, RodMaterial, solve_static, step,
                         straight_rod)

MAT = RodMaterial(radius=1.6e-3, density=1180.0, young=1.3e6, poisson=0.5)


def scaling(node_counts, n_steps=20):
    L = 0.01
    rows = []
    for n_nodes in node_counts:
        rod = straight_rod([0, 0, 0], [1, 0, 0], L, n_nodes - 1, material=MAT, clamp_offset=True, d1=[0, 0, 1])
        c = Constraints.for_rod(rod)
        c.clamp_start(rod)
        env = Environment(gravity=9.81, damping=50.0)
        st = NewtonSettings(force_tol=1e-8 * MAT.density * MAT.area * L * 9.81)
        step(rod, 1e-3, constraints=c, env=env, settings=st)  # warm-up (numba compile on first call)
        times, iters = [], []
        for _ in range(n_steps):
            t0 = time.perf_counter()
            rep = step(rod, 1e-3, constraints=c, env=env, settings=st)
            times.append(time.perf_counter() - t0)
            iters.append(rep.iterations)
        t_step = float(np.median(times))
        it = float(np.mean(iters))
        rows.append({"n_nodes": n_nodes, "s_per_step": t_step, "newton_iter_per_step": it,
                     "s_per_newton_iter": float(np.sum(times) / np.sum(iters))})
        print(f"  n_nodes={n_nodes:5d}  {1e3 * t_step:8.3f} ms/step  {it:4.2f} it/step  "
              f"{1e3 * rows[-1]['s_per_newton_iter']:8.3f} ms/iteration", flush=True)
    n = np.array([r["n_nodes"] for r in rows], float)
    t = np.array([r["s_per_newton_iter"] for r in rows])
    slope = float(np.polyfit(np.log(n[n >= 200]), np.log(t[n >= 200]), 1)[0]) if np.sum(n >= 200) >= 2 else None
    return rows, slope


def der_tip_load(n_elem=50, tol=5e-3):
    L = 0.1
    P = 1e-3 * L * 3 * MAT.EI / L ** 3
    theory = P * L ** 3 / (3 * MAT.EI)
    rod = straight_rod([0, 0, 0], [1, 0, 0], L, n_elem, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c = Constraints.for_rod(rod)
    c.clamp_start(rod)
    f = np.zeros((rod.n_nodes, 3))
    f[-1, 2] = -P
    loads = Loads(force=f)
    st = NewtonSettings(force_tol=1e-8 * P)
    env = Environment(gravity=0.0, damping=30.0)
    step(rod.__class__(rod.x, material=MAT), 1e-3, constraints=Constraints(rod.n_dofs), env=env, settings=st)
    t0 = time.perf_counter()
    t, dt, inside, steps = 0.0, 2e-3, 0, 0
    while inside < 10 and t < 5.0:
        step(rod, dt, constraints=c, env=env, settings=st, loads=loads)
        t += dt
        steps += 1
        inside = inside + 1 if abs(-rod.x[-1, 2] / theory - 1) < tol else 0
    wall_dyn = time.perf_counter() - t0
    err_dyn = -rod.x[-1, 2] / theory - 1
    rod2 = straight_rod([0, 0, 0], [1, 0, 0], L, n_elem, material=MAT, clamp_offset=True, d1=[0, 0, 1])
    c2 = Constraints.for_rod(rod2)
    c2.clamp_start(rod2)
    t0 = time.perf_counter()
    solve_static(rod2, constraints=c2, env=Environment(gravity=0.0), loads=loads, settings=st)
    wall_static = time.perf_counter() - t0
    return {"wall_dynamic_s": wall_dyn, "sim_time_s": t, "steps": steps, "tip_rel_error_dynamic": err_dyn,
            "wall_static_s": wall_static, "tip_rel_error_static": -rod2.x[-1, 2] / theory - 1}


def elastica_tip_load(n_elem=50, tol=5e-3, dt=2e-5):
    import elastica as ea

    class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    L = 0.1
    P = 1e-3 * L * 3 * MAT.EI / L ** 3
    theory = P * L ** 3 / (3 * MAT.EI)
    sim = Sim()
    # same clamp convention as the DER run: the clamped first element straddles x = 0, tip at x = L
    dl = L / (n_elem - 0.5)
    rod = ea.CosseratRod.straight_rod(n_elem, np.array([-0.5 * dl, 0, 0]), np.array([1.0, 0, 0]),
                                      np.array([0, 0, 1.0]), n_elem * dl,
                                      MAT.radius, MAT.density, youngs_modulus=MAT.young,
                                      shear_modulus=MAT.young / (2 * (1 + MAT.poisson)))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.EndpointForces, np.zeros(3), np.array([0, 0, -P]), ramp_up_time=1e-6)
    # same physical damping rate as the DER run (30 1/s)
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=30.0, time_step=dt)
    sim.finalize()
    stepper = ea.PositionVerlet()
    t0 = time.perf_counter()
    t, inside, steps = 0.0, 0, 0
    check_every = max(1, int(2e-3 / dt))
    while inside < 10 and t < 5.0:
        for _ in range(check_every):
            t = stepper.step(sim, t, dt)
            steps += 1
        tip = -rod.position_collection[2, -1]
        if not np.isfinite(tip):
            return None
        inside = inside + 1 if abs(tip / theory - 1) < tol else 0
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "sim_time_s": t, "steps": steps, "dt": dt,
            "tip_rel_error": float(-rod.position_collection[2, -1] / theory - 1)}


def static_twist():
    """Part 3, the problem of tests/test_der_newton.py (read from this checkout, run on the imported solver):
    Newton updates per load step and residuals [N] after each update of the last load step."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "test_der_newton", Path(__file__).resolve().parent.parent / "tests" / "test_der_newton.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rod, res, rep, updates = mod.twisted_rod_residuals()
    return {"updates_per_load_step": updates, "last_step_residuals_N": [float(v) for v in res],
            "converged": rep.status == "converged", "max_twist_rad": float(np.abs(rod.curvatures()[2]).max())}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--static-twist-worker" in argv:
        print(json.dumps(static_twist()))
        return
    if "--static-twist" in argv:
        import subprocess
        rows = {"this": static_twist()}
        if "--old" in argv:
            old = Path(argv[argv.index("--old") + 1]).resolve()
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(old), os.environ.get("PYTHONPATH")]))}
            out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--static-twist-worker"],
                                 check=True, capture_output=True, text=True, cwd=str(old), env=env)  # old's solvers
            rows["old"] = json.loads(out.stdout.strip().splitlines()[-1])
        for k, r in rows.items():
            print(f"{k:>5}: Newton updates per load step {r['updates_per_load_step']} (total "
                  f"{sum(r['updates_per_load_step'])}); last load step residuals [N] "
                  + ", ".join(f"{v:.2e}" for v in r["last_step_residuals_N"]) + f"; converged {r['converged']}")
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer node counts and steps")
    ap.add_argument("--no-elastica", action="store_true")
    ap.add_argument("--out", default="runs/der_bench_core.json")
    a = ap.parse_args(argv)
    counts = [50, 200, 1000] if a.quick else [50, 100, 200, 400, 700, 1000]
    print("DER cost against node count (1 cm cantilever, dt = 1 ms):")
    rows, slope = scaling(counts, n_steps=5 if a.quick else 20)
    print(f"  log-log slope of time per Newton iteration (n >= 200): {slope:.3f}")
    out = {"scaling": rows, "slope_per_iteration": slope}
    print("DER, 0.1 m cantilever, tip load, 50 elements, settle to within 0.5 %:")
    d = der_tip_load()
    print(f"  dynamic: {d['wall_dynamic_s']:.3f} s wall, {d['steps']} steps, tip error {d['tip_rel_error_dynamic']:+.2e};"
          f" static Newton: {d['wall_static_s'] * 1e3:.2f} ms, tip error {d['tip_rel_error_static']:+.2e}")
    out["der"] = d
    if not a.no_elastica:
        try:
            import elastica  # noqa: F401
        except ImportError:
            print("  PyElastica not installed: pip install pyelastica==1.0.0 (the 'bench' extra)")
        else:
            elastica_tip_load(n_elem=50, dt=2e-5, tol=0.5)  # warm-up compile
            res, dt = None, 4e-5
            while res is None and dt > 1e-7:
                dt /= 2
                res = elastica_tip_load(dt=dt)
            print(f"  PyElastica 1.0: {res['wall_s']:.3f} s wall, {res['steps']} steps of {res['dt']:.1e} s, "
                  f"tip error {res['tip_rel_error']:+.2e}")
            ratio = res["wall_s"] / d["wall_dynamic_s"]
            print(f"  wall-time ratio PyElastica / DER (dynamic settle): {ratio:.1f}; "
                  f"PyElastica / DER static: {res['wall_s'] / d['wall_static_s']:.0f}")
            out["elastica"] = res
            out["ratio_elastica_over_der_dynamic"] = ratio
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=2))
    print(f"written {a.out}")


if __name__ == "__main__":
    main()
