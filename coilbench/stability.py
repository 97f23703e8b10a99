"""Stability at the extremes (issue 10): a matrix of scene points, each of which must either run
stably with physical invariants checked, or be refused up front with a clear error.

Verdicts:
    stable    status 'ok' and every invariant holds
    refused   ConfigError before any work (the message says why and what to change)
    unstable  the backend stopped with status 'diverged'/'failed' and a message (honest, but a defect
              to fix or to refuse up front)
    WRONG     status 'ok' but an invariant fails: a silently wrong result (always a defect)

Invariants (from the run's outputs, not from the backend's own judgement):
    * every stored position and metric is finite;
    * rod backends: largest edge strain |l/l_rest - 1| below 1 % (``max_stretch`` metric when the
      backend reports one, else measured on final_state.npz against numerics.dl); for belt scenes the limit is
      1 % plus the physical self-weight strain rho g H / E (``stretch_limit``), and scenes above
      run.max_self_weight_strain (10 %) are refused up front;
    * energy bounded: when a total-energy series is saved, it is finite and does not grow by more than
      10x between the first and second half of the run (no blow-up);
    * whip: relative energy drift below 1e-3; perversion: first-integral drift below 1e-6.

Material extremes keep H_bar and dl/L_gb at the preset's values, so that each axis is varied alone.
"""
from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from solvers import scales

from .schema import ConfigError


@dataclass(frozen=True)
class Point:
    group: str
    label: str
    scene: str
    backend: str
    overrides: dict = field(default_factory=dict)


@dataclass
class Outcome:
    point: Point
    verdict: str
    detail: str
    wall_time_s: float = 0.0
    metrics: dict = field(default_factory=dict)


def _material_point(base, backend, group, label, *, young=None, density=None, radius=None, duration):
    from .scene import load_scene
    sc = load_scene(base)
    r = radius or sc["rod.radius"]
    e = young or sc["rod.young"]
    rho = density or sc["rod.density"]
    lgb0 = sc.derived()["Lgb_m"]
    lgb = scales.gravito_bending_length(r, e, rho)
    h_bar = sc.derived()["H_bar"]
    ov = {"rod.radius": r, "rod.young": e, "rod.density": rho,
          "deploy.height": scales.height_for_h_bar(h_bar, lgb),
          "numerics.dl": sc["numerics.dl"] * lgb / lgb0, "run.duration": duration}
    return Point(group, f"{label} (L_gb = {100 * lgb:.2f} cm)", base, backend, ov)


def rod_belt_points(backend: str = "der", *, full: bool = False, base: str = "belt-meander") -> list[Point]:
    """The belt-scene extremes of issue 10. ``full`` runs the preset duration, else a short run."""
    from .scene import load_scene
    sc = load_scene(base)
    dur = sc["run.duration"] if full else min(2.0, sc["run.duration"])
    lgb = sc.derived()["Lgb_m"]
    v = sc["deploy.speed"]
    pts = []
    for lab, kw in [("E = 0.05 MPa", {"young": 0.05e6}), ("E = 30 MPa", {"young": 30e6}),
                    ("rho = 0.05 g/cm^3", {"density": 50.0}), ("rho = 25 g/cm^3", {"density": 25000.0}),
                    ("r0 = 0.7 mm", {"radius": 0.7e-3}), ("r0 = 6 mm", {"radius": 6e-3})]:
        pts.append(_material_point(base, backend, "material", lab, duration=dur, **kw))
    for hb in (2.0, 121.0):
        pts.append(Point("H_bar", f"H_bar = {hb:g}", base, backend,
                         {"deploy.height": hb * lgb, "run.duration": dur}))
    for eps in (0.001, 0.999):
        pts.append(Point("eps", f"eps = {eps:g}", base, backend,
                         {"belt.speed": scales.belt_speed_for_epsilon(eps, v), "run.duration": dur}))
    for kb in (0.0, 2.0):
        pts.append(Point("kappa_n_bar", f"kappa_n_bar = {kb:g}", base, backend,
                         {"rod.kappa_n": kb / lgb, "run.duration": dur}))
    dt = sc["numerics.dt"]
    for f, lab in ((0.01, "dt = preset/100"), (10.0, "dt = 10 x preset")):
        pts.append(Point("dt", lab, base, backend, {"numerics.dt": dt * f, "run.duration": dur if f > 0.05 else min(dur, 0.2)}))
    for f, lab in ((1 / 40, "dl = L_gb/40"), (1 / 2, "dl = L_gb/2")):
        pts.append(Point("dl", lab, base, backend, {"numerics.dl": f * lgb, "run.duration": dur}))
    return pts


def whip_points(*, full: bool = False, base: str = "whip-crack") -> list[Point]:
    """The whip extremes of issue 10: taper to a tip area 1/20 and 1/100 of the handle's (A = 0.95, 0.99),
    loop speed c near 0 and near 1 (0.01 c0, 0.99 c0; c < 1 is required), and the handle tension of
    case II from 0 to large (1e5 N, 6.6 E pi R0^2 for the leather preset). Without ``full`` the preset is
    shortened (200 segments, 5 ms) to the CI size; ``full`` runs the preset."""
    ov = {} if full else {"whip.n_segments": 200, "run.duration": 0.005}
    pts = []
    for a, lab in ((0.95, "taper: tip area 1/20 (A = 0.95)"), (0.99, "taper: tip area 1/100 (A = 0.99)")):
        pts.append(Point("whip taper", lab, base, "whip", {**ov, "whip.taper": a}))
    for c in (0.01, 0.99):
        pts.append(Point("whip c", f"c = {c:g} c0", base, "whip", {**ov, "whip.loop_speed": c}))
    for t in (0.0, 1e3, 1e5):
        pts.append(Point("whip tension", f"case II, tension = {t:g} N", base, "whip",
                         {**ov, "whip.case": "II", "whip.handle_tension": t}))
    pts.append(Point("whip c", "c = 1 c0 (must be refused: supersonic loop)", base, "whip",
                     {**ov, "whip.loop_speed": 1.0}))
    pts.append(Point("whip taper", "taper A = 1 (must be refused: zero tip area)", base, "whip",
                     {**ov, "whip.taper": 1.0}))
    return pts


def perversion_points(*, full: bool = False, base: str = "perversion") -> list[Point]:
    """The perversion extremes of issue 10: the reported orbit at T = 1e-3 T_c up to (1 - 1e-4) T_c,
    Gamma = 2/3 and 1, A = 0.5 and 2. Without ``full`` the family has 6 orbits (CI size). Points below
    the self-contact limit of the rod must be refused or reported, never silently solved as if the rod
    could pass through itself."""
    ov = {} if full else {"perversion.n_orbits": 6}
    pts = []
    for f in (1e-3, 0.5, 1 - 1e-4):
        pts.append(Point("perversion T", f"T = {f:g} T_c", base, "perversion",
                         {**ov, "perversion.tension_fraction": f, "perversion.contact_limit": False,
                          "perversion.T_stop_fraction": min(f, 0.05)}))
    for g, lab in ((2.0 / 3.0, "2/3"), (1.0, "1")):
        pts.append(Point("perversion Gamma", f"Gamma = {lab}", base, "perversion", {**ov, "perversion.Gamma": g}))
    for a in (0.5, 2.0):
        pts.append(Point("perversion A", f"A = {a:g}", base, "perversion", {**ov, "perversion.A": a}))
    return pts


def stretch_limit(scene) -> float:
    """The largest edge strain [-] a stable run may show: 1 %, plus, for a belt scene, the physical strain
    rho g H / E of the rod hanging under its own weight (solvers.scales.self_weight_strain; 0.4 % for the
    presets' rod, 2.8 % for the paper's L_gb = 1.8 cm rod at H_bar = 28). The invariant bounds the stretch
    in excess of the physical one: a rod that stretches by its own weight is right, not wrong."""
    if scene.kind != "belt":
        return 0.01
    return 0.01 + (scene.derived().get("self_weight_strain") or 0.0)


def check_invariants(scene, summary: dict, out_dir: Path) -> list[str]:
    bad = []
    lim = stretch_limit(scene)
    m = summary.get("metrics", {})
    for k, v in m.items():
        if isinstance(v, float) and not math.isfinite(v):
            bad.append(f"metric {k} is not finite")
    fs = out_dir / "final_state.npz"
    if fs.exists():
        with np.load(fs) as z:
            pos = z["positions"]
            if not np.all(np.isfinite(pos)):
                bad.append("final positions contain NaN/inf")
            elif scene.kind in ("belt", "cantilever") and "max_stretch" not in m and len(pos) > 1:
                lengths = np.linalg.norm(np.diff(pos, axis=0), axis=1)
                if scene.kind == "belt":
                    # the end edges of a belt rod have partial rest lengths (the first one is cut at the
                    # initial state, the nozzle one is being injected): only interior edges are dl long
                    lengths = lengths[1:-1]
                if lengths.size:
                    strain = float(np.max(np.abs(lengths / scene["numerics.dl"] - 1.0)))
                    if strain > lim:
                        bad.append(f"largest edge strain {strain:.3g} > {100 * lim:.3g}% (final state, interior edges)")
    if isinstance(m.get("max_stretch"), (int, float)) and m["max_stretch"] > lim:
        bad.append(f"max_stretch {m['max_stretch']:.3g} > {100 * lim:.3g}%")
    ser = out_dir / "series.npz"
    if ser.exists():
        with np.load(ser) as z:
            for key in ("energy_total", "energy", "energy_J"):
                if key in z.files:
                    e = np.asarray(z[key], dtype=float)
                    if not np.all(np.isfinite(e)):
                        bad.append(f"series {key} contains NaN/inf")
                    elif len(e) > 4:
                        h = len(e) // 2
                        a, b = np.max(np.abs(e[:h])), np.max(np.abs(e[h:]))
                        if b > 10 * a + 1e-12:
                            bad.append(f"{key} grew {b / max(a, 1e-300):.3g}x from the first to the second half")
    if scene.kind == "whip" and isinstance(m.get("energy_drift_rel"), (int, float)) and abs(m["energy_drift_rel"]) > 1e-3:
        bad.append(f"whip energy drift {m['energy_drift_rel']:.3g} > 1e-3")
    drift = m.get("max_invariant_drift", m.get("invariant_drift"))  # the perversion backend: invariant_drift
    if scene.kind == "perversion" and isinstance(drift, (int, float)) and drift > 1e-6:
        bad.append(f"first-integral drift {drift:.3g} > 1e-6")
    return bad


def evaluate(point: Point, out_root: Path) -> Outcome:
    from .cli import run_scene
    from .scene import load_scene
    from .backends import load_backend
    try:
        scene = load_scene(point.scene, point.overrides)
        load_backend(point.backend, scene.kind)
    except ConfigError as exc:
        return Outcome(point, "refused", str(exc))
    # a readable, reproducible folder name (str hash() is salted per process)
    out = out_root / re.sub(r"[^A-Za-z0-9.]+", "_", f"{point.group}-{point.label}").strip("_")
    t0 = time.perf_counter()
    try:
        summ = run_scene(scene, point.backend, out, quiet=True)
    except ConfigError as exc:
        return Outcome(point, "refused", str(exc), time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    if summ["status"] != "ok":
        return Outcome(point, "unstable", f"{summ['status']}: {summ['message']}", wall, summ["metrics"])
    bad = check_invariants(scene, summ, out)
    if bad:
        return Outcome(point, "WRONG", "; ".join(bad), wall, summ["metrics"])
    return Outcome(point, "stable", "invariants hold", wall, summ["metrics"])


def run_matrix(points: list[Point], out_root: Path, progress=None) -> list[Outcome]:
    res = []
    for i, p in enumerate(points):
        if progress:
            progress(i / len(points), p.label)
        res.append(evaluate(p, out_root))
    if progress:
        progress(1.0, "done")
    return res


def matrix_markdown(outcomes: list[Outcome]) -> str:
    lines = ["| group | point | backend | verdict | wall [s] | detail |", "|---|---|---|---|---|---|"]
    for o in outcomes:
        d = o.detail.replace("|", "/").replace("\n", " ")
        lines.append(f"| {o.point.group} | {o.point.label} | {o.point.backend} | {o.verdict} | "
                     f"{o.wall_time_s:.2f} | {d[:300]} |")
    return "\n".join(lines) + "\n"


def write_matrix(outcomes: list[Outcome], out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "stability.md").write_text(matrix_markdown(outcomes))
    from .result import _jsonable
    (out_dir / "stability.json").write_text(json.dumps(_jsonable([
        {"group": o.point.group, "label": o.point.label, "backend": o.point.backend, "scene": o.point.scene,
         "overrides": o.point.overrides, "verdict": o.verdict, "detail": o.detail, "wall_time_s": o.wall_time_s}
        for o in outcomes]), indent=2) + "\n")
