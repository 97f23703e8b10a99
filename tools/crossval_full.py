"""Cross-validation of the DER against MuJoCo 4 (and MuJoCo 3.17's cable plugin) past the start-up: every belt
preset, and the meandering range.

    python tools/crossval_full.py spec        # (re)write coilbench/sweeps/crossval-*.toml from the constants below
    python tools/crossval_full.py run [--only der|mujoco|cable]   # run (or resume) the sweeps, one process each
    python tools/crossval_full.py report [--out docs/results/crossval_full.md]

The sweeps (resumable: a re-run skips finished points; stores STORE_DER, STORE_DER_MEANDER, STORE_MUJOCO,
STORE_CABLE, run folders beside them):

* crossval-presets-der / -mujoco (/ -mujoco-fine): the six belt presets (Fig. 3B I-IV, static coiling of a
  straight and of a curved rod), each at the presets' H = 50 cm, with PRESET_SEEDS seeds at the coarse level of
  PRESET_LEVELS, seed 0 at the finer one (the DER: all seeds), the DER also at its finer level DER_FINE_DL
  (seed 0). MuJoCo runs seed 0 at the coarse level (crossval-presets-mujoco), then the meandering range, then
  the other seeds (crossval-presets-seeds-mujoco) and its finer level (MUJOCO_FINE_SEEDS, crossval-presets-fine-mujoco).
* crossval-presets-cable: MuJoCo 3.17's cable plugin (backend mujoco-cable, run by .venv-cable's coilbench;
  store STORE_CABLE) at MuJoCo's seed-0 coarse preset points, in CABLE_ORDER (the meander first).
* crossval-meander-der / -mujoco: the meandering range, H_bar in MEANDER_H and eps in MEANDER_EPS at v = 2 cm/s,
  dl = 10 mm; the DER with MEANDER_SEEDS_DER seeds, MuJoCo with MEANDER_SEEDS_MUJOCO.

Every run deposits at least MIN_DEPOSIT L_gb, and at least STEADY_MIN L_gb past the start-up:
run.duration = max(MIN_DEPOSIT, H_bar + STARTUP_EXTRA + STEADY_MIN) L_gb / v. The start-up is cut by deposited
arclength: the first H_bar + STARTUP_EXTRA L_gb of the trace (the initial rod laid down, about H, and the heel's
relaxation after it) are left out, and every pattern metric is computed over the rest only
(coilbench.analysis.trace_analysis with steady_from = cut / trace length). A run is 'steady' when the two halves of
that window carry the same pattern label (and, for a meander, coilbench.analysis.meander_regularity holds).

Each MuJoCo 4 and cable run is compared with the DER run of the same point, seed and dl by
coilbench.compare.compare on these steady metrics (tolerances: coilbench.compare TOL_*), and the report gives a verdict per point and metric with a
reason for every disagreement, derived from the runs (see reasons()). It writes the markdown file and a PNG of the
state maps DER vs MuJoCo over (eps, H_bar) beside it.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from coilbench.benchmarking import git_head
from coilbench.scene import toml_value

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "coilbench" / "sweeps"
STORE_DER = ROOT / "runs" / "crossval-der.sqlite"
STORE_DER_MEANDER = ROOT / "runs" / "crossval-der-meander.sqlite"   # its own store: runs beside the presets
# MuJoCo: the current model (since f64239e the belt geom carries the rod contact's solref/solimp, so the rod-belt
# contact has the settings' parameters); the runs made before it, with the belt contact averaged with MuJoCo's
# defaults (time constant 12.9 ms, a lying rod sank 0.087 mm), stay in their own store for comparison
STORE_MUJOCO = ROOT / "runs" / "crossval-mujoco-contact.sqlite"
STORE_MUJOCO_AVERAGED = ROOT / "runs" / "crossval-mujoco.sqlite"
MUJOCO_MODELS = {STORE_MUJOCO: "contact fix", STORE_MUJOCO_AVERAGED: "averaged contact"}
MUJOCO_MODEL_TEXT = {"contact fix": "belt contact with the rod's solref/solimp (f64239e, the default)",
                     "averaged contact": "belt contact averaged with MuJoCo's defaults (runs before f64239e)"}
DEFAULT_OUT = ROOT / "docs" / "results" / "crossval_full.md"

PRESETS = {"I meander": "belt-meander", "II stretched": "belt-stretched", "III alternating": "belt-alternating",
           "IV translated": "belt-translated", "static": "belt-static", "static curved": "belt-static-curved"}
PRESET_KEYS = ("deploy.speed", "belt.speed", "rod.kappa_n", "deploy.height")  # what tells the presets apart
PRESET_SEEDS = (0, 1, 2)
PRESET_LEVELS = (0.01, 0.005)          # dl [m] of both backends
DER_FINE_DL = 0.0025                   # dl [m] of the DER's finer level
MUJOCO_FINE_SEEDS = (0, 1, 2)          # MuJoCo at the finer of PRESET_LEVELS: seeds run (cost: ~0.6 CPU s / s)
MEANDER_H = (15.0, 33.0)
MEANDER_EPS = (0.05, 0.15, 0.25, 0.35, 0.5)
MEANDER_V = 0.02                       # deploy.speed [m/s]
MEANDER_DL = 0.01                      # [m]
MEANDER_SEEDS_DER = (0, 1, 2)
MEANDER_SEEDS_MUJOCO = (0,)
MEANDER_SEEDS_MUJOCO_MORE = (1, 2)     # crossval-meander-seeds-mujoco: so that both models have three seeds
# the cable plugin (backend mujoco-cable, MuJoCo 3.17 in .venv-cable; ~3.6 CPU s per simulated s with CG at dl
# 10 mm): seed 0 at the coarse level only, the meander first
STORE_CABLE = ROOT / "runs" / "crossval-cable.sqlite"
CABLE_DL = PRESET_LEVELS[0]
CABLE_SEED = 0
CABLE_ORDER = ("I meander", "static curved", "static", "III alternating", "IV translated", "II stretched")
STORES = (STORE_DER, STORE_DER_MEANDER, STORE_MUJOCO, STORE_MUJOCO_AVERAGED, STORE_CABLE)   # read by the report
MIN_DEPOSIT = 105.0                    # L_gb
STARTUP_EXTRA = 20.0                   # L_gb cut besides H_bar
STEADY_MIN = 70.0                      # L_gb analysed at least


def _duration(h_bar: float, lgb: float, v: float) -> float:
    """run.duration [s] depositing max(MIN_DEPOSIT, H_bar + STARTUP_EXTRA + STEADY_MIN) L_gb at speed v [m/s]."""
    return round(max(MIN_DEPOSIT, h_bar + STARTUP_EXTRA + STEADY_MIN) * lgb / v, 1)


def startup_cut(h_bar: float) -> float:
    """Deposited arclength [L_gb] left out at the start of every trace."""
    return h_bar + STARTUP_EXTRA


def preset_points(backend: str) -> list[dict]:
    from coilbench.scene import load_scene
    pts = []
    # in the order the points run (a partial campaign holds the most telling points): every seed at the coarse
    # level, seed 0 at the finer levels, then (the DER) the other seeds at the finer shared level
    coarse, fine = PRESET_LEVELS[0], PRESET_LEVELS[1:]
    levels = [(coarse, PRESET_SEEDS)] + [(dl, (0,)) for dl in fine]
    if backend == "der":
        levels += [(DER_FINE_DL, (0,))] + [(dl, PRESET_SEEDS[1:]) for dl in fine]
    else:
        levels += [(dl, tuple(s for s in MUJOCO_FINE_SEEDS if s != 0)) for dl in fine]
    for dl, seeds in levels:
        for seed in seeds:
            for name, preset in PRESETS.items():
                sc = load_scene(preset)
                d = sc.derived()
                p = {k: sc[k] for k in PRESET_KEYS}
                p.update({"numerics.dl": dl, "run.seed": seed,
                          "run.duration": _duration(d["H_bar"], d["Lgb_m"], sc["deploy.speed"])})
                pts.append((name, p))
    return pts


def meander_points(backend: str, seeds: tuple[int, ...] | None = None) -> list[tuple[str, dict]]:
    from coilbench.scene import load_scene
    lgb = load_scene("belt-meander").derived()["Lgb_m"]
    if seeds is None:
        seeds = MEANDER_SEEDS_DER if backend == "der" else MEANDER_SEEDS_MUJOCO
    pts = []
    for seed in seeds:
        for h in MEANDER_H:
            for eps in MEANDER_EPS:
                pts.append((f"H_bar {h:g}, eps {eps:g}", {"H_bar": h, "eps": eps, "run.seed": seed,
                                                          "run.duration": _duration(h, lgb, MEANDER_V)}))
    return pts


def _spec_text(name: str, backend: str, description: str, common: dict, points) -> str:
    lines = [f"# Written by tools/crossval_full.py spec: {description}.",
             "# Cross-validation past the start-up (tools/crossval_full.py's docstring: the start-up cut, the",
             "# durations, the comparison). Resumable: coilbench sweep SPEC --workers 0 --store STORE. Append new points",
             "# at the end only (the store keys points by index).",
             "[sweep]", f'name = "{name}"', 'scene = "belt-meander"', f'backend = "{backend}"', 'mode = "list"',
             f'description = "{description}"', "", "[set]"]
    lines += [f'"{k}" = {toml_value(v)}' if "." in k else f"{k} = {toml_value(v)}" for k, v in common.items()]
    for label, p in points:
        lines += ["", f"# {label}", "[[points]]"]
        lines += [f'"{k}" = {toml_value(v)}' if "." in k else f"{k} = {toml_value(v)}" for k, v in p.items()]
    return "\n".join(lines) + "\n"


def write_specs() -> list[Path]:
    from coilbench.paths import write_text
    out = []
    for backend in ("der", "mujoco"):
        # mujoco.dl = 0: MuJoCo runs at numerics.dl, the DER's edge (coilbench.scene.Scene.for_mujoco)
        common = {"mujoco.dl": 0.0, "numerics.dt": 0.01}
        pts = preset_points(backend)
        if backend == "der":
            parts = {"presets": ("seeds and resolutions", pts)}
        else:   # MuJoCo costs most: seed 0 at the coarse level, then the meandering range, then these two sweeps
            coarse = [q for q in pts if q[1]["numerics.dl"] == PRESET_LEVELS[0]]
            parts = {"presets": (f"seed 0 at dl {1e3 * PRESET_LEVELS[0]:g} mm", [q for q in coarse if q[1]["run.seed"] == 0]),
                     "presets-seeds": (f"the other seeds at dl {1e3 * PRESET_LEVELS[0]:g} mm",
                                       [q for q in coarse if q[1]["run.seed"] != 0]),
                     "presets-fine": ("the finer levels", [q for q in pts if q[1]["numerics.dl"] != PRESET_LEVELS[0]])}
        for part, (what, ps) in parts.items():
            out.append(write_text(SWEEPS / f"crossval-{part}-{backend}.toml", _spec_text(
                f"crossval-{part}-{backend}", backend, f"the six belt presets at H = 50 cm, {what}, {backend}",
                common, ps)))
        common = {"deploy.speed": MEANDER_V, "numerics.dl": MEANDER_DL, "numerics.dt": 0.01, "mujoco.dl": 0.0}
        out.append(write_text(SWEEPS / f"crossval-meander-{backend}.toml", _spec_text(
            f"crossval-meander-{backend}", backend,
            f"meandering range, H_bar 15 and 33, eps 0.05-0.5, v = 2 cm/s, {backend}", common,
            meander_points(backend))))
    out.append(write_cable_spec())
    out.append(write_text(SWEEPS / "crossval-meander-seeds-mujoco.toml", _spec_text(
        "crossval-meander-seeds-mujoco", "mujoco", "meandering range, H_bar 15 and 33, eps 0.05-0.5, v = 2 cm/s, "
        f"seeds {', '.join(map(str, MEANDER_SEEDS_MUJOCO_MORE))}, mujoco", common,
        meander_points("mujoco", MEANDER_SEEDS_MUJOCO_MORE))))
    return out


def cable_points() -> list[tuple[str, dict]]:
    """The cable plugin's points: MuJoCo 4's seed-0 coarse points (same durations and start-up cut), in
    CABLE_ORDER (the most telling first: a partial campaign holds them)."""
    pts = {name: p for name, p in preset_points("mujoco")
           if p["numerics.dl"] == CABLE_DL and p["run.seed"] == CABLE_SEED}
    return [(name, pts[name]) for name in CABLE_ORDER]


def write_cable_spec() -> Path:
    from coilbench.paths import write_text
    return write_text(SWEEPS / "crossval-presets-cable.toml", _spec_text(
        "crossval-presets-cable", "mujoco-cable",
        f"the six belt presets at H = 50 cm, seed {CABLE_SEED} at dl {1e3 * CABLE_DL:g} mm, mujoco-cable "
        "(MuJoCo 3.17's cable plugin, .venv-cable)", {"mujoco.dl": 0.0, "numerics.dt": 0.01}, cable_points()))


def run(only: str | None, names: list[str] | None = None) -> None:
    """Run the sweeps of one backend after the other (presets first), each in its own process, niced.
    only: one backend; names: only the sweeps of these names, in that order (e.g. crossval-meander-mujoco)."""
    exe = Path(sys.executable).with_name("coilbench")
    for backend in ("der", "mujoco"):
        if only and backend != only:
            continue
        kinds = (("presets", "presets-fine", "presets-seeds", "meander-seeds", "meander") if backend == "mujoco" else
                 ("presets", "meander"))
        specs = [SWEEPS / f"crossval-{kind}-{backend}.toml" for kind in kinds]
        if names:   # in the order given
            specs = [SWEEPS / f"{n}.toml" for n in names if SWEEPS / f"{n}.toml" in specs]
        for spec in specs:
            kind = spec.stem[len("crossval-"):-len(backend) - 1]
            store = STORE_MUJOCO if backend == "mujoco" else STORE_DER if kind == "presets" else STORE_DER_MEANDER
            cmd = ["nice", "-n", "5", str(exe), "sweep", str(spec), "--workers", "0", "--store", str(store), "-q"]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=False)
    if (only in (None, "cable") and not names) or "crossval-presets-cable" in (names or ()):
        cmd = ["nice", "-n", "5", str(ROOT / ".venv-cable" / "bin" / "coilbench"), "sweep",
               str(SWEEPS / "crossval-presets-cable.toml"), "--workers", "0", "--store", str(STORE_CABLE), "-q"]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=False)


# ------------------------------------------------------------------------------------------------ analysis

def _label_of(kind: str, values: dict, derived: dict) -> str:
    if kind == "meander":
        return f"H_bar {values['H_bar']:g}, eps {values['eps']:g}"
    from coilbench.scene import load_scene
    for name, preset in PRESETS.items():
        sc = load_scene(preset)
        if all(abs(float(values[k]) - float(sc[k])) < 1e-12 for k in PRESET_KEYS):
            return name
    return "?"


def steady_analysis(trace, lgb: float, h_bar: float) -> dict:
    """Pattern metrics of the trace past the start-up cut, and whether the two halves of that window agree.

    trace: (n, 2) [m]; lgb [m]. Returns {"metrics": trace_analysis of the window, "cut_bar", "window_bar",
    "halves": the labels of the two halves, "steady": bool, "why": text when not steady}."""
    from coilbench.analysis import meander_regularity, trace_analysis
    tr = np.asarray(trace, dtype=float).reshape(-1, 2)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))]) / lgb if len(tr) > 1 else np.zeros(1)
    total, cut = float(s[-1]), startup_cut(h_bar)
    out = {"cut_bar": cut, "deposited_bar": total, "window_bar": max(total - cut, 0.0), "halves": [None, None],
           "steady": False, "why": ""}
    if total < cut + 10.0:
        out["metrics"] = trace_analysis(None, lgb)
        out["why"] = f"only {total:.0f} L_gb deposited, cut {cut:.0f}"
        return out
    frac = cut / total
    out["metrics"] = trace_analysis(tr, lgb, steady_from=frac)
    mid = 0.5 * (cut + total)
    hm = [trace_analysis(tr[(s >= lo) & (s <= hi)], lgb, steady_from=0.0) for lo, hi in ((cut, mid), (mid, total))]
    loops = [h.get("loop_count") or 0 for h in hm]
    out["halves"] = [f"{h['pattern']} ({n} loops)" if n else h["pattern"] for h, n in zip(hm, loops)]
    if hm[0]["pattern"] != hm[1]["pattern"]:
        out["why"] = f"halves: {out['halves'][0]} | {out['halves'][1]}"
    elif hm[0]["pattern"] != "static coiling" and abs(loops[0] - loops[1]) > max(1, 0.25 * max(loops)):
        # (a static coil's turns lie on each other: its loop count is not a measure of the pattern)
        out["why"] = f"loops in the halves: {loops[0]} | {loops[1]}"
    elif out["metrics"]["pattern"] == "meandering":
        reg = meander_regularity(tr, lgb, steady_from=frac)
        out["why"] = reg["reason"]
    out["steady"] = not out["why"]
    return out


def _series_contact(run, t_cut: float, belt_speed: float) -> float | None:
    """Mean horizontal distance [m] of the contact point from the nozzle axis over t >= t_cut, from the series
    (the DER records the contact point in the belt frame, x_belt = x - vb t: it is moved back to the lab frame)."""
    se = run.series or {}
    if "t" not in se or "contact_x" not in se:
        return None
    t, x, y = (np.asarray(se[k], dtype=float) for k in ("t", "contact_x", "contact_y"))
    if run.backend == "der":
        x = x + belt_speed * t
    m = (t >= t_cut) & np.isfinite(x) & np.isfinite(y)
    if "has_contact" in se:
        m &= np.asarray(se["has_contact"]).astype(bool)
    return float(np.mean(np.hypot(x[m], y[m]))) if m.any() else None


def collect() -> list[dict]:
    """One record per finished run of the crossval sweeps: kind, label, backend, dl, seed, H_bar, eps, the
    BackendRun with the steady metrics in place of the runner's, its steady analysis and the scene."""
    from coilbench.compare import load_run
    from coilbench.scene import load_scene
    from coilbench.sweep.store import ResultStore
    recs = []
    for store_path in STORES:
        if not store_path.exists():
            continue
        store = ResultStore(store_path, create=False)
        try:
            rows = store.rows()
        finally:
            store.close()
        for row in rows:
            kind = "presets" if row["sweep"].startswith("crossval-presets") else "meander"
            # the runs of MuJoCo's earlier belt contact are told apart as backend 'mujoco-averaged'
            backend = row["backend"] + ("-averaged" if store_path == STORE_MUJOCO_AVERAGED else "")
            rec = {"kind": kind, "backend": backend, "status": row["status"], "message": row["message"],
                   "dl": row["params"]["numerics.dl"], "seed": row["params"]["run.seed"],
                   "H_bar": row["derived"]["H_bar"], "eps": row["derived"]["epsilon"],
                   "label": _label_of(kind, row["values"], row["derived"]), "wall_s": row.get("wall_time_s"),
                   "sim_s": row.get("sim_time_s")}
            if row["status"] != "ok" or not (Path(row["out_dir"]) / "summary.json").exists():
                recs.append(rec)
                continue
            run = load_run(row["backend"], Path(row["out_dir"]))
            lgb = row["derived"]["Lgb_m"]
            st = steady_analysis(run.trace if run.trace is not None else np.zeros((0, 2)), lgb, rec["H_bar"])
            m = dict(run.metrics)
            m.update(st["metrics"])
            run.summary = dict(run.summary, metrics=m)
            t_cut = st["cut_bar"] * lgb / row["params"]["deploy.speed"]
            rec.update(run=run, steady=st, scene=load_scene(row["scene"], row["params"]),
                       contact_mean_m=_series_contact(run, t_cut, row["params"]["belt.speed"]), t_cut=t_cut)
            recs.append(rec)
    return recs


GEOMETRY = ("amplitude_bar", "wavelength_bar", "coil_radius_bar", "drift_ratio")


def pair_comparisons(recs: list[dict]) -> list[dict]:
    """Each MuJoCo run against the DER run of the same kind, label, dl and seed: coilbench.compare.compare on
    the steady metrics, plus the steady mean contact distance (same tolerance as the final one)."""
    from coilbench.compare import TOL_GEOMETRY, compare
    der = {(r["kind"], r["label"], r["dl"], r["seed"]): r for r in recs if r["backend"] == "der" and "run" in r}
    out = []
    for r in recs:
        if r["backend"] == "der" or "run" not in r:
            continue
        ref = der.get((r["kind"], r["label"], r["dl"], r["seed"]))
        if ref is None:
            continue
        comps, extras = compare(ref["scene"], [ref["run"], r["run"]])
        items = [{"name": c.name, "values": c.values, "rel": c.rel_diff, "passed": c.passed,
                  "tolerance": c.tolerance} for c in comps if c.name not in ("wall_time",)]
        a, b = ref.get("contact_mean_m"), r.get("contact_mean_m")
        if a is not None and b is not None:
            rel = (b - a) / abs(a) if a else None
            ok = (rel is not None and abs(rel) <= TOL_GEOMETRY) or abs(b - a) <= 2 * r["dl"]
            items.append({"name": "contact_mean", "values": {"der": a, r["backend"]: b}, "rel": rel, "passed": ok,
                          "tolerance": f"abs(rel) <= {TOL_GEOMETRY:.0%} or abs(diff) <= 2 dl (mean over the window)"})
        out.append({"kind": r["kind"], "label": r["label"], "dl": r["dl"], "seed": r["seed"], "backend": r["backend"],
                    "H_bar": r["H_bar"], "eps": r["eps"], "der": ref, "other": r, "items": items,
                    "contact_xy_m": extras.get("contact_xy_m") or {}})
    return out


def _val(rec: dict, name: str):
    if name == "contact_mean":
        return rec.get("contact_mean_m")
    return rec["run"].metrics.get(name) if "run" in rec else None


def reasons(pair: dict, item: dict, recs: list[dict], pairs: list[dict] = ()) -> str:
    """Why a comparison failed, from the runs: the selected states, the steadiness of the windows, the seed
    dependence and the resolution dependence of each backend."""
    d, o = pair["der"], pair["other"]
    ld, lo = d["run"].metrics.get("pattern"), o["run"].metrics.get("pattern")
    why = []
    same = [r for r in recs if "run" in r and r["kind"] == pair["kind"] and r["label"] == pair["label"]]
    if ld != lo:
        dm, om = d["run"].metrics, o["run"].metrics
        why.append(f"different selected state (DER {ld}, {o['backend']} {lo}; loops in the window "
                   f"{dm.get('loop_count')} / {om.get('loop_count')}, straight fraction {_f(dm.get('straight_fraction'), 2)}"
                   f" / {_f(om.get('straight_fraction'), 2)})")
    for r, who in ((d, "DER"), (o, o["backend"])):
        if not r["steady"]["steady"]:
            why.append(f"{who} not steady ({r['steady']['why']})")
        labs = {x["run"].metrics.get("pattern") for x in same if x["backend"] == r["backend"] and x["dl"] == r["dl"]}
        if len(labs) > 1 and ld != lo:
            why.append(f"{who} state seed-dependent at this dl ({', '.join(sorted(map(str, labs)))})")
        other_dl = {x["dl"]: x["run"].metrics.get("pattern") for x in same if x["backend"] == r["backend"]
                    and x["seed"] == r["seed"] and x["dl"] != r["dl"]}
        if ld != lo and any(v != r["run"].metrics.get("pattern") for v in other_dl.values()):
            why.append(f"{who} state resolution-dependent (seed {r['seed']}: " + ", ".join(
                f"{v} at {1e3 * k:g} mm" for k, v in sorted(other_dl.items(), reverse=True)) + ")")
    name = item["name"]
    if ld == lo and name in GEOMETRY + ("contact_mean", "contact_distance"):
        for be, who in (("der", "DER"), (o["backend"], o["backend"])):
            v = {x["dl"]: _val(x, name) for x in same if x["backend"] == be and x["seed"] == pair["seed"]}
            v = {k: x for k, x in v.items() if x is not None}
            if len(v) > 1:
                lo_dl, hi_dl = max(v), min(v)
                ch = (v[hi_dl] - v[lo_dl]) / abs(v[lo_dl]) if v[lo_dl] else float("nan")
                if abs(ch) > 0.5 * 0.10:
                    why.append(f"resolution: {who} {name} changes {100 * ch:+.0f} % from dl {1e3 * lo_dl:g} to "
                               f"{1e3 * hi_dl:g} mm")
    tw = next((list(it["values"].values()) for it in pair["items"] if it["name"] == "heel_twist"), None)
    if name in ("heel_twist", "heel_rms") and tw and len(tw) == 2 and None not in tw and tw[0] * tw[1] < 0 \
            and min(map(abs, tw)) > 1.0 and abs(abs(tw[0]) - abs(tw[1])) <= max(0.5, 0.1 * abs(tw[0])):
        why.append(f"mirror states: heel twists of opposite sign and equal size ({tw[0]:.2f} / {tw[1]:.2f} rad), "
                   "the coiling sense picked the other way")
    cxy = pair.get("contact_xy_m") or {}
    if name in ("contact_distance", "heel_rms", "heel_twist") and ld == lo:
        a, b = cxy.get("der"), cxy.get(o["run"].backend)
        lgb = d["scene"].derived()["Lgb_m"]
        if a is not None and b is not None:
            gap = math.hypot(b[0] - a[0], b[1] - a[1]) / lgb
            rms = next((it["values"] for it in pair["items"] if it["name"] == "heel_rms"), None)
            rms = None if rms is None else next(iter(rms.values()))
            part = ("mostly the pattern's phase at t_end" if rms is not None and gap >= rms else
                    "the suspended heels differ in shape")
            why.append(f"final-time quantity: the contact points are {gap:.2f} L_gb apart at t_end "
                       f"(DER ({a[0] / lgb:.2f}, {a[1] / lgb:.2f}), {o['backend']} ({b[0] / lgb:.2f}, {b[1] / lgb:.2f}) "
                       f"L_gb): {part}")
    if name in ("heel_rms", "heel_twist") and ld == lo:
        own = [q for q in pairs if q["label"] == pair["label"] and q["seed"] == pair["seed"] and
               q["backend"] == pair["backend"] and q["kind"] == pair["kind"]]
        vals = {}
        for q in own:
            it = next((x for x in q["items"] if x["name"] == name), None)
            if it is not None:
                v = list(it["values"].values())
                vals[q["dl"]] = v[0] if name == "heel_rms" else v[1] - v[0]
        if len(vals) > 1:
            why.append(f"resolution: {'heel RMS' if name == 'heel_rms' else 'twist difference'} " + ", ".join(
                f"{_f(vals[k], 2)} at {1e3 * k:g} mm" for k in sorted(vals, reverse=True)))
    if not why:
        levels = {x["dl"] for x in same if x["backend"] == o["backend"] and x["seed"] == pair["seed"]}
        res = ("resolution-independent within tolerance" if len(levels) > 1 else
               f"{o['backend']} at one resolution only (dl {1e3 * o['dl']:g} mm: its resolution dependence is not "
               "measured)")
        why.append(f"same state, steady windows, {res}: " + model_difference(o))
    return "; ".join(why)


def model_difference(rec: dict) -> str:
    """What the model of ``rec``'s backend has that the DER has not, for a disagreement no run explains."""
    if rec["backend"] == "mujoco-cable":
        zeta = rec["run"].metrics.get("heel_damping_ratio")
        return ("a model difference (the cable: a chain of rigid capsules with the plugin's bending and twist "
                "moments and Rayleigh joint damping, heel pendulum damping ratio "
                f"{_f(zeta, 2)} (coilbench.mujoco.cable), Coulomb belt friction mu 0.5 and removed deposited rod, "
                "vs the DER's implicit-Euler dissipation, frictionless sliding and stick threshold)")
    return ("a model difference (MuJoCo's Coulomb belt friction mu 0.5 and removed deposited rod vs the DER's "
            "frictionless sliding and stick threshold)")


# ------------------------------------------------------------------------------------------------ report

METRIC_ORDER = ("pattern", "amplitude_bar", "wavelength_bar", "coil_radius_bar", "drift_ratio", "contact_mean",
                "contact_distance", "heel_rms", "heel_twist", "cost_per_sim_second")


def _f(x, nd=3) -> str:
    from coilbench.benchmarking import fmt
    return "n/a" if x is None else fmt(x, nd)


def _expected() -> dict:
    """(kind, label, backend, dl, seed) of every point of the specs, for the list of missing rows."""
    exp = {}
    for backend in ("der", "mujoco"):
        for label, p in preset_points(backend):
            exp[("presets", label, backend, p["numerics.dl"], p["run.seed"])] = True
        for label, p in meander_points(backend) + (meander_points(backend, MEANDER_SEEDS_MUJOCO_MORE)
                                                   if backend == "mujoco" else []):
            exp[("meander", label, backend, MEANDER_DL, p["run.seed"])] = True
    for label, p in cable_points():
        exp[("presets", label, "mujoco-cable", p["numerics.dl"], p["run.seed"])] = True
    return exp


BACKEND_NAMES = {"der": "DER", "mujoco": "MuJoCo 4, contact fix", "mujoco-averaged": "MuJoCo 4, averaged contact",
                 "mujoco-cable": "MuJoCo 3.17 cable plugin"}
CABLE_METRICS = ("pattern", "amplitude_bar", "wavelength_bar", "coil_radius_bar", "contact_mean", "heel_twist")


def cable_rows(recs: list[dict], pairs: list[dict]) -> tuple[list[str], list[list]]:
    """The cable plugin beside the DER and MuJoCo 4 at every cable point (CABLE_SEED, CABLE_DL), in CABLE_ORDER:
    one row per backend that has a finished run there (a point without a cable run says so), then the verdict of
    the cable against the DER (coilbench.compare.compare, pair_comparisons) with the reason of every failure."""
    hdr = ["point", "backend", "state (window)", "steady", "A", "lambda", "R_coil", "contact mean [L_gb]",
           "heel twist [rad]", "cost [wall s/s]", "vs DER: failed metrics (reason)"]
    rows = []
    for label in CABLE_ORDER:
        at = {r["backend"]: r for r in recs if r["kind"] == "presets" and r["label"] == label
              and r["dl"] == CABLE_DL and r["seed"] == CABLE_SEED}
        for be in ("der", "mujoco", "mujoco-cable"):
            r = at.get(be)
            if r is None or "run" not in r:
                if be == "mujoco-cable":
                    state = "no cable row: " + (
                        "not run" if r is None else "not finished (the sweep is running or was stopped)"
                        if r["status"] in ("running", "pending") else f"{r['status']} ({r['message']})")
                    rows.append([label, BACKEND_NAMES[be], state] + [""] * (len(hdr) - 3))
                continue
            m = r["run"].metrics
            lgb = r["scene"].derived()["Lgb_m"]
            cm = r.get("contact_mean_m")
            verdict = ""
            pair = next((p for p in pairs if p["other"] is r), None)
            if pair is not None:
                failed = [(it["name"], reasons(pair, it, recs, pairs)) for it in pair["items"]
                          if it["name"] in CABLE_METRICS and it["passed"] is False]
                judged = [it for it in pair["items"] if it["name"] in CABLE_METRICS and it["passed"] is not None]
                by_why = defaultdict(list)      # the metrics failing for the same reason, named together
                for n, w in failed:
                    by_why[w].append(n)
                verdict = (f"PASS ({len(judged)}/{len(judged)})" if not failed else
                           f"FAIL {len(failed)}/{len(judged)}: " + "; ".join(f"{', '.join(ns)} ({w})"
                                                                            for w, ns in by_why.items()))
            rows.append([label, BACKEND_NAMES[be], m.get("pattern"), "yes" if r["steady"]["steady"] else
                         f"no ({r['steady']['why']})", m.get("amplitude_bar"), m.get("wavelength_bar"),
                         m.get("coil_radius_bar"), None if cm is None else cm / lgb, m.get("heel_twist_final_rad"),
                         (r["wall_s"] / r["sim_s"]) if r.get("wall_s") and r.get("sim_s") else None,
                         "(reference)" if be == "der" else verdict])
    return hdr, rows


def state_map_png(recs: list[dict], path: Path) -> Path | None:
    """Two panels (DER, MuJoCo): the steady-window pattern of every meander-range run in (eps, H_bar), one marker
    per seed (hollow: not steady)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from coilbench.figures import PATTERN_COLORS
    from coilbench.paths import save_figure
    mr = [r for r in recs if r["kind"] == "meander" and "run" in r]
    if not mr:
        return None
    backends = ["der"] + sorted({r["backend"] for r in mr} - {"der"})
    fig, axes = plt.subplots(1, len(backends), figsize=(4.6 * len(backends), 3.8), sharey=True, squeeze=False)
    present = set()
    for ax, be in zip(axes[0], backends):
        rows = [r for r in mr if r["backend"] == be]
        seeds = sorted({r["seed"] for r in rows})
        for r in rows:
            lab = r["run"].metrics.get("pattern") or "other"
            present.add(lab)
            k = seeds.index(r["seed"])
            x = r["eps"] + 0.012 * (k - 0.5 * (len(seeds) - 1))
            c = PATTERN_COLORS.get(lab, PATTERN_COLORS["other"])
            ax.scatter(x, r["H_bar"], s=70, marker="o", c=c if r["steady"]["steady"] else "none",
                       edgecolors=c if not r["steady"]["steady"] else "k", linewidths=1.2, zorder=3)
        ax.axvspan(0.0, 0.5, color="C0", alpha=0.06, lw=0)
        ax.text(0.25, 36.5, "paper: meandering for 0 < eps < 0.5", ha="center", fontsize=7, color="C0")
        ax.set_xlim(0.0, 0.56)
        ax.set_ylim(10, 39)
        ax.set_yticks(MEANDER_H)
        ax.set_xlabel("eps = (v - vb)/v")
        name = BACKEND_NAMES.get(be, be)
        ax.set_title(f"{name}: seeds {', '.join(map(str, seeds))} (left to right); hollow: not steady", fontsize=8)
    axes[0][0].set_ylabel("H_bar = H / L_gb")
    handles = [Patch(facecolor=PATTERN_COLORS.get(p, PATTERN_COLORS["other"]), edgecolor="k", label=p)
               for p in sorted(present)]
    axes[0][-1].legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))  # off the points
    fig.suptitle(f"State past the start-up (trace after H_bar + {STARTUP_EXTRA:g} L_gb), v = {100 * MEANDER_V:g} "
                 f"cm/s, dl = {1e3 * MEANDER_DL:g} mm", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def report(out: Path) -> None:
    from coilbench.benchmarking import markdown_table
    from coilbench.compare import TOL_GEOMETRY, TOL_HEEL_RMS, TOL_TWIST
    from coilbench.paths import write_json, write_text
    recs = collect()
    pairs = pair_comparisons(recs)
    png = state_map_png(recs, out.with_name(out.stem + "_state_map.png"))
    L = [f"# Cross-validation past the start-up: the DER against MuJoCo 4 and MuJoCo 3.17's cable plugin\n",
         f"Written by `python tools/crossval_full.py report` from the stores "
         + ", ".join(f"`{p.relative_to(ROOT)}`" for p in STORES)
         + f" (sweeps `coilbench/sweeps/crossval-*.toml`, run by "
         f"`python tools/crossval_full.py run`); repository at {git_head()} when the report was written.\n",
         "## Method\n",
         f"- Every run deposits at least {MIN_DEPOSIT:g} L_gb and at least {STEADY_MIN:g} L_gb past the start-up "
         f"(run.duration = max({MIN_DEPOSIT:g}, H_bar + {STARTUP_EXTRA:g} + {STEADY_MIN:g}) L_gb / v).",
         f"- **Start-up cut**: the first H_bar + {STARTUP_EXTRA:g} L_gb of deposited arclength (the initial rod, "
         "about H, laid down, and the heel's relaxation after it) are left out. Every pattern metric (label, A, "
         "lambda, R_coil, drift) is computed over the rest only (`coilbench.analysis.trace_analysis`, "
         "steady_from = cut / trace length). `contact_mean` is the mean distance of the contact point from the "
         "nozzle axis over the same part of the run (t >= cut / v); `contact_distance`, `heel_rms` and "
         "`heel_twist` are at the final time.",
         "- **Steady**: the two halves of the window carry the same label, their loop counts differ by at most "
         "max(1, 25 %) (not for static coils, whose turns lie on each other) and, for a meander, "
         "`coilbench.analysis.meander_regularity` holds (each half a sinusoid, wavelengths within 10 %, amplitudes "
         "within 20 %).",
         f"- **Tolerances** (coilbench.compare): pattern labels equal; A, lambda, R_coil, drift within "
         f"{TOL_GEOMETRY:.0%}; contact within {TOL_GEOMETRY:.0%} or 2 dl; heel RMS <= {TOL_HEEL_RMS} L_gb; heel twist "
         f"within {TOL_TWIST} rad. Each MuJoCo run is compared with the DER run of the same point, seed and dl "
         "(both backends at the same dl: mujoco.dl = 0). MuJoCo's belt has Coulomb friction mu = 0.5 and removes "
         "the lying rod behind the contact (mujoco.deposited = 'remove', keep_behind derived); the DER slides "
         "frictionlessly and sticks nodes below belt.stick_speed.",
         f"- **MuJoCo models**: backend `mujoco` = {MUJOCO_MODEL_TEXT['contact fix']} (store "
         f"`{STORE_MUJOCO.relative_to(ROOT)}`); backend `mujoco-averaged` = {MUJOCO_MODEL_TEXT['averaged contact']}: "
         "the belt contact's solref/solimp were averaged with the plane's MuJoCo defaults (time constant 12.9 ms, "
         "impedance 0.945; a lying rod sank 0.087 mm instead of 3.3 micron; store "
         f"`{STORE_MUJOCO_AVERAGED.relative_to(ROOT)}`, kept for comparison). Each is compared with the same DER runs.",
         f"- **The cable plugin** (backend `mujoco-cable`: MuJoCo 3.17's `<composite type=\"cable\">`, run in "
         f"`.venv-cable`, CG solver; store `{STORE_CABLE.relative_to(ROOT)}`, spec "
         "`coilbench/sweeps/crossval-presets-cable.toml`) runs MuJoCo 4's seed-"
         f"{CABLE_SEED} points at dl {1e3 * CABLE_DL:g} mm (same durations, same start-up cut), in the order "
         f"{', '.join(CABLE_ORDER)}; only the points listed with a cable run below have one. It is compared with "
         "the DER run of the same point, seed and dl by the same machinery (coilbench.compare.compare, the same "
         "tolerances and reasons).",
         "- The reasons for a disagreement are derived from the runs (`reasons()`): a different label is a "
         "different selected state (and seed-dependent when a backend's label varies over the seeds at that dl); "
         "a window whose halves differ is not steady; a metric that changes by more than half the tolerance "
         "between the backend's own resolutions is resolution-limited; a final-time heel quantity depends on the "
         "pattern's phase at t_end.\n"]
    # ---- runs
    L.append("## Runs\n")
    hdr = ["set", "point", "backend", "dl [mm]", "seed", "status", "deposited", "state (window)", "halves", "steady",
           "A", "lambda", "R_coil", "drift", "contact mean [L_gb]", "cost [s/s]"]
    rows = []
    for r in sorted(recs, key=lambda r: (r["kind"] != "presets", r["label"], r["backend"] != "der", -r["dl"], r["seed"])):
        if "run" not in r:
            if r["status"] not in ("running", "pending"):   # not finished: listed under 'Missing rows'
                rows.append([r["kind"], r["label"], r["backend"], 1e3 * r["dl"], r["seed"],
                             f"{r['status']}: {r['message']}"] + [""] * 10)
            continue
        m, st = r["run"].metrics, r["steady"]
        lgb = r["scene"].derived()["Lgb_m"]
        cm = r.get("contact_mean_m")
        rows.append([r["kind"], r["label"], r["backend"], 1e3 * r["dl"], r["seed"], r["status"], st["deposited_bar"],
                     m.get("pattern"), " / ".join(str(h) for h in st["halves"]), "yes" if st["steady"] else f"no ({st['why']})",
                     m.get("amplitude_bar"), m.get("wavelength_bar"), m.get("coil_radius_bar"), m.get("drift_ratio"),
                     None if cm is None else cm / lgb,
                     (r["wall_s"] / r["sim_s"]) if r.get("wall_s") and r.get("sim_s") else None])
    L.append(markdown_table(hdr, rows))
    # ---- verdicts per point and metric
    L.append("\n## The cable plugin beside the DER and MuJoCo 4\n")
    have_cable = [lab for lab in CABLE_ORDER if any(r["backend"] == "mujoco-cable" and r["label"] == lab and
                                                     "run" in r for r in recs)]
    L.append(f"Seed {CABLE_SEED}, dl {1e3 * CABLE_DL:g} mm; metrics over the window past the start-up (heel twist: "
             f"final time). Points with a cable run: {', '.join(have_cable) if have_cable else 'none'} "
             f"({len(have_cable)} of {len(CABLE_ORDER)}). The last column: the verdict of each model against the DER "
             f"on {', '.join(CABLE_METRICS)} (all metrics: the verdict table below).\n")
    L.append(markdown_table(*cable_rows(recs, pairs)))
    L.append("\n## Verdict per point and metric (DER vs each other model, same dl; over the seeds)\n")
    groups = defaultdict(list)
    for p in pairs:
        groups[(p["kind"], p["label"], p["dl"], p["backend"])].append(p)
    vrows, fails = [], []
    for (kind, label, dl, be), ps in sorted(groups.items(), key=lambda kv: (kv[0][0] != "presets", kv[0][1], -kv[0][2],
                                                                           kv[0][3])):
        for name in METRIC_ORDER:
            its = [(p, it) for p in ps for it in p["items"] if it["name"] == name]
            if not its:
                continue
            judged = [(p, it) for p, it in its if it["passed"] is not None]
            if name == "cost_per_sim_second":
                vals = "; ".join(f"seed {p['seed']}: " + ", ".join(f"{k} {_f(v)}" for k, v in it["values"].items())
                                 for p, it in its)
                vrows.append([kind, label, 1e3 * dl, be, name, vals, "information", "info", ""])
                continue
            n_pass = sum(1 for _, it in judged if it["passed"])
            verdict = ("n/a" if not judged else "PASS" if n_pass == len(judged) else
                       "FAIL" if n_pass == 0 else f"MIXED")
            vals = "; ".join(f"s{p['seed']}: " + "/".join(_f(v) for v in it["values"].values()) for p, it in its)
            why = sorted({reasons(p, it, recs, pairs) for p, it in judged if not it["passed"]})
            vrows.append([kind, label, 1e3 * dl, be, name, vals, its[0][1]["tolerance"],
                          f"{verdict} ({n_pass}/{len(judged)})", " | ".join(why)])
            for p, it in judged:
                if not it["passed"]:
                    fails.append((p, it))
    summ = defaultdict(lambda: defaultdict(int))
    for row in vrows:
        if row[7] != "info":
            summ[(row[0], row[3], row[4])][row[7].split(" ")[0]] += 1
    L.append("Summary: the number of (point, dl) verdicts per metric, per model.\n")
    L.append(markdown_table(["set", "model", "metric", "PASS", "MIXED", "FAIL", "n/a"],
                            [[k[0], k[1], k[2], v.get("PASS", 0), v.get("MIXED", 0), v.get("FAIL", 0), v.get("n/a", 0)]
                             for k, v in sorted(summ.items(), key=lambda kv: (kv[0][0] != "presets", kv[0][1],
                                                                               METRIC_ORDER.index(kv[0][2])))]))
    L.append("\nValues: per seed, DER / the other model (heel_rms: the RMS distance itself).\n")
    L.append(markdown_table(["set", "point", "dl [mm]", "model", "metric", "values", "tolerance", "verdict",
                             "reason"], vrows))
    # ---- the meander range as a state table
    L.append("\n## The meandering range (H_bar 15 and 33, eps 0.05-0.5): states past the start-up\n")
    mr = [r for r in recs if r["kind"] == "meander" and "run" in r]
    cells = defaultdict(lambda: defaultdict(list))
    for r in sorted(mr, key=lambda r: r["seed"]):
        m = r["run"].metrics
        st = m.get("pattern") or "none"
        detail = "" if st == "meandering" else (f" ({m.get('loop_count') or 0} loops, "
                                                f"{100 * (m.get('straight_fraction') or 0):.0f} % straight)")
        cells[(r["H_bar"], r["eps"])][r["backend"]].append(f"s{r['seed']}: {st}{'' if r['steady']['steady'] else '*'}"
                                                           f"{detail}")
    models = [b for b in ("mujoco", "mujoco-averaged") if any(r["backend"] == b for r in mr)]

    def agreement(der_l, oth):
        return ("n/a" if not der_l or not oth else
                "same" if all(x.rstrip("*") in der_l for x in oth) and len(set(der_l)) == 1 and
                len({x.rstrip('*') for x in oth}) == 1 and der_l[0] == oth[0].rstrip("*") else
                "overlap" if any(x.rstrip("*") in der_l for x in oth) else "different")
    mrows = []
    for (h, e), by in sorted(cells.items()):
        def state(x):
            return x.split(": ", 1)[1].split(" (")[0]
        der_l = [state(x).rstrip("*") for x in by.get("der", [])]
        meander = {k: sum(1 for x in v if state(x).rstrip("*") == "meandering") for k, v in by.items()}
        mrows.append([h, e, ", ".join(by.get("der", []))] + [", ".join(by.get(b, [])) for b in models]
                     + [agreement(der_l, [state(x) for x in by.get(b, [])]) for b in models]
                     + [", ".join(f"{BACKEND_NAMES[b].split(',')[0] if b == 'der' else BACKEND_NAMES[b]} "
                                  f"{meander.get(b, 0)}/{len(by.get(b, []))}" for b in ["der"] + models)])
    L.append("Labels per seed (sN: seed N); * = not steady over the window; for a state other than a meander, "
             "the loops in the window and the fraction of it in straight stretches (coilbench.patterns.metrics). "
             "The paper meanders over the whole range.\n")
    L.append(markdown_table(["H_bar", "eps", "DER"] + [BACKEND_NAMES[b] for b in models]
                            + [f"DER vs {BACKEND_NAMES[b]}" for b in models] + ["meandering runs"], mrows))
    if png:
        L.append(f"\n![state maps]({png.name})\n")
    # ---- missing
    have = {(r["kind"], r["label"], r["backend"], r["dl"], r["seed"]) for r in recs if r["status"] == "ok"}
    missing = [k for k in _expected() if k not in have]
    L.append("\n## Missing rows\n")
    if missing:
        L.append(f"{len(missing)} of {len(_expected())} points have no finished run (not run yet, or failed: "
                 "see the runs table):\n")
        avg = {(r["kind"], r["label"], r["dl"], r["seed"]) for r in recs
               if r["status"] == "ok" and r["backend"] == "mujoco-averaged"}
        L.append(markdown_table(["set", "point", "backend", "dl [mm]", "seed", "a run of the averaged contact"],
                                [[k[0], k[1], k[2], 1e3 * k[3], k[4],
                                  ("yes" if (k[0], k[1], k[3], k[4]) in avg else "no") if k[2] == "mujoco" else "-"]
                                 for k in missing]))
    else:
        L.append("None: every point of the specs finished.\n")
    write_text(out, "\n".join(L) + "\n")
    write_json(out.with_suffix(".json"), {
        "runs": [{k: v for k, v in r.items() if k not in ("run", "scene")} | {"metrics": r["run"].metrics}
                 if "run" in r else r for r in recs],
        "pairs": [{k: v for k, v in p.items() if k not in ("der", "other")} for p in pairs]})
    print(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("spec")
    r = sub.add_parser("run")
    r.add_argument("--only", choices=("der", "mujoco", "cable"))
    r.add_argument("--sweeps", default="", help="comma-separated sweep names (default: all)")
    rep = sub.add_parser("report")
    rep.add_argument("--out", default=str(DEFAULT_OUT))
    a = ap.parse_args(argv)
    if a.cmd == "spec":
        for p in write_specs():
            print(p)
    elif a.cmd == "run":
        run(a.only, [n for n in a.sweeps.split(",") if n])
    else:
        report(Path(a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
