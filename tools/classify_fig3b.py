"""Fig. 3B on simulated runs: the four example points run with the DER and classified.

    nice -n 10 python tools/classify_fig3b.py [--points meander stretched alternating translated]
        [--seeds 1 2] [--dl 0.01 0.005] [--dt 0.01] [--deposited L_GB] [--skip 30] [--out runs/fig3b]
        [--no-run]

Each point is the preset ``belt-POINT`` (coilbench/scenes/, H = 50 cm, H_bar = 15.2) run with the DER
backend, overriding only ``numerics.dl``, ``numerics.dt``, ``run.seed`` and ``run.duration``; the
duration is chosen so that ``--deposited`` L_gb (default per point: DEPOSITED) are laid besides the
initial vertical rod of length H, ``run.duration = (deposited L_gb + H) / v`` (the trace then holds
about deposited + H_bar L_gb; the 60 s presets deposit only ~20 L_gb at v = 2 cm/s).
The classifier's rules were tuned on DER runs of these presets at seed 0; use other seeds here.

For each run it prints and writes (OUT/report.md, OUT/report.json, OUT/fig3b_traces.png):

* the label of the steady part -- the trace after the first ``--skip`` L_gb of start-up (the initial
  vertical rod laid down, the first overshoot) -- with its confidence, the rule that fired and the
  deciding features;
* the label of the growing part from ``--skip`` to E L_gb, for E every ``--step`` L_gb
  (``E: label``): where it settles is the deposited length needed. The loop rules need three loops,
  so a stretched-coiling trace (a loop every ~24 L_gb here) needs ~3 x 24 L_gb after the start-up.

A run folder that already holds a summary.json with the same parameters is reused (``--no-run``
classifies existing folders only). Runs are sequential; each takes 1-3 minutes on one core.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from coilbench.benchmarking import Stopwatch, fmt, markdown_table, runs_dir

PAPER = {"meander": "meandering", "stretched": "stretched coiling", "alternating": "alternating loops",
         "translated": "translated coiling"}
# deposited length [L_gb] (besides the initial rod): enough for three loops of stretched coiling (one
# every ~24 L_gb) after the start-up, and for the meander's long start-up (NOTES of solvers/der)
DEPOSITED = {"meander": 110.0, "stretched": 110.0, "alternating": 80.0, "translated": 80.0}
POINT_ID = {"meander": "I", "stretched": "II", "alternating": "III", "translated": "IV"}
FEATURES = ("loop_count", "self_crossings", "loop_alternation", "crossings_per_loop", "side_consistency",
            "loop_length_bar", "loop_length_cv", "straight_gap_bar", "curvature_regularity", "drift_ratio",
            "amplitude_bar", "wavelength_bar", "meander_r2", "excursion_bar")


def scene_for(point: str, *, seed: int, dl: float, dt: float, deposited: float):
    from coilbench.scene import load_scene
    over = {"numerics.dl": dl, "numerics.dt": dt, "run.seed": seed}
    sc = load_scene(f"belt-{point}", over)
    lgb = sc.derived()["Lgb_m"]
    duration = (deposited * lgb + sc["deploy.height"]) / sc["deploy.speed"]
    return sc.with_overrides({**over, "run.duration": float(round(duration, 2))})


def run_dir(out: Path, point: str, seed: int, dl: float, dt: float) -> Path:
    return out / f"{point}-dl{dl:g}-dt{dt:g}-s{seed}"


def ensure_run(scene, d: Path, *, allow_run: bool) -> dict | None:
    """The summary of the run in d: reused if it has the same parameters, else run (unless not allowed)."""
    from coilbench.runner import run_scene
    f = d / "summary.json"
    if f.is_file():
        s = json.loads(f.read_text())
        if all(math.isclose(float(s["params"][k]), float(scene.params[k]), rel_tol=1e-9)
               for k in ("numerics.dl", "numerics.dt", "run.seed", "run.duration")):
            return s
    if not allow_run:
        return None
    with Stopwatch() as sw:
        s = run_scene(scene, "der", d, quiet=True).summary
    print(f"  ran {d.name}: status {s['status']}, {sw.wall_s:.0f} s wall, {sw.cpu_s:.0f} s CPU", flush=True)
    return s


def classify_part(trace: np.ndarray, lgb: float, skip: float, end: float | None = None):
    """Classification of the trace between arclengths ``skip`` and ``end`` L_gb (default: its end).
    Returns (Classification, arclength of the whole trace [L_gb])."""
    from coilbench.patterns.classify import classify_trace
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(trace, axis=0).T))]) / lgb
    total = float(s[-1])
    end = total if end is None else min(end, total)
    sel = (s >= skip) & (s <= end)
    return classify_trace(trace[sel], lgb, steady_from=0.0), total


def analyse(d: Path, *, skip: float, step: float) -> dict:
    s = json.loads((d / "summary.json").read_text())
    lgb = s["derived"]["Lgb_m"]
    tr = np.loadtxt(d / "trace.csv", delimiter=",", skiprows=1, ndmin=2)
    c, total = classify_part(tr, lgb, skip)
    series = []
    end = skip + 2 * step
    while end < total:
        ci, _ = classify_part(tr, lgb, skip, end)
        series.append((round(end, 1), ci.label))
        end += step
    series.append((round(total, 1), c.label))
    settled = total
    for e, lab in reversed(series):
        if lab != c.label:
            break
        settled = e
    feats = {k: c.features.get(k) for k in FEATURES}
    return {"run": d.name, "status": s["status"], "wall_time_s": s.get("wall_time_s"), "epsilon": s["derived"]["epsilon"],
            "H_bar": s["derived"]["H_bar"], "lgb_m": lgb, "deposited_bar": total, "steady_from_bar": skip,
            "label_settled_at_bar": settled, "label": c.label,
            "confidence": c.confidence, "rule": c.features["rule"], "features": feats, "windows": series,
            "trace": str(d / "trace.csv")}


REPORT_FEATURES = ("loop_count", "loop_alternation", "crossings_per_loop", "side_consistency", "straight_gap_bar",
                   "loop_length_bar", "amplitude_bar", "wavelength_bar", "meander_r2")


def write_report(rows: list[dict], out: Path, *, skip: float) -> None:
    header = ["point", "run", "eps", "trace [L_gb]", "paper", "got", "confidence", "rule", "loops", "alt", "x/loop",
              "side", "gap", "loop len", "A", "lambda", "R^2"]
    cells = [[POINT_ID[r["point"]], r["run"], f"{r['epsilon']:.2f}", f"{r['deposited_bar']:.0f}", PAPER[r["point"]],
              ("**" + r["label"] + "**") if r["label"] != PAPER[r["point"]] else r["label"],
              f"{r['confidence']:.2f}", r["rule"]] + [r["features"][k] for k in REPORT_FEATURES] for r in rows]
    lines = [f"# Fig. 3B points with the DER: label of the trace after the first {skip:g} L_gb", "",
             markdown_table(header, cells).rstrip("\n")]
    lines += ["", f"Label of the part from {skip:g} L_gb to E L_gb (E: label), and the E from which it stays at the final label:", ""]
    for r in rows:
        lines.append(f"* {r['run']}: " + ", ".join(f"{e:g}: {lab}" for e, lab in r["windows"]) +
                     f" -- settled from {r['label_settled_at_bar']:g}")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "report.json").write_text(json.dumps(rows, indent=2, default=float) + "\n")


def plot(rows: list[dict], out: Path, *, skip: float) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 2.3 * len(rows)), squeeze=False)
    for ax, r in zip(axes[:, 0], rows):
        tr = np.loadtxt(r["trace"], delimiter=",", skiprows=1, ndmin=2) / r["lgb_m"]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))])
        steady = s >= skip
        ax.plot(tr[~steady, 0], tr[~steady, 1], lw=0.6, color="0.7")
        ax.plot(tr[steady, 0], tr[steady, 1], lw=0.8, color="k")
        ax.set_aspect("equal", adjustable="datalim")
        ok = r["label"] == PAPER[r["point"]]
        ax.set_title(f"{POINT_ID[r['point']]} {r['run']} (eps = {r['epsilon']:.2f}): paper '{PAPER[r['point']]}', "
                     f"got '{r['label']}' ({r['confidence']:.2f})", fontsize=9, color="k" if ok else "C3")
        ax.set_ylabel("y [L_gb]")
    axes[-1, 0].set_xlabel(f"x (belt frame) [L_gb]; grey: the first {skip:g} L_gb (start-up), black: classified")
    fig.tight_layout()
    p = out / "fig3b_traces.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", nargs="+", default=list(PAPER), choices=list(PAPER))
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="run.seed values (0 was used for tuning)")
    ap.add_argument("--dl", type=float, nargs="+", default=[0.01], help="numerics.dl values [m]")
    ap.add_argument("--dt", type=float, default=0.01, help="numerics.dt [s]")
    ap.add_argument("--deposited", type=float, default=None, help="deposited length besides the initial rod [L_gb] "
                    "(default per point: " + ", ".join(f"{k} {v:g}" for k, v in DEPOSITED.items()) + ")")
    ap.add_argument("--skip", type=float, default=30.0, help="start-up discarded before classifying [L_gb]")
    ap.add_argument("--step", type=float, default=10.0, help="step of the growing-part series [L_gb]")
    ap.add_argument("--out", type=Path, default=runs_dir("fig3b"))
    ap.add_argument("--no-run", action="store_true", help="only classify run folders that exist")
    ap.add_argument("--report-dir", type=Path, default=None, help="where report.md/json and the PNG go (default OUT)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rep = args.report_dir or args.out
    rep.mkdir(parents=True, exist_ok=True)
    rows = []
    for point in args.points:
        for dl in args.dl:
            for seed in args.seeds:
                sc = scene_for(point, seed=seed, dl=dl, dt=args.dt, deposited=args.deposited or DEPOSITED[point])
                d = run_dir(args.out, point, seed, dl, args.dt)
                s = ensure_run(sc, d, allow_run=not args.no_run)
                if s is None or not (d / "trace.csv").is_file():
                    print(f"  {d.name}: no run (use without --no-run)")
                    continue
                r = analyse(d, skip=args.skip, step=args.step)
                r["point"] = point
                rows.append(r)
                f = r["features"]
                print(f"{POINT_ID[point]:>3} {r['run']:<32} eps {r['epsilon']:.2f}  {r['deposited_bar']:5.1f} L_gb  paper "
                      f"'{PAPER[point]}'  got '{r['label']}' ({r['confidence']:.2f}, rule {r['rule']})", flush=True)
                print("      " + ", ".join(f"{k} {fmt(v)}" for k, v in f.items() if v is not None))
                print("      growing part: " + ", ".join(f"{e:g}:{lab}" for e, lab in r["windows"]) +
                      f" (settled from {r['label_settled_at_bar']:g} L_gb)")
    if rows:
        write_report(rows, rep, skip=args.skip)
        print(f"outputs: {rep / 'report.md'}, {rep / 'report.json'}, {plot(rows, rep, skip=args.skip)}")


if __name__ == "__main__":
    main()
