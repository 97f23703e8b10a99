#!/usr/bin/env python3
"""Peers benchmark: the hanging cantilever, measured side by side in one run.

    nice python tools/peers_cantilever.py [--accuracy 1e-2,1e-3] [--quick] [--levels 20,40,80,160]
                                          [--peers der,pyelastica,mujoco4] [--out runs/peers]

The rod: L = 1 m, E = 1.3 MPa, r0 = 1.6 mm, rho = 1180 kg/m^3, nu = 0.5, clamped horizontally at the
origin along +x, gravity 9.81 m/s^2 along -z (L / L_gb ~ 30: it hangs almost vertically).

Converged reference: the planar extensible, unshearable Kirchhoff rod under its own weight as a
boundary-value problem (scipy.integrate.solve_bvp, tolerance 1e-10, in the rest arclength s):
    theta' = M / EI,  M' = -(1 + eps) q (L - s) cos(theta),  eps = q (L - s) sin(theta) / EA,
    x' = (1 + eps) cos(theta),  z' = -(1 + eps) sin(theta),
    theta(0) = 0, M(L) = 0, x(0) = z(0) = 0,  q = rho A g,
with theta the tangent angle below the horizontal. Accuracy measure: |tip - tip_ref| / L.

Contestants, each at a ladder of resolutions (segments N), cost = process CPU time of the solve:
    * coilbench DER (coilbench.backends.der.run_cantilever: static Newton with load continuation);
    * PyElastica 1.0 (CosseratRod, OneEndFixedBC, GravityForces, AnalyticalLinearDamper, PositionVerlet),
      dynamic relaxation for a fixed simulated time;
    * MuJoCo 4 (coilbench.backends.mujoco4 on the cantilever scene: dynamic relaxation, settings derived by
      coilbench.mujoco).
The cost to reach each stated accuracy is the cheapest level whose tip error is within it. Ratios are
printed against the DER (CPU time; the wall time is reported beside it). Each contestant runs once before the
ladder (numba compilation of the DER and of PyElastica, imports), not charged to any level. Writes
OUT/peers_cantilever.md and .json.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from coilbench.benchmarking import Stopwatch, add_peer_arguments, peer_cost_summary, peer_ladder, peer_request

L, E, R0, RHO, NU, G = 1.0, 1.3e6, 1.6e-3, 1180.0, 0.5, 9.81
A = math.pi * R0 ** 2
EI = E * math.pi * R0 ** 4 / 4
Q = RHO * A * G


def reference_tip() -> np.ndarray:
    """(x, z) [m] of the tip of the converged extensible elastica (solvers.closed_forms)."""
    from solvers.closed_forms import hanging_cantilever_tip
    return hanging_cantilever_tip(length=L, radius=R0, young=E, density=RHO, g=G)


def run_der(n: int) -> dict:
    from coilbench.backends.der import run_cantilever
    from coilbench.scene import load_scene
    sc = load_scene("cantilever", {"rod.length": L, "rod.radius": R0, "rod.young": E, "rod.density": RHO,
                                   "rod.poisson": NU, "numerics.dl": L / (n - 0.5)})
    sw = Stopwatch().start()
    r = run_cantilever(sc)
    cpu, wall = sw.stop()
    tip = r.positions[-1]
    return {"status": r.status.value, "message": r.message, "cpu_s": cpu, "wall_s": wall,
            "tip": [float(tip[0]), float(tip[2])]}


def run_pyelastica(n: int, t_end: float, damping: float) -> dict:
    import elastica as ea

    class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    sim = Sim()
    rod = ea.CosseratRod.straight_rod(n, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), L, R0, RHO,
                                      youngs_modulus=E, shear_modulus=E / (2 * (1 + NU)))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0, 0, -G]))
    dl = L / n
    # explicit scheme: the axial wave (dl / sqrt(E/rho)) and the shear-rotation mode of one element
    # (omega ~ 2 sqrt(G/rho) / r0, independent of dl: this is what makes a thin rod expensive here)
    dt = min(0.02 * dl, 0.25 * R0 / math.sqrt(E / (2 * (1 + NU)) / RHO))
    # uniform rate [1/s] for translations and rotations: the legacy damping_constant protocol scales the
    # rotational rate by the element mass (PyElastica issue 354) and freezes the bending of this thin rod
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    sim.finalize()
    steps = int(math.ceil(t_end / dt))
    sw = Stopwatch().start()
    ea.integrate(ea.PositionVerlet(), sim, t_end, steps, progress_bar=False)
    cpu, wall = sw.stop()
    tip = rod.position_collection[:, -1]
    ok = bool(np.all(np.isfinite(rod.position_collection)))
    return {"status": "ok" if ok else "diverged", "message": f"{steps} steps of {dt:.3g} s", "cpu_s": cpu,
            "wall_s": wall, "tip": [float(tip[0]), float(tip[2])]}


def run_mujoco(n: int, t_end: float, damping: float) -> dict:
    from coilbench.mujoco.cantilever import run_cantilever
    from coilbench.mujoco.settings import derive_settings
    from coilbench.scene import load_scene
    sc = load_scene("cantilever", {"rod.length": L, "rod.radius": R0, "rod.young": E, "rod.density": RHO,
                                   "rod.poisson": NU, "numerics.dl": L / n, "run.duration": t_end,
                                   "run.damping": damping})
    sw = Stopwatch().start()
    r = run_cantilever(derive_settings(sc))
    cpu, wall = sw.stop()
    return {"status": "ok" if r["finite"] else "diverged", "message": f"settled={r['settled']}, {r['steps']} steps",
            "cpu_s": cpu, "wall_s": wall, "tip": [r["tip_x_m"], -r["tip_deflection_m"]]}



def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_peer_arguments(ap)
    a = ap.parse_args()
    accs, ns, peers = peer_request(a, ladder=(20, 40, 80, 160), quick_ladder=(10, 20, 40))
    t_relax = 0.5 * a.t_relax if a.quick else a.t_relax   # --quick: also a shorter relaxation
    ref = reference_tip()
    print(f"reference tip (extensible elastica BVP): x = {ref[0]:.6f} m, z = {ref[1]:.6f} m")
    fns = {"der": run_der, "pyelastica": lambda n: run_pyelastica(n, t_relax, a.damping),
           "mujoco4": lambda n: run_mujoco(n, t_relax, a.damping)}
    # each contestant's own solve once, small: numba compilation (the DER's and PyElastica's: kernel
    # specialisations depend on the constraints used) and imports are not charged to any level
    warm = {"der": lambda: run_der(10), "pyelastica": lambda: run_pyelastica(10, 1e-4, a.damping),
            "mujoco4": lambda: run_mujoco(10, 1e-3, a.damping)}
    for p in peers:
        warm[p]()
    rows = peer_ladder({p: fns[p] for p in peers}, ns, lambda r: np.linalg.norm(np.array(r["tip"]) - ref) / L,
                       log=lambda line: print(line, flush=True))
    table, cost = peer_cost_summary(rows, accs)
    text = (f"# Peers: hanging cantilever (1 m, E = 1.3 MPa, r0 = 1.6 mm, rho = 1180 kg/m^3)\n\n"
            f"Reference tip (extensible elastica BVP): ({ref[0]:.6f}, {ref[1]:.6f}) m. "
            f"Dynamic relaxation: {t_relax:g} s at damping {a.damping:g} 1/s.\n\n" + table)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "peers_cantilever.md").write_text(text)
    (out / "peers_cantilever.json").write_text(json.dumps({"reference_tip": ref.tolist(), "rows": rows, "cost": cost}, indent=2))
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
