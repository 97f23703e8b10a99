"""The DER against MuJoCo on the coiling study's example points, at two resolutions, plus mujoco-cable.

For each point (the presets of :data:`POINTS`) every backend runs at MuJoCo's preset edge (``mujoco.dl``, 5 mm for
the belt presets) and at that edge over ``refine``; both backends share the table's dl, since an explicit
``numerics.dl`` sets ``mujoco.dl`` too. Each run goes through :func:`coilbench.runner.run_scene`; each MuJoCo run
is compared with the DER run at the same dl by :func:`coilbench.compare.compare` (pattern label, pattern
dimensions, contact point, heel RMS, heel twist, cost). With ``cable`` the backend mujoco-cable also runs the
meandering point at the preset dl, in the second environment (``.venv-cable``, MuJoCo 3.17), as a subprocess.
Speeds are the wall times of runs made one after the other in one study.

Outputs (rewritten after every point, atomically): ``OUT/table.md``, ``OUT/table.json`` and each run's folder
``OUT/POINT-dlDLmm/BACKEND/``. With ``reuse`` a run folder whose ``summary.json`` has the same parameters is read
instead of run again, so that an interrupted table resumes.
"""
from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..schema import ConfigError

POINTS = {"meander": "belt-meander", "stretched": "belt-stretched", "alternating": "belt-alternating",
          "translated": "belt-translated", "static": "belt-static", "static-curved": "belt-static-curved"}
CABLE_POINT = "meander"
CABLE_BACKEND = "mujoco-cable"
REFERENCE = "der"
_CABLE_SECTIONS = ("numerics.", "run.", "deploy.", "belt.")   # the keys passed on to the cable subprocess


@dataclass
class Table:
    """A cross-check table: one row per run (point, backend, dl [m], metrics over L_gb, wall time [s], cost
    [wall s per simulated s]), one comparison per quantity of each (DER, other backend) pair at one dl."""
    points: list
    backends: list
    refine: float
    cable: bool
    rows: list = field(default_factory=list)
    comparisons: list = field(default_factory=list)


def check_request(points, backends, *, duration: float | None, refine: float) -> None:
    """ConfigError (before any run) for an unknown point or backend, a non-positive duration or refine < 1."""
    from ..backends import check_backend
    if not points:
        raise ConfigError(f"--points: give at least one of {', '.join(POINTS)}")
    for p in points:
        if p not in POINTS:
            raise ConfigError(f"--points: unknown point {p!r} (points: {', '.join(POINTS)})")
    if not backends:
        raise ConfigError("--backends: give at least one backend, e.g. der,mujoco")
    for b in backends:
        check_backend(b, "belt")
    if duration is not None and not duration > 0.0:
        raise ConfigError(f"--duration: must be > 0 [s], got {duration}")
    if not refine >= 1.0:
        raise ConfigError(f"--refine: must be >= 1 [-] (1: the preset dl only), got {refine}")


def resolutions(preset: str, refine: float) -> list[float]:
    """The table's edge lengths [m] for a preset: MuJoCo's preset dl, and that over ``refine`` (if refine > 1)."""
    from ..scene import load_scene
    dl = load_scene(preset).for_mujoco()["numerics.dl"]
    return [dl] if refine == 1.0 else [dl, dl / refine]


def run_dir(out: Path, point: str, dl: float, backend: str) -> Path:
    return Path(out) / f"{point}-dl{dl * 1e3:.3g}mm" / backend


def _same_params(summary: dict, scene) -> bool:
    return summary.get("params") == json.loads(json.dumps(scene.params, default=str))


def _run_cable(scene, out: Path, python: Path) -> dict | None:
    """mujoco-cable in the second environment: ``python -m coilbench run`` with the scene's numerics, run,
    deploy and belt keys as --set, its output in ``out/cable.log``. Returns the run's summary, or None if it
    wrote none."""
    from ..scene import toml_value
    sets = []
    for k, v in scene.params.items():
        if k.startswith(_CABLE_SECTIONS) and v is not None:
            sets += ["--set", f"{k}={toml_value(v)}"]
    cmd = [str(python), "-m", "coilbench", "run", scene.source.split(":", 1)[-1], "--backend", CABLE_BACKEND,
           "--out", str(out), "-q", *sets]
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "cable.log", "w") as log:
        subprocess.run(cmd, check=False, stdout=log, stderr=subprocess.STDOUT)
    f = out / "summary.json"
    return json.loads(f.read_text()) if f.exists() else None


def _row(point: str, scene, dl: float, run) -> dict:
    """The table row of one run (a :class:`coilbench.compare.BackendRun`)."""
    from ..compare import compare
    _, extras = compare(scene, [run])
    m = extras["per_backend"].get(run.backend, {})
    lgb = scene.derived()["Lgb_m"]
    cxy = (extras.get("contact_xy_m") or {}).get(run.backend)
    s = run.summary
    return {"point": point, "backend": run.backend, "dl_m": dl,
            "duration_s": s.get("params", {}).get("run.duration", scene["run.duration"]),
            "status": run.status, "pattern": m.get("pattern"),
            "amplitude_bar": m.get("amplitude_bar"), "wavelength_bar": m.get("wavelength_bar"),
            "coil_radius_bar": m.get("coil_radius_bar"), "loop_radius_bar": m.get("loop_radius_bar"),
            "contact_bar": None if cxy is None else (cxy[0] ** 2 + cxy[1] ** 2) ** 0.5 / lgb,
            "heel_twist_rad": s["metrics"].get("heel_twist_final_rad"),
            "wall_s": s["wall_time_s"], "cost_s_per_s": s["wall_time_s"] / max(s["sim_time_s"], 1e-12)}


def run_table(points, backends, out, *, duration: float | None = None, refine: float = 2.0, cable: bool = False,
              reuse: bool = False, cable_python: Path | None = None,
              log: Callable[[str], None] | None = None) -> Table:
    """Run the table (see the module doc) into the folder ``out`` and return it; the files are rewritten
    after every point. duration [s]: run.duration of every run (None: each preset's). cable_python: the
    interpreter of ``.venv-cable`` (default :func:`coilbench.benchmarking.cable_python`); when it does not
    exist the cable row says so. log: a callable taking one line of progress text (None: silent)."""
    from ..benchmarking import cable_python as default_cable_python
    from ..compare import BackendRun, compare, load_run
    from ..paths import check_out_dir
    from ..runner import run_scene
    from ..scene import load_scene
    points, backends = list(points), list(backends)
    check_request(points, backends, duration=duration, refine=refine)
    out = check_out_dir(out, "--out")
    cable_python = Path(cable_python) if cable_python else default_cable_python()
    log = log or (lambda text: None)
    table = Table(points=points, backends=backends, refine=refine, cable=cable)
    for point in points:
        preset = POINTS[point]
        for level, dl in enumerate(resolutions(preset, refine)):
            over = {"numerics.dl": dl}
            if duration:
                over["run.duration"] = duration
            sc = load_scene(preset, over)
            names = list(backends) + ([CABLE_BACKEND] if cable and point == CABLE_POINT and level == 0 else [])
            runs = []
            for b in names:
                d = run_dir(out, point, dl, b)
                if b == CABLE_BACKEND and not cable_python.exists():
                    table.rows.append({"point": point, "backend": b, "dl_m": dl,
                                       "status": f"skipped ({cable_python} missing)"})
                    continue
                log(f"[table] {point} dl={dl:g} {b} ...")
                old = None
                if reuse and (d / "summary.json").exists():
                    old = json.loads((d / "summary.json").read_text())
                    old = old if _same_params(old, sc) else None
                if old is not None:
                    run = load_run(b, d, old)
                elif b == CABLE_BACKEND:
                    summ = _run_cable(sc, d, cable_python)
                    run = None if summ is None else load_run(b, d, summ)
                else:
                    run = BackendRun.from_run(run_scene(sc, b, d, quiet=True))
                if run is None:
                    table.rows.append({"point": point, "backend": b, "dl_m": dl, "status": "no summary"})
                    continue
                runs.append(run)
                table.rows.append(_row(point, sc, dl, run))
            ref = next((r for r in runs if r.backend == REFERENCE), None)
            for r in runs:
                if ref is None or r is ref:
                    continue
                comps, _ = compare(sc, [ref, r])
                table.comparisons += [{"point": point, "dl_m": dl, "pair": f"{REFERENCE} vs {r.backend}",
                                       "name": c.name, "values": c.values, "rel_diff": c.rel_diff,
                                       "passed": c.passed, "tolerance": c.tolerance} for c in comps]
            write_table(table, out)
    write_table(table, out)
    return table


ROW_COLUMNS = (("point", "point"), ("backend", "backend"), ("dl [mm]", None), ("T [s]", "duration_s"),
               ("status", "status"), ("pattern", "pattern"), ("A", "amplitude_bar"), ("lambda", "wavelength_bar"),
               ("R_coil", "coil_radius_bar"), ("R_loop", "loop_radius_bar"), ("contact", "contact_bar"),
               ("heel twist [rad]", "heel_twist_rad"), ("wall [s]", "wall_s"), ("cost [s/s]", "cost_s_per_s"))


def table_markdown(table: Table) -> str:
    """table.md: the runs, then the comparisons (each against the DER at the same dl)."""
    from ..benchmarking import fmt, markdown_table
    cable = f" + {CABLE_BACKEND} ({CABLE_POINT})" if table.cable else ""
    res = f"dl and dl/{table.refine:g}" if table.refine != 1.0 else "the preset dl"
    text = (f"# DER vs MuJoCo on the coiling study's example points\n\nBackends: {', '.join(table.backends)}{cable}; "
            f"resolutions {res}; durations as listed. Lengths over L_gb.\n\n")
    rows = [[r["dl_m"] * 1e3 if key is None else r.get(key) for _, key in ROW_COLUMNS] for r in table.rows]
    text += markdown_table([h for h, _ in ROW_COLUMNS], rows)
    if table.comparisons:
        comp_rows = []
        for c in table.comparisons:
            result = "info" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
            vals = "; ".join(f"{k}: {fmt(v)}" for k, v in c["values"].items())
            comp_rows.append([c["point"], c["dl_m"] * 1e3, c["pair"], c["name"], vals, c["rel_diff"], result])
        text += (f"\n## Comparisons (reference: {REFERENCE.upper()} at the same dl)\n\n"
                 + markdown_table(["point", "dl [mm]", "pair", "quantity", "values", "rel. diff", "result"], comp_rows))
    return text


def write_table(table: Table, out) -> dict:
    """Write ``OUT/table.json`` and ``OUT/table.md`` atomically; returns name -> path."""
    from ..paths import write_json, write_text
    from ..result import _jsonable
    out = Path(out)
    write_json(out / "table.json", _jsonable({"rows": table.rows, "comparisons": table.comparisons}))
    write_text(out / "table.md", table_markdown(table))
    return {"table_md": str(out / "table.md"), "table_json": str(out / "table.json")}
