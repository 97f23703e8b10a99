#!/usr/bin/env python3
"""DER against MuJoCo on the coiling study's example points, at two resolutions, plus mujoco-cable.

    python tools/crosscheck_table.py [--points meander,stretched,...] [--duration S] [--refine 2]
                                     [--backends der,mujoco] [--cable] [--out runs/crosscheck-table]

For each point (presets belt-meander, belt-stretched, belt-alternating, belt-translated, belt-static,
belt-static-curved) it runs every backend at the preset's dl and at dl / refine, compares each MuJoCo run
with the DER run at the same resolution (coilbench.crosscheck.compare: pattern label, pattern dimensions,
contact point, heel RMS, heel twist, cost), and writes OUT/table.md and OUT/table.json. ``--cable`` also
runs backend mujoco-cable on the meandering point in the second environment (.venv-cable, MuJoCo 3.17),
at the preset dl only. Speeds are measured in one run, side by side (wall time of each run).
Runs are sequential and reniced; the full table at 60 s per run takes hours on 2 shared cores, so pass
--duration for a shorter study (the durations used are written into the table).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
POINTS = {"meander": "belt-meander", "stretched": "belt-stretched", "alternating": "belt-alternating",
          "translated": "belt-translated", "static": "belt-static", "static-curved": "belt-static-curved"}


def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def run_one(scene, backend: str, out: Path, *, cable_python: Path | None = None) -> dict:
    from coilbench.cli import run_scene
    if backend == "mujoco-cable":
        sets = []
        for k, v in scene.params.items():
            if k.startswith(("numerics.", "run.", "deploy.", "belt.")):
                sets += ["--set", f"{k}={v if not isinstance(v, str) else repr(v)}"]
        cmd = [str(cable_python), "-m", "coilbench", "run", scene.source.split(":", 1)[-1], "--backend",
               "mujoco-cable", "--out", str(out), "-q", *sets]
        subprocess.run(cmd, cwd=ROOT, check=False)
        return json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    return run_scene(scene, backend, out, quiet=True)


def write_tables(out: Path, rows: list, comps_all: list, backends: list, a) -> None:
    """OUT/table.json and OUT/table.md from the rows so far (rewritten after every point)."""
    (out / "table.json").write_text(json.dumps({"rows": rows, "comparisons": comps_all}, indent=2, default=str) + "\n")
    lines = ["# DER vs MuJoCo on the coiling study's example points", "",
             f"Backends: {', '.join(backends)}{' + mujoco-cable (meander)' if a.cable else ''}; resolutions dl and "
             f"dl/{a.refine:g}; durations as listed. Lengths over L_gb.", "",
             "| point | backend | dl [mm] | T [s] | status | pattern | A | lambda | R_coil | R_loop | contact | "
             "heel twist [rad] | wall [s] | cost [s/s] |", "|" + "---|" * 14]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(x) for x in (
            r["point"], r["backend"], r["dl_m"] * 1e3, r.get("duration_s"), r.get("status"), r.get("pattern"),
            r.get("amplitude_bar"), r.get("wavelength_bar"), r.get("coil_radius_bar"), r.get("loop_radius_bar"),
            r.get("contact_bar"), r.get("heel_twist_rad"), r.get("wall_s"), r.get("cost_s_per_s"))) + " |")
    if comps_all:
        lines += ["", "## Comparisons (reference: DER at the same dl)", "",
                  "| point | dl [mm] | pair | quantity | values | rel. diff | result |", "|" + "---|" * 7]
        for c in comps_all:
            res = "info" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
            vals = "; ".join(f"{k}: {_fmt(v)}" for k, v in c["values"].items())
            lines.append(f"| {c['point']} | {c['dl_m'] * 1e3:.3g} | {c['pair']} | {c['name']} | {vals} | "
                         f"{_fmt(c['rel_diff'])} | {res} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", default=",".join(POINTS))
    ap.add_argument("--duration", type=float, default=None, help="override run.duration [s]")
    ap.add_argument("--refine", type=float, default=2.0, help="second resolution: dl / refine")
    ap.add_argument("--backends", default="der,mujoco")
    ap.add_argument("--cable", action="store_true", help="also mujoco-cable on the meandering point")
    ap.add_argument("--out", default="runs/crosscheck-table")
    ap.add_argument("--reuse", action="store_true", help="reuse a run folder whose summary.json has the same "
                    "parameters (an interrupted table resumes)")
    a = ap.parse_args(argv)
    from coilbench.compare import compare, load_run
    from coilbench.scene import load_scene
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    backends = [b for b in a.backends.split(",") if b]
    rows, comps_all = [], []
    for pname in [p for p in a.points.split(",") if p]:
        preset = POINTS[pname]
        # both backends at MuJoCo's preset resolution (mujoco.dl, 5 mm) and refined: the table's dl is shared
        base = load_scene(preset).for_mujoco()
        for level, dl in enumerate((base["numerics.dl"], base["numerics.dl"] / a.refine)):
            over = {"numerics.dl": dl}
            if a.duration:
                over["run.duration"] = a.duration
            sc = load_scene(preset, over)
            runs = []
            names = list(backends)
            if a.cable and pname == "meander" and level == 0:
                names.append("mujoco-cable")
            for b in names:
                d = out / f"{pname}-dl{dl * 1e3:.3g}mm" / b
                cpy = ROOT / ".venv-cable" / "bin" / "python"
                if b == "mujoco-cable" and not cpy.exists():
                    rows.append({"point": pname, "backend": b, "dl_m": dl, "status": "skipped (.venv-cable missing)"})
                    continue
                print(f"[table] {pname} dl={dl:g} {b} ...", flush=True)
                summ = None
                if a.reuse and (d / "summary.json").exists():
                    old = json.loads((d / "summary.json").read_text())
                    if old.get("params") == json.loads(json.dumps(sc.params, default=str)):
                        summ = old
                summ = summ or run_one(sc, b, d, cable_python=cpy)
                if not summ:
                    rows.append({"point": pname, "backend": b, "dl_m": dl, "status": "no summary"})
                    continue
                r = load_run(b, d, summ)
                runs.append(r)
            if not runs:
                continue
            for r in runs:
                comps, extras = compare(sc, [r])
                m = extras["per_backend"].get(r.backend, {})
                lgb = sc.derived()["Lgb_m"]
                cxy = (extras.get("contact_xy_m") or {}).get(r.backend)
                rows.append({"point": pname, "backend": r.backend, "dl_m": dl, "duration_s": sc["run.duration"],
                             "status": r.status, "pattern": m.get("pattern"),
                             "amplitude_bar": m.get("amplitude_bar"), "wavelength_bar": m.get("wavelength_bar"),
                             "coil_radius_bar": m.get("coil_radius_bar"), "loop_radius_bar": m.get("loop_radius_bar"),
                             "contact_bar": (None if cxy is None else (cxy[0] ** 2 + cxy[1] ** 2) ** 0.5 / lgb),
                             "heel_twist_rad": r.summary["metrics"].get("heel_twist_final_rad"),
                             "wall_s": r.summary["wall_time_s"],
                             "cost_s_per_s": r.summary["wall_time_s"] / max(r.summary["sim_time_s"], 1e-12)})
            ref = [r for r in runs if r.backend == "der"]
            for r in runs:
                if ref and r.backend != "der":
                    comps, _ = compare(sc, [ref[0], r])
                    for c in comps:
                        comps_all.append({"point": pname, "dl_m": dl, "pair": f"der vs {r.backend}",
                                          "name": c.name, "values": c.values, "rel_diff": c.rel_diff,
                                          "passed": c.passed, "tolerance": c.tolerance})
            write_tables(out, rows, comps_all, backends, a)
    write_tables(out, rows, comps_all, backends, a)
    print(f"table: {out / 'table.md'}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
