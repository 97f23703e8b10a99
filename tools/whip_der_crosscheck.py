#!/usr/bin/env python3
"""Cross-check: the whip-crack loop (case III, untapered) in the DER solver (solvers.der) against solvers.whip.

    nice python tools/whip_der_crosscheck.py [--n 200] [--dt 1e-5 5e-6] [--seconds 0.008]

DER set-up: the same 2 m whip (R0 = 1 cm, leather E, rho), started on the exact travelling loop
(positions and node velocities of 4.24-4.26, c_i = 0.5 c0, gamma = L/10, loop top at mid-length), no
gravity, twist DOFs off, every node held in the plane z = 0, the first edge clamped (DER's clamp), and
the stretching stiffness raised to ``--stretch`` x E A (the whip model is inextensible; note that in the
thesis's scaling a force of 1 is E A, so the loop tension a = 0.25 would strain a real leather rod by
25 %). DER integrates with implicit Euler, which damps; the whip scheme conserves energy. Compared:
loop speed over the first 1 ms, maximum tip speed and its time, energy lost, wall time.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solvers import der
from solvers.whip import Numerics, PhysicalUnits, Rod, TravellingLoop, exact_loop, simulate


@dataclass(frozen=True, kw_only=True)
class _StiffStretch(der.RodMaterial):
    stretch: float = 100.0

    @property
    def EA(self) -> float:  # noqa: N802
        return self.stretch * self.young * self.area


def loop_top_s(x: np.ndarray, s_edges: np.ndarray) -> float:
    e = np.diff(x[:, :2], axis=0)
    th = np.unwrap(np.arctan2(e[:, 1], e[:, 0]))
    u = np.abs(th - th[0]) - np.pi
    idx = np.nonzero((u[:-1] < 0) & (u[1:] >= 0))[0]
    if idx.size == 0:
        return np.nan
    k = int(idx[0])
    return float(s_edges[k] + (-u[k] / (u[k + 1] - u[k])) * (s_edges[k + 1] - s_edges[k]))


def run_der(n: int, dt: float, seconds: float, stretch: float):
    u = PhysicalUnits(radius=0.01)
    mat = _StiffStretch(radius=0.01, density=u.density, young=u.young, poisson=0.5, stretch=stretch)
    Ls, gam, cen, c = 400.0, 40.0, 200.0, 0.5
    h = Ls / n
    s = np.arange(n + 1) * h
    ex = exact_loop(s, 0.0, speed=c, gamma=gam, center=cen)
    x = np.zeros((n + 1, 3))
    x[:, 0] = (ex["x"] - ex["x"][0]) * u.length_m
    x[:, 1] = (ex["y"] - ex["y"][0]) * u.length_m
    rod = der.Rod(x, material=mat)
    rod.v[:, 0] = ex["vx"] * u.sound_speed_m_s
    rod.v[:, 1] = ex["vy"] * u.sound_speed_m_s
    rod.v[:2] = 0.0
    cons = der.Constraints.for_rod(rod)
    cons.clamp_start(rod)
    for i in range(rod.n_nodes):
        cons.fix_node(rod, i, components=(2,))
    env = der.Environment(gravity=0.0, damping=0.0)
    settings = der.NewtonSettings(force_tol=1e-6 * mat.EA * 1e-6, max_iter=30, max_cuts=8, twist=False)
    s_edges_m = (np.arange(n) + 0.5) * h * u.length_m
    steps = int(round(seconds / dt))
    t = np.arange(steps + 1) * dt
    tip_speed = np.zeros(steps + 1)
    loop_s = np.full(steps + 1, np.nan)
    energy = np.zeros(steps + 1)
    tip_speed[0] = np.hypot(*rod.v[-1, :2])
    loop_s[0] = loop_top_s(rod.x, s_edges_m)
    energy[0] = rod.kinetic_energy() + float(np.sum(rod.elastic_energies(twist=False)))
    t0 = time.perf_counter()
    status = "ok"
    for k in range(1, steps + 1):
        rep = der.step(rod, dt, constraints=cons, env=env, settings=settings)
        if rep.status != der.StepStatus.CONVERGED:
            status = f"failed at step {k}: {rep.message}"
            t, tip_speed, loop_s, energy = t[:k], tip_speed[:k], loop_s[:k], energy[:k]
            break
        tip_speed[k] = np.hypot(*rod.v[-1, :2])
        loop_s[k] = loop_top_s(rod.x, s_edges_m)
        energy[k] = rod.kinetic_energy() + float(np.sum(rod.elastic_energies(twist=False)))
    wall = time.perf_counter() - t0
    m = (t <= 1e-3) & np.isfinite(loop_s)
    c_loop = float(np.polyfit(t[m], loop_s[m], 1)[0]) / u.sound_speed_m_s
    i = int(np.argmax(tip_speed))
    return {"solver": "der", "n_edges": n, "dt_s": dt, "status": status, "wall_s": wall, "steps": len(t) - 1,
            "loop_speed_c0": c_loop, "max_tip_speed_m_s": float(tip_speed[i]), "t_max_s": float(t[i]),
            "energy_lost_rel": float(1 - energy[-1] / energy[0]), "max_strain": float(rod.max_strain())}


def run_whip(n: int, seconds: float):
    u = PhysicalUnits(radius=0.01)
    t0 = time.perf_counter()
    r = simulate(rod=Rod(length=400.0), case="III", duration=u.to_scaled_time(seconds),
                 initial=TravellingLoop(speed=0.5, gamma=40.0, center=200.0), numerics=Numerics(n_segments=n), n_frames=0)
    wall = time.perf_counter() - t0
    tt = r["t"] * u.time_s
    m = (tt <= 1e-3) & np.isfinite(r["loop_s"])
    return {"solver": "whip", "n_edges": n, "dt_s": r.grid.tau * u.time_s, "status": r.status.value, "wall_s": wall,
            "steps": r.steps, "loop_speed_c0": float(np.polyfit(r["t"][m], r["loop_s"][m], 1)[0]),
            "max_tip_speed_m_s": float(u.to_m_s(r.max_tip_speed)), "t_max_s": float(u.to_seconds(r.time_of_max_tip_speed)),
            "energy_lost_rel": float(1 - r["energy"][-1] / r["energy"][0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--dt", type=float, nargs="+", default=[1e-5, 5e-6])
    ap.add_argument("--seconds", type=float, default=0.008)
    ap.add_argument("--stretch", type=float, default=100.0)
    ap.add_argument("--out", default="runs/whip-der-crosscheck")
    args = ap.parse_args()
    rows = [run_whip(args.n, args.seconds), run_whip(4 * args.n, args.seconds)]
    print(json.dumps(rows, indent=1))
    for dt in args.dt:
        rows.append(run_der(args.n, dt, args.seconds, args.stretch))
        print(json.dumps(rows[-1], indent=1))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "crosscheck.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
