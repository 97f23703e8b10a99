#!/usr/bin/env python3
"""Full-size reproductions of the coiling study with the DER backend (issue 3, list items 1, 3, 4, 6).

Each case is a belt preset with overrides; results (metrics, wall time) go to OUT/results.json, traces
to OUT/CASE.npy, and figures to OUT/*.png.

    nice python tools/der_belt_repro.py meander            # belt-meander, 40 L_gb deposited
    nice python tools/der_belt_repro.py static             # belt-static: R_C/L_gb (paper: 2)
    nice python tools/der_belt_repro.py eps 0.1 0.2 0.4    # amplitude/wavelength against eps (Fig. 4C, D)
    nice python tools/der_belt_repro.py curved             # belt-static-curved (kappa_n_bar = 0.69): inversions
    nice python tools/der_belt_repro.py notwist            # belt-meander with run.twist = false
    nice python tools/der_belt_repro.py plot               # figures from the stored results
Options: --dl, --dt, --lgb-deposited (default 40), --out (default runs/der_repro).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coilbench.backends.der import run_belt  # noqa: E402
from coilbench.scene import load_scene  # noqa: E402
from solvers import scales  # noqa: E402

C1, C2, D1, BETA = -2.48, 3.20, 1.22, 7.14


def f_eps(eps):
    """Eq. S12: lambda/A0 as a function of eps."""
    return 3 * math.pi * (1 - eps) * math.sqrt(eps) / math.sqrt(-1 + 6 * eps - 3 * eps ** 2 + math.sqrt(1 + 6 * eps - 3 * eps ** 2))


def run_case(name, preset, overrides, out: Path, lgb_deposited: float):
    sc = load_scene(preset, overrides)
    lgb = sc.derived()["Lgb_m"]
    v = sc["deploy.speed"]
    dur = lgb_deposited * lgb / v + sc["deploy.height"] / v  # deposit + the initial heel
    sc = sc.with_overrides({**overrides, "run.duration": dur})
    t0 = time.perf_counter()
    res = run_belt(sc)
    wall = time.perf_counter() - t0
    np.save(out / f"{name}.npy", res.trace)
    np.savez(out / f"{name}_series.npz", **res.series)
    rec = {"name": name, "preset": preset, "overrides": overrides, "derived": sc.derived(), "wall_s": wall,
           "sim_time_s": res.sim_time_s, "steps": res.steps, "status": res.status.value, "message": res.message,
           "metrics": {k: v for k, v in res.metrics.items() if not isinstance(v, (list, dict))}}
    print(json.dumps(rec, indent=1, default=str), flush=True)
    path = out / "results.json"
    allr = json.loads(path.read_text()) if path.exists() else {}
    allr[name] = rec
    path.write_text(json.dumps(allr, indent=1, default=str))
    return rec


def plot(out: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    allr = json.loads((out / "results.json").read_text())
    lgb = scales.gravito_bending_length(1.6e-3, 1.3e6, 1180.0)
    names = [n for n in allr if (out / f"{n}.npy").exists()]
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)), squeeze=False)
    for ax, n in zip(axes[:, 0], names):
        tr = np.load(out / f"{n}.npy") / lgb
        ax.plot(tr[:, 0], tr[:, 1], lw=0.8)
        ax.set_aspect("equal")
        m = allr[n]["metrics"]
        ax.set_title(f"{n}: eps = {allr[n]['derived']['epsilon']:.2f}, pattern = {m.get('pattern')}, "
                     f"A = {m.get('amplitude_bar')}, lambda = {m.get('wavelength_bar')}", fontsize=8)
        ax.set_xlabel("x / L_gb (belt frame)")
        ax.set_ylabel("y / L_gb")
    fig.tight_layout()
    fig.savefig(out / "traces.png", dpi=90)
    eps_cases = [n for n in names if (n.startswith("eps_") or n == "meander")
                 and allr[n]["metrics"].get("amplitude_bar")]
    if eps_cases:
        e = np.array([allr[n]["derived"]["epsilon"] for n in eps_cases])
        A = np.array([allr[n]["metrics"]["amplitude_bar"] for n in eps_cases])
        lam = np.array([allr[n]["metrics"]["wavelength_bar"] for n in eps_cases])
        H_bar = allr[eps_cases[0]]["derived"]["H_bar"]
        lam0 = D1 * math.log(H_bar) + BETA
        A0 = lam0 / C2
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
        ee = np.linspace(0.02, 0.5, 100)
        a1.loglog(e, A, "o", label="DER")
        a1.loglog(ee, A0 * np.sqrt(ee), "-", label=r"$\bar A_0\,\epsilon^{1/2}$ (Eq. 4, 6)")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        a1.xaxis.set_minor_formatter(NullFormatter())
        a1.xaxis.set_major_formatter(ScalarFormatter())
        a1.set_xticks([0.05, 0.1, 0.2, 0.4])
        a1.set_xlabel("eps")
        a1.set_ylabel("A / L_gb (semi-amplitude)")
        a1.set_title("DER at 40 L_gb deposited: not steady (see report)", fontsize=8)
        a1.legend(fontsize=8)
        a2.plot(e, lam, "o", label="DER")
        a2.plot(ee, A0 * np.array([f_eps(x) for x in ee]), "-", label=r"$\bar A_0 f(\epsilon)$ (Eq. S12)")
        a2.plot(ee, A0 * (C1 * ee + C2), "--", label="Eq. 5")
        a2.set_xlabel("eps")
        a2.set_ylabel("lambda / L_gb")
        a2.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "meander_eps.png", dpi=90)
    print(f"figures in {out}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["meander", "static", "curved", "notwist", "eps", "plot"])
    ap.add_argument("eps", nargs="*", type=float)
    ap.add_argument("--dl", type=float)
    ap.add_argument("--dt", type=float)
    ap.add_argument("--lgb-deposited", type=float, default=40.0)
    ap.add_argument("--out", default="runs/der_repro")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    num = {}
    if a.dl:
        num["numerics.dl"] = a.dl
    if a.dt:
        num["numerics.dt"] = a.dt
    if a.what == "meander":
        run_case("meander", "belt-meander", num, out, a.lgb_deposited)
    elif a.what == "static":
        run_case("static", "belt-static", num, out, a.lgb_deposited)
    elif a.what == "curved":
        run_case("static_curved", "belt-static-curved", num, out, a.lgb_deposited)
    elif a.what == "notwist":
        run_case("meander_notwist", "belt-meander", {**num, "run.twist": False}, out, a.lgb_deposited)
    elif a.what == "eps":
        for e in a.eps:
            vb = scales.belt_speed_for_epsilon(e, 0.023)
            run_case(f"eps_{e:.3f}", "belt-meander", {**num, "belt.speed": vb}, out, a.lgb_deposited)
    else:
        plot(out)


if __name__ == "__main__":
    main()
