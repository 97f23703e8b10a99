"""The coiling figures at full size with today's DER model: Fig. 3A, Fig. 2C, Fig. 4F and Fig. 5, beside the paper.

    python tools/coiling_figures_full.py spec                 # write the derived specs (SPEC_DIR)
    python tools/coiling_figures_full.py run [--figures 2C,5,4F,3A] [--extra KEY=VALUE ...]
    python tools/coiling_figures_full.py report [--out docs/results/coiling_figures_full.md]

It orchestrates only: the runs are the packaged sweep specs (coilbench/sweeps/), run by ``coilbench sweep`` into
the stores below; the figures are ``coilbench figure`` (coilbench.figures.draw, coilbench.fits). Two specs are
derived from packaged ones and written into SPEC_DIR: ``phase-v-vb-2cm`` (phase-v-vb's hysteresis protocol at the
third speed V3, so that Fig. 3A has both branches at three speeds) and ``static-coil-h15`` (static-coil's grid at
H_bar = 15 only: Fig. 2C is at H_bar = 15; the H_bar 30 and 60 runs serve Fig. 2D). With --extra the runs get
these scene keys too (a model option) and go to stores of their own (suffix from the keys).

Fig. 2C: R_C is measured as the paper's Fig. 2C inset suggests (a top view of the coil, beside a circle of
diameter 2 L_gb): the radius of each turn of the laid coil, by coilbench.figures.coil_turn_radii (the trace past
the first H_bar + 20 L_gb, split where the coiling direction reverses, cut into turns of 2 pi of heading, a
least-squares circle per turn); R_C is the median over the turns, with the quartiles. The report tabulates it
beside ``coil_radius_bar`` (one circle through the whole steady part of the trace).

Seeds and the belt-speed ramp (figures 5-seeds, 5-ramp, 4F-ramp, 2C-ramp; one DER process, about 40 core-minutes):

    python tools/coiling_figures_full.py run --figures 5-seeds        # curvature-onset's grid at seeds 1, 2 (108 runs)
    python tools/coiling_figures_full.py run --figures 5-ramp,4F-ramp,2C-ramp   # 9 x 17 + 5 x 21 + 41 runs
    python tools/coiling_figures_full.py report --figures 5-seeds,5-ramp,4F-ramp,2C-ramp

5-seeds is coilbench/sweeps/curvature-onset-seeds.toml. The ramp figures are hysteresis chains (each run continued
from the previous run's final state) whose down branch is the slow ramp from the straight state: 5-ramp, one
chain per kappa_n_bar of curvature-onset from coilbench/sweeps/curvature-ramp.toml (eps 0-0.2 in steps of 0.025,
100 L_gb each, H_bar 15); 4F-ramp, one per H_bar of onset-h-wide from coilbench/sweeps/meander-ramp.toml (eps
0-0.5 in steps of 0.05, 100 L_gb each); ``spec`` writes these chains into SPEC_DIR. 2C-ramp is
coilbench/sweeps/coiling-full-ramp-2c.toml (kappa_n_bar 0.69 over the whole range, whose last run is the static
coil after the ramp; the straight rod's is Fig. 3A's v = 2 cm/s chain). The report reads their down branches only
(coilbench.figures.draw(..., branch="down")).
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from coilbench.benchmarking import git_head

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "coilbench" / "sweeps"
SPEC_DIR = ROOT / "runs" / "coiling-figures-full" / "specs"
# one store per figure, so that each figure is drawn from its own sweeps only
STORES = {"2C": ROOT / "runs" / "coiling-figures-full.sqlite", "5": ROOT / "runs" / "coiling-full-5-long.sqlite",
          "4F": ROOT / "runs" / "onset-h-wide.sqlite",     # the store docs/results/onset_h_wide_cont.toml names
          "3A": ROOT / "runs" / "coiling-full-3a.sqlite",
          "5-seeds": ROOT / "runs" / "f6-fig5-seeds.sqlite", "5-ramp": ROOT / "runs" / "coiling-ramp-5.sqlite",
          "4F-ramp": ROOT / "runs" / "coiling-ramp-4f.sqlite", "2C-ramp": ROOT / "runs" / "coiling-ramp-2c.sqlite",
          "4F-ramp-fine": ROOT / "runs" / "coiling-ramp-4f-fine.sqlite"}
CONT_SPEC = ROOT / "docs" / "results" / "onset_h_wide_cont.toml"
FIG_DIR = ROOT / "docs" / "figures"
DEFAULT_OUT = ROOT / "docs" / "results" / "coiling_figures_full.md"
V3 = 0.02                  # m/s: Fig. 3A's third speed (the paper's points I, III and IV are at 2.0-2.3 cm/s)
# the ramp's chains: one hysteresis spec per kappa_n_bar of curvature-onset (Fig. 5) and per H_bar of
# onset-h-wide (Fig. 4F), derived from the packaged chains curvature-ramp and meander-ramp by write_specs
RAMP_KAPPAS = tomllib.loads((SWEEPS / "curvature-onset.toml").read_text())["grid"]["kappa_n_bar"]
RAMP_H_BARS = sorted({pt["H_bar"] for pt in tomllib.loads((SWEEPS / "onset-h-wide.toml").read_text())["points"]})
# figure -> (the sweeps it needs, in running order: (spec path, store), the figure's name for coilbench figure)
FIGS = {
    "2C": (["static-coil-h15"], "coil-radius"),
    "5": (["curvature-onset", "curvature-onset-mid"], "curvature"),
    "4F": (["onset-h-wide", str(CONT_SPEC)], "onset-lgb-h"),
    "3A": (["phase-v-vb-2cm", "phase-v-vb"], "phase-v-vb"),
    "5-seeds": (["curvature-onset-seeds"], "curvature"),
    "5-ramp": ([f"curvature-ramp-k{k:g}" for k in RAMP_KAPPAS], "curvature"),
    "4F-ramp": ([f"meander-ramp-h{h:g}" for h in RAMP_H_BARS], "onset-lgb-h"),
    "2C-ramp": (["coiling-full-ramp-2c"], "coil-radius"),
    "4F-ramp-fine": (["meander-ramp-fine-h21"], "onset-lgb-h"),
}
PAPER_FIG3B = [("I", 0.13, "meandering"), ("II", 0.33, "stretched coiling"), ("III", 0.50, "alternating loops"),
               ("IV", 0.70, "translated coiling")]


def _dump(spec: dict, head: str) -> str:
    from coilbench.scene import toml_value
    lines = [f"# {line}" for line in head.splitlines()]
    for table in ("sweep", "set", "grid", "hysteresis"):
        if table not in spec:
            continue
        lines += ["", f"[{table}]"]
        for k, v in spec[table].items():
            key = f'"{k}"' if "." in k else k
            lines.append(f"{key} = {toml_value(v)}")
    return "\n".join(lines) + "\n"


def write_specs() -> list[Path]:
    from coilbench.paths import write_text
    SPEC_DIR.mkdir(parents=True, exist_ok=True)
    out = []
    s = tomllib.loads((SWEEPS / "phase-v-vb.toml").read_text())
    s["sweep"].update(name="phase-v-vb-2cm", description=f"Fig. 3A: phase-v-vb's protocol at v = {100 * V3:g} cm/s")
    s["hysteresis"]["speeds"] = [V3]
    out.append(write_text(SPEC_DIR / "phase-v-vb-2cm.toml", _dump(s, "Written by tools/coiling_figures_full.py spec "
                                                                    "from coilbench/sweeps/phase-v-vb.toml: the third speed.")))
    s = tomllib.loads((SWEEPS / "static-coil.toml").read_text())
    s["sweep"].update(name="static-coil-h15", description="Fig. 2C: static-coil's grid at H_bar = 15")
    s["grid"]["H_bar"] = [15.0]
    out.append(write_text(SPEC_DIR / "static-coil-h15.toml", _dump(s, "Written by tools/coiling_figures_full.py spec "
                                                                      "from coilbench/sweeps/static-coil.toml: H_bar 15.")))
    for template, key, values, tag in (("curvature-ramp", "kappa_n_bar", RAMP_KAPPAS, "k"),
                                       ("meander-ramp", "H_bar", RAMP_H_BARS, "h")):
        for v in values:
            s = tomllib.loads((SWEEPS / f"{template}.toml").read_text())
            name = f"{template}-{tag}{v:g}"
            s["sweep"].update(name=name, description=s["sweep"]["description"] + f" ({key} {v:g})")
            s["set"][key] = float(v)
            out.append(write_text(SPEC_DIR / f"{name}.toml", _dump(s, "Written by tools/coiling_figures_full.py spec "
                                                                  f"from coilbench/sweeps/{template}.toml: {key} {v:g}.")))
    return out


def _spec_path(name: str) -> Path:
    p = Path(name)
    if p.is_absolute():
        return p
    return SPEC_DIR / f"{name}.toml" if (SPEC_DIR / f"{name}.toml").exists() else SWEEPS / f"{name}.toml"


def _suffix(extra: dict) -> str:
    return "" if not extra else "-" + "-".join(f"{k.split('.')[-1]}{v}" for k, v in sorted(extra.items()))


def _stores(extra: dict) -> dict:
    sfx = _suffix(extra)
    return {f: p.with_name(p.stem + sfx + ".sqlite") for f, p in STORES.items()}


def _with_extra(spec: Path, extra: dict) -> Path:
    """The spec with extra scene keys in [set] and a name suffix, written beside the derived specs."""
    if not extra:
        return spec
    from coilbench.paths import write_text
    text = spec.read_text()
    s = tomllib.loads(text)
    s["sweep"]["name"] += _suffix(extra)
    s["set"] = dict(s.get("set", {}), **extra)
    body = _dump(s, f"Written by tools/coiling_figures_full.py run --extra: {spec.name} with {extra}.")
    for pt in s.get("points", []):
        body += "\n[[points]]\n" + "\n".join(f'"{k}" = ' + json.dumps(v) if "." in k else f"{k} = {json.dumps(v)}"
                                             for k, v in pt.items()) + "\n"
    return write_text(SPEC_DIR / f"{s['sweep']['name']}.toml", body)


def _cont_spec(store: Path) -> Path | None:
    """docs/results/onset_h_wide_cont.toml with each run.initial_state pointing at the run folder of the same
    onset-h-wide point in ``store`` (folders are named by point index and parameter hash, and the hash changes
    with coilbench's parameter set); None when a point it continues did not finish."""
    import re
    from coilbench.paths import write_text
    from coilbench.sweep.store import ResultStore
    st = ResultStore(store, create=False)
    try:
        dirs = {r["idx"]: r["out_dir"] for r in st.rows("onset-h-wide", status=("ok",))}
    finally:
        st.close()
    missing = []

    def repl(m):
        i = int(m.group(1))
        if i not in dirs:
            missing.append(i)
            return m.group(0)
        return str(Path(dirs[i]).resolve().relative_to(ROOT)) + "/final_state.npz"
    text = re.sub(r"runs/onset-h-wide-runs/onset-h-wide/(\d{5})-[0-9a-f]+/final_state\.npz", repl, CONT_SPEC.read_text())
    if missing:
        print(f"onset-h-wide-cont: points {missing} of onset-h-wide did not finish: not continued", flush=True)
        return None
    return write_text(SPEC_DIR / "onset-h-wide-cont.toml",
                      f"# Written by tools/coiling_figures_full.py from {CONT_SPEC.relative_to(ROOT)}: this store's folders.\n" + text)


def run(figs: list[str], extra: dict) -> None:
    exe = Path(sys.executable).with_name("coilbench")
    stores = _stores(extra)
    for f in figs:
        store = f
        for name in FIGS[f][0]:
            if name == str(CONT_SPEC):
                name = _cont_spec(stores[store])
                if name is None:
                    continue
            spec = _with_extra(_spec_path(str(name)), extra)
            cmd = ["nice", "-n", "5", str(exe), "sweep", str(spec), "--workers", "0", "--store", str(stores[store]), "-q"]
            print(" ".join(cmd), flush=True)
            with _timed(stores[store], tomllib.loads(spec.read_text())["sweep"]["name"]):
                subprocess.run(cmd, check=False, cwd=ROOT)


def _timing_path(store: Path) -> Path:
    return store.with_name(store.stem + "-timing.json")


@contextmanager
def _timed(store: Path, sweep: str):
    """Append the wall and CPU time [s] of one sweep invocation (the child process: user + system) and the runs
    it finished to STORE-timing.json, which the report sums per sweep."""
    import datetime
    import resource
    from coilbench.paths import write_json

    def finished() -> int:
        if not store.exists():
            return 0
        from coilbench.sweep.store import FINISHED, ResultStore
        st = ResultStore(store, create=False)
        try:
            return sum(n for s, n in st.counts().get(sweep, {}).items() if s in FINISHED)
        finally:
            st.close()
    n0, t0 = finished(), time.perf_counter()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        yield
    finally:
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        rec = {"sweep": sweep, "started": started, "wall_s": time.perf_counter() - t0,
               "cpu_s": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), "runs_finished": finished() - n0}
        f = _timing_path(store)
        recs = json.loads(f.read_text()) if f.exists() else []
        write_json(f, recs + [rec])


def _ok_rows(store: Path) -> list[dict]:
    """The finished ('ok') runs of a store, [] when it does not exist."""
    from coilbench.sweep.store import ResultStore
    if not store.exists():
        return []
    with ResultStore(store, create=False) as st:
        return st.rows(status=("ok",))


# ------------------------------------------------------------------------------------------------ Fig. 2C

def fig2c_table(store: Path) -> tuple[list[list], dict]:
    from solvers import closed_forms
    from coilbench.compare import load_run
    from coilbench.figures import COIL_STARTUP_BAR, FIG2C_H_BAR, coil_turn_radii
    rows = [r for r in _ok_rows(store) if r["sweep"].startswith("static-coil")
            and abs(r["derived"]["H_bar"] - FIG2C_H_BAR) < 0.5]
    out, summary = [], {}
    for r in sorted(rows, key=lambda r: r["derived"]["kappa_n_bar"]):
        d = r["derived"]
        run = load_run(r["backend"], Path(r["out_dir"]))
        radii = coil_turn_radii(run.trace, d["Lgb_m"], d["H_bar"] + COIL_STARTUP_BAR)
        k = d["kappa_n_bar"] or 0.0
        eq3 = float(closed_forms.coil_radius_eq3(k)[0])
        med = float(np.median(radii)) if radii else None
        q = np.percentile(radii, [25, 75]) if radii else (None, None)
        out.append([k, (1 / k) if k else math.inf, r["metrics"].get("pattern"), len(radii), med, q[0], q[1],
                    r["metrics"].get("coil_radius_bar"), eq3, None if med is None else med / eq3 - 1])
        summary[k] = {"R_C_turns": med, "coil_radius_bar": r["metrics"].get("coil_radius_bar"), "eq3": eq3,
                      "turns": len(radii)}
    return out, summary


# ------------------------------------------------------------------------------------------------ Fig. 3A

def phase_runs(store: Path) -> tuple[list[dict], list[str]]:
    """The 'ok' runs the Fig. 3A figure draws (coilbench.figures.phase_sweep_runs) and its notes."""
    from coilbench.figures import phase_sweep_runs
    from coilbench.sweep.store import ResultStore
    if not store.exists():
        return [], []
    st = ResultStore(store, create=False)
    try:
        rows = st.rows(status=("ok",))
    finally:
        st.close()
    return phase_sweep_runs(rows)


def fig3b_states(pts: list[dict]) -> list[list]:
    """The state at the paper's Fig. 3B eps of each hysteresis branch and speed: the run of the chain nearest that
    eps (runs are v/20 apart in vb, so within 0.025 in eps)."""
    from coilbench.figures import _metric
    out = []
    for lab, eps, paper in PAPER_FIG3B:
        for v in sorted({r["params"]["deploy.speed"] for r in pts}):
            for d in ("up", "down"):
                grp = [r for r in pts if r["params"]["deploy.speed"] == v and r["direction"] == d]
                if not grp:
                    continue
                near = min(grp, key=lambda r: abs(r["derived"]["epsilon"] - eps))
                got = _metric(near, "pattern")
                out.append([lab, eps, paper, 100 * v, d, near["derived"]["epsilon"], got,
                            "yes" if got == paper else "no"])
    return out


# the eps each pattern has in the paper (Fig. 3B points; straight at eps = 0, static coiling at eps = 1): a
# boundary between two patterns lies between their eps
PAPER_EPS = {"straight": 0.0, **{p: e for _, e, p in PAPER_FIG3B}, "static coiling": 1.0}


def _boundaries(grp: list[dict]) -> dict:
    from coilbench.figures import _metric
    from coilbench.fits import phase_boundaries
    return {(b.lower, b.upper): b for b in phase_boundaries([r["derived"]["epsilon"] for r in grp],
                                                           [_metric(r, "pattern") for r in grp])}


def fig3a_boundaries(pts: list[dict]) -> list[list]:
    """Per speed (and pooled over the speeds) and boundary: eps_b and the slope vb/v = 1 - eps_b of each branch
    (coilbench.fits.phase_boundaries: midpoint and half the gap between the two patterns' runs, or half their
    overlap), the hysteresis width eps_b(down) - eps_b(up) and the bracket the paper's Fig. 3B points give."""
    def cell(b):
        if b is None:
            return "-", "-"
        return (f"{b.eps:.3f} ± {b.half_width:.3f}" + (" (overlap)" if b.overlap else ""), f"{1 - b.eps:.3f}")
    out = []
    speeds = sorted({r["params"]["deploy.speed"] for r in pts})
    for v in [None] + speeds:
        sel = [r for r in pts if v is None or r["params"]["deploy.speed"] == v]
        up = _boundaries([r for r in sel if r["direction"] == "up"])
        down = _boundaries([r for r in sel if r["direction"] == "down"])
        order = list(dict.fromkeys(sorted(list(up) + list(down), key=lambda k: PAPER_EPS.get(k[0], 2.0))))
        for pair in order:
            u, d = up.get(pair), down.get(pair)
            lo, hi = PAPER_EPS.get(pair[0]), PAPER_EPS.get(pair[1])
            paper = "-" if lo is None or hi is None else f"{lo:.2f}-{hi:.2f} (vb/v {1 - hi:.2f}-{1 - lo:.2f})"
            width = "-" if u is None or d is None else f"{d.eps - u.eps:+.3f} ± {u.half_width + d.half_width:.3f}"
            inside = " / ".join("-" if b is None or lo is None or hi is None else
                                "yes" if lo <= b.eps <= hi else "no" for b in (u, d))
            out.append(["pooled" if v is None else f"{100 * v:g}", f"{pair[0]} | {pair[1]}", *cell(u), *cell(d),
                        width, paper, inside])
    return out


def fig3a_ranges(pts: list[dict]) -> list[list]:
    """Per pattern and branch: the eps range over which the branch's runs carry it, per speed and pooled
    ('min-max (runs)'); the hysteresis of a state is the difference of its ranges on the two branches."""
    from coilbench.figures import _metric
    from coilbench.fits import PATTERN_ORDER
    speeds = sorted({r["params"]["deploy.speed"] for r in pts})
    labs = {id(r): _metric(r, "pattern") for r in pts}
    present = [p for p in PATTERN_ORDER + ("other",) if p in labs.values()]

    def rng(grp):
        e = sorted(r["derived"]["epsilon"] for r in grp)
        return f"{e[0]:.2f}-{e[-1]:.2f} ({len(e)})" if e else "-"
    out = []
    for p in present:
        for d in ("up", "down"):
            g = [r for r in pts if labs[id(r)] == p and r["direction"] == d]
            out.append([p, d] + [rng([r for r in g if r["params"]["deploy.speed"] == v]) for v in speeds] + [rng(g)])
    return out


def fig3a_lines(pts: list[dict]) -> list[list]:
    """Per branch and boundary, the line vb_b = k v + c through the per-speed boundary points
    (coilbench.fits.boundary_lines): k (the slope, 1 - eps_b) and c (0 for a line through the origin)."""
    from coilbench.figures import _metric
    from coilbench.fits import FitStatus, boundary_lines
    out = []
    for d in ("up", "down"):
        grp = [r for r in pts if r["direction"] == d]
        if not grp:
            continue
        lines = boundary_lines([r["params"]["deploy.speed"] for r in grp], [r["params"]["belt.speed"] for r in grp],
                               [_metric(r, "pattern") for r in grp])
        for (lo, hi), fr in sorted(lines.items(), key=lambda kv: (PAPER_EPS.get(kv[0][0], 2.0),
                                                                  PAPER_EPS.get(kv[0][1], 2.0))):
            if fr.status is FitStatus.OK:
                out.append([d, f"{lo} | {hi}", fr.n, f"{fr['k']:.3f} ± {fr.stderr['k']:.3f}",
                            f"{100 * fr['c']:.3f} ± {100 * fr.stderr['c']:.3f}"])
            else:
                out.append([d, f"{lo} | {hi}", fr.n, f"- ({fr.message.split(': ', 1)[-1]})", "-"])
    return out


def protocol_cost(store: Path, pts: list[dict]) -> list[list]:
    """Per sweep: runs, simulated time [s], steps, the sum of the runs' wall times [s] (from the store) and ms per
    step; and the wall and CPU time [s] of the sweep invocations that `run` recorded (STORE-timing.json).
    (A chained run continues the previous run's clock and step count: its own part is run.duration, at dt.)"""
    f = _timing_path(store)
    recs = json.loads(f.read_text()) if f.exists() else []
    out = []
    for sw in sorted({r["sweep"] for r in pts}):
        g = [r for r in pts if r["sweep"] == sw]
        wall = sum(r["wall_time_s"] or 0.0 for r in g)
        sim = sum(r["params"]["run.duration"] for r in g)
        steps = sum(round(r["params"]["run.duration"] / r["params"]["numerics.dt"]) for r in g)
        mine = [x for x in recs if x["sweep"] == sw]
        out.append([sw, len(g), f"{sim:.0f}", steps, f"{wall:.0f}",
                    f"{1e3 * wall / steps:.3f}" if steps else "-",
                    f"{sum(x['wall_s'] for x in mine):.0f}" if mine else "not recorded",
                    f"{sum(x['cpu_s'] for x in mine):.0f}" if mine else "not recorded",
                    sum(x["runs_finished"] for x in mine) if mine else "-"])
    return out


def fig5_states(rows: list[dict], axis: str = "kappa_n_bar") -> tuple[list, list[str]]:
    """The Fig. 5 (or 4F) runs per kappa_n_bar (or ``axis`` = "H_bar") and eps: rows (axis value, eps values,
    [cell per eps]), each cell the state of each run there (seed > 0 tagged): 'meandering A, lambda' when the
    figure can use it (a regular meander, coilbench.figures.meander_groups), else the label and why it is left
    out; and per eps the axis values where the model lays a usable meander."""
    from collections import defaultdict
    from coilbench.figures import _metric, _num, _regularity
    cells, usable = defaultdict(list), defaultdict(list)
    for r in sorted(rows, key=lambda r: r["params"].get("run.seed") or 0):
        k, e = round(r["derived"][axis] or 0.0, 3), round(r["derived"]["epsilon"], 4)
        if e <= 0:
            continue
        seed = r["params"].get("run.seed") or 0
        pat = _metric(r, "pattern")
        tag = f" (seed {seed})" if seed else ""
        if pat == "meandering":
            reg = _regularity(r)
            if reg is None or reg["regular"]:
                cells[k, e].append(f"meandering, A {_num(r, 'amplitude_bar'):.2f}, λ {_num(r, 'wavelength_bar'):.2f}{tag}")
                usable[e].append(k)
                continue
            cells[k, e].append(f"meandering, irregular: {reg['reason']}{tag}")
        else:
            n, gap = _num(r, "loop_count"), _num(r, "straight_gap_bar")
            loops = f" ({n:.0f} loops, straight {gap:.0f} L_gb between them)" if n and gap else ""
            cells[k, e].append(f"{pat}{loops}{tag}")
    eps = sorted({e for _, e in cells})
    out = [(k, eps, ["; ".join(cells.get((k, e), [])) for e in eps]) for k in sorted({k for k, _ in cells})]
    ranges = [f"eps {e:g}: usable meanders at {axis} " + (", ".join(f"{k:g}" for k in sorted(set(usable[e])))
                                                         or "none") for e in eps]
    return out, ranges


FIG5_PROTOCOL = (
    "\nProtocol: the sweeps curvature-onset (eps 0.05, 0.075, 0.1, 0.125) and curvature-onset-mid (eps 0.0625, "
    "0.0875), kappa_n_bar 0-0.5, H_bar 15, v 2 cm/s, dl 10 mm, dt 10 ms, seed 0, 540 s per run (327 L_gb of trace). "
    "Near onset the meander grows slowly and beats before it is steady (about 100 L_gb at eps 0.05), so the runs "
    "are long enough for the analysed window, the last 70 % of the trace, to start past that. At 90 s (53 L_gb; "
    "the 27 runs of runs/coiling-full-5.sqlite) 7 of the 9 eps 0.05 runs were still straight with a meander "
    "starting at the end of the trace, 4 of the 9 eps 0.1 runs were still beating or had laid a loop, and the 8 "
    "curved rods at eps 0.2 laid straight + loops: 'other', 9 meanders in all. The eps stay below 0.15 because "
    "the curved rods lay the straight + isolated loops state of both models (docs/results/pattern_selection.md; "
    "the classifier labels it 'stretched coiling': loops tens of L_gb apart) at eps 0.2, and at kappa_n_bar "
    "0.1-0.2 already from eps 0.1 (the table below); it is not a meander and is left out. A0 and "
    "lambda_0 are therefore extrapolations from eps 0.05-0.125 to eps = 0, as the paper's are from its own range.\n")


def fig5_checks(rows: list[dict]) -> list[str]:
    """Two checks of the Fig. 5 fit: B1, B2, kappa_c, lambda_0(0) refitted (coilbench.figures.onset_table,
    coilbench.fits) from the runs at the eps values where every kappa_n_bar of the store lays a regular meander
    (the fit does not come from the curvatures' different eps ranges); and how much lambda_0 and A0 fall from
    kappa_n_bar 0 to the largest, beside the paper's Eq. 7."""
    from coilbench import fits
    from coilbench.figures import meander_groups, onset_table
    groups = meander_groups(rows)
    if not groups:
        return []
    common = set.intersection(*({round(e, 4) for e, _, _ in g} for g in groups.values()))
    sub = [r for r in rows if round(r["derived"]["epsilon"], 4) in common]
    table = onset_table(sub)
    ks = sorted(table)
    fr = fits.fit_curvature_threshold([k[2] for k in ks], [table[k]["lambda"]["lambda0"] for k in ks])
    head = (f"Refitted from the eps where every kappa_n_bar meanders ({', '.join(f'{e:g}' for e in sorted(common))}; "
            f"{len(ks)} kappa_n_bar values): ")
    out = [head + (fr.message if fr.status is not fits.FitStatus.OK else
                   ", ".join(fr.text(n) for n in ("B1", "B2", "kappa_c", "lambda0_0")) + f" (rms {fr.rms:.3f})")]
    # how much lambda_0 and A0 fall over the curvatures, beside the paper's Eq. 7 (and A0 = lambda_0 / C2)
    full = onset_table(rows)
    k0, k1 = min(full), max(full)
    if k0[2] == 0.0 and k1[2] > 0.0:
        kn = k1[2]
        b1, b2, kc = fits.PAPER["B1@15"][0], fits.PAPER["B2@15"][0], fits.PAPER["kappa_c@15"][0]
        paper0 = b2 - b1 ** 2 * kc   # lambda_0(0) of Eq. 8
        paper1 = paper0 if kn < kc else b2 - b1 ** 2 * kn
        c2 = fits.PAPER["C2"][0]
        for q, name, scale, how in (("lambda0", "lambda", 1.0, "Eq. 7"), ("A0", "A0", c2, f"Eq. 7 over C2 = {c2:g}")):
            v0, v1 = full[k0][name][q], full[k1][name][q]
            out.append(f"{q} from kappa_n_bar 0 to {kn:g}: {v0:.3f} -> {v1:.3f} ({100 * (v1 / v0 - 1):+.1f} %); "
                       f"paper ({how}): {paper0 / scale:.2f} -> {paper1 / scale:.2f} ({100 * (paper1 / paper0 - 1):+.1f} %)")
    return out


def fig5_beside(numbers: dict) -> list[list]:
    """The curvature figure's fitted B1, B2, kappa_c and lambda_0(0) at H_bar 15, beside the paper's, with the
    number of lambda_0 points (kappa_n_bar values) each fit used."""
    from coilbench.fits import PAPER
    lab = next((k[:-len(": B1")] for k in numbers if k.endswith("H̄=15: B1")), None)
    if lab is None:
        return []
    pts = numbers.get(f"{lab}: rms residual of lambda_0 fit", "")
    n = pts[pts.find("(") + 1:pts.find(" points")] if "points" in pts else "-"
    def sigmas(got: str, ref: float, ref_err: float) -> str:
        v, e = (float(x) for x in got.split(" ± "))
        return f"{(v - ref) / math.hypot(e, ref_err):+.0f}"
    out = []
    for q, key, name in (("B1", "B1@15", "B1"), ("B2", "B2@15", "B2"), ("kappa_c", "kappa_c@15", "kappa_c")):
        got = numbers[f"{lab}: {name}"].split("= ")[-1]
        out.append([q, f"{PAPER[key][0]:g} ± {PAPER[key][1]:g}", got, sigmas(got, *PAPER[key]), n])
    l00 = PAPER["B2@15"][0] - PAPER["B1@15"][0] ** 2 * PAPER["kappa_c@15"][0]
    l0d = PAPER["D1"][0] * math.log(15.0) + PAPER["beta"][0]
    out.append(["lambda_0(kappa_n = 0)", f"{l00:.2f} (Eq. 8 with the paper's B1, B2, kappa_c; {l0d:.2f} from D1, beta)",
                numbers[f"{lab}: lambda0_0"].split("= ")[-1], "-", n])
    if f"{lab}: kappa_c from A0" in numbers:
        out.append(["kappa_c from the A0 hinge", "(A0 = lambda_0 / C2: the same kappa_c)",
                    numbers[f"{lab}: kappa_c from A0"].split("= ")[-1], "-", n])
    return out


# ------------------------------------------------------------------------------------------------ seeds and ramp

def _branch(rows: list[dict], direction: str) -> list[dict]:
    """The runs of one branch of the hysteresis chains ('down': the belt-speed ramp from the straight state)."""
    return [r for r in rows if r.get("direction") == direction]


def _twisted_turns(rows: list[dict]) -> dict[str, float]:
    """Chains whose turning run (the last run of the up branch, at the smallest eps: the state the ramp from
    straight starts from) ends with more than pi of twist at the heel (metric heel_twist_final_rad, rad): the
    loops of the up branch left twist in the suspended rod, so that ramp does not start from the twist-free
    straight state. sweep name -> that twist [rad]."""
    out = {}
    for sw in {r["sweep"] for r in rows}:
        up = [r for r in rows if r["sweep"] == sw and r.get("direction") == "up"]
        if up:
            turn = max(up, key=lambda r: r["chain_pos"])
            tw = turn["metrics"].get("heel_twist_final_rad")
            if tw is not None and abs(tw) > math.pi:
                out[sw] = float(tw)
    return out


def _seed(rows: list[dict], seed: int) -> list[dict]:
    return [r for r in rows if (r["params"].get("run.seed") or 0) == seed]


def _eps_window(rows: list[dict], lo: float, hi: float) -> list[dict]:
    return [r for r in rows if lo - 1e-9 <= r["derived"]["epsilon"] <= hi + 1e-9]


def curvature_summary(rows: list[dict]) -> dict:
    """B1, B2, kappa_c, lambda_0(0) (value, error) of Eqs. 7-8 through the lambda_0 of each kappa_n_bar
    (coilbench.figures.onset_table, coilbench.fits.fit_curvature_threshold, as the curvature figure), the number of
    kappa_n_bar values with a lambda_0, and lambda_0 at the smallest and largest of them; {} without a fit."""
    from coilbench import fits
    from coilbench.figures import onset_table
    table = onset_table(rows)
    ks = sorted(table)
    if not ks:
        return {}
    out = {"n_kappa": len(ks), "lambda0_ends": (ks[0][2], table[ks[0]]["lambda"]["lambda0"],
                                                ks[-1][2], table[ks[-1]]["lambda"]["lambda0"])}
    fr = fits.fit_curvature_threshold([k[2] for k in ks], [table[k]["lambda"]["lambda0"] for k in ks])
    if fr.status is fits.FitStatus.OK:
        out.update({q: (fr[q], fr.stderr[q]) for q in ("B1", "B2", "kappa_c", "lambda0_0")}, rms=fr.rms)
    else:
        out["message"] = fr.message
    return out


def onset_summary(rows: list[dict]) -> dict:
    """lambda_0 and A0 (value, error) per H_bar of the straight rods (onset_table) and D1, beta of Eq. 6 through
    the H_bar > 8 ones (coilbench.fits.fit_onset_wavelength, as the onset-lgb-h figure)."""
    from coilbench import fits
    from coilbench.figures import onset_table
    table = {k: v for k, v in onset_table(rows).items() if k[2] == 0.0}
    out = {"lambda0": {k[1]: (v["lambda"]["lambda0"], v["lambda"].stderr["lambda0"]) for k, v in table.items()},
           "A0": {k[1]: (v["A0"]["A0"], v["A0"].stderr["A0"]) for k, v in table.items()}}
    hs = np.array(sorted(h for h in out["lambda0"] if h > 8))
    fr = fits.fit_onset_wavelength(hs, [out["lambda0"][h][0] for h in hs]) if hs.size else None
    if fr is not None and fr.status is fits.FitStatus.OK:
        out.update(D1=(fr["D1"], fr.stderr["D1"]), beta=(fr["beta"], fr.stderr["beta"]), n_h=int(hs.size))
    return out


def _pm(v: tuple | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"


def _spread(vals: list[tuple]) -> str:
    """Mean ± sample standard deviation of the values of several seeds."""
    x = np.array([v[0] for v in vals if v is not None])
    return "-" if x.size < 2 else f"{x.mean():.3f} ± {x.std(ddof=1):.3f} ({x.size} seeds)"


def _closer(paper: float, presets: tuple | None, ramp: tuple | None) -> str:
    """Which protocol's value is nearer the paper's ('neither' when their misses differ by less than the two
    values' errors combined), and by how much each misses it (presets' start / ramp)."""
    if presets is None or ramp is None:
        return "-"
    dp, dr = presets[0] - paper, ramp[0] - paper
    if abs(abs(dp) - abs(dr)) <= math.hypot(presets[1], ramp[1]):
        who = "neither (within errors)"
    else:
        who = "ramp" if abs(dr) < abs(dp) else "presets' start"
    return f"{who}: off by {dp:+.3f} / {dr:+.3f}"


def _within(paper: float, paper_err: float, got: tuple | None, sigmas: float = 2.0) -> str:
    """'yes' if got (value, error) is within ``sigmas`` of the paper's value, both errors combined."""
    if got is None:
        return "-"
    return "yes" if abs(got[0] - paper) <= sigmas * math.hypot(paper_err, got[1]) else "no"


def _drop(s: dict) -> str:
    if "lambda0_ends" not in s:
        return "-"
    k0, l0, k1, l1 = s["lambda0_ends"]
    return f"{100 * (l1 / l0 - 1):+.1f} % ({k0:g} to {k1:g})"


CURV_QUANTITIES = (("B1", "B1@15"), ("B2", "B2@15"), ("kappa_c", "kappa_c@15"), ("lambda0_0", None))


def _paper_curv(q: str, key: str | None) -> str:
    from coilbench.fits import PAPER
    if key is not None:
        return f"{PAPER[key][0]:g} ± {PAPER[key][1]:g}"
    l00 = PAPER["B2@15"][0] - PAPER["B1@15"][0] ** 2 * PAPER["kappa_c@15"][0]
    return f"{l00:.2f} (Eq. 8)"


def fig5_seeds_section(stores: dict, sfx: str) -> list[str]:
    """Fig. 5 at seeds 0 (the Fig. 5 store), 1 and 2 (the seeds store): per seed B1, B2, kappa_c, lambda_0(0),
    the seed spread, and one fit through all three seeds' runs (each run a point of the eps fits)."""
    from coilbench.benchmarking import markdown_table
    rows0, rows12 = _ok_rows(stores["5"]), _ok_rows(stores["5-seeds"])
    if not rows12:
        return [f"store {stores['5-seeds'].name} missing or empty: not run\n"]
    per = {0: rows0, 1: _seed(rows12, 1), 2: _seed(rows12, 2)}
    per = {s: r for s, r in per.items() if r}
    summ = {s: curvature_summary(r) for s, r in per.items()}
    pooled = curvature_summary([r for g in per.values() for r in g])
    seeds = sorted(summ)
    tab = []
    for q, key in CURV_QUANTITIES:
        tab.append([q, _paper_curv(q, key)] + [_pm(summ[s].get(q)) for s in seeds]
                   + [_spread([summ[s].get(q) for s in seeds]), _pm(pooled.get(q))])
    tab.append(["lambda_0 from the smallest to the largest kappa_n_bar", "-9.1 % (Eq. 7, 0 to 0.5)"]
               + [_drop(summ[s]) for s in seeds] + ["-", _drop(pooled)])
    tab.append(["kappa_n_bar values with a lambda_0 (runs used)", "-"]
               + [f"{summ[s].get('n_kappa', 0)} ({len(per[s])} runs)" for s in seeds] + ["-", str(pooled.get("n_kappa", 0))])
    L = ["Protocol: curvature-onset and curvature-onset-mid (the Fig. 5 section below: H_bar 15, v 2 cm/s, eps "
         "0.05-0.125, kappa_n_bar 0-0.5, 540 s per run, the presets' start) with run.seed 1 and 2 "
         "(coilbench/sweeps/curvature-onset-seeds.toml, store `" + str(stores["5-seeds"].relative_to(ROOT)) + "`); "
         "seed 0 is the Fig. 5 section's store. Errors: 1 sigma of each hinge fit; seed spread: mean ± sample "
         "standard deviation of the per-seed values; pooled: one fit through the three seeds' runs.\n",
         markdown_table(["quantity", "paper (H_bar 15)"] + [f"seed {s}" for s in seeds]
                        + ["seed spread", "pooled fit"], tab)]
    for s in (1, 2):
        if s in per:
            res = _draw("5-seeds", stores["5-seeds"], f"{sfx}_seed{s}", seed=s)
            for n in res["notes"]:
                L.append(f"- seed {s}: {n}")
            if res["png"]:
                L.append(f"\n![5 seed {s}](../figures/{res['png'].name})\n")
    rows, ranges = fig5_states(rows12)
    if rows:
        L.append("\nState of each run of seeds 1 and 2 (as in the Fig. 5 section's table):\n")
        L.append(markdown_table(["kappa_n_bar"] + [f"eps {e:g}" for e in rows[0][1]], [[k] + v for k, _, v in rows]))
        L += ["", *(f"- {t}" for t in ranges)]
    return L


RAMP_PROTOCOL_5 = (
    "Protocol (coilbench/sweeps/curvature-ramp.toml, one chain per kappa_n_bar of curvature-onset, written by "
    "`tools/coiling_figures_full.py spec`): the hysteresis protocol at H_bar 15, v = 2 cm/s, dl 10 mm, dt 10 ms, "
    "seed 0, vb stepped by v/40 between 0.8 v and v, 100 L_gb (165 s) per run, each run continued from the previous "
    "run's final state. The chain starts from the presets' start at eps 0.2, steps eps down to 0 (the rod lays "
    "straight; the 'up' branch), then back up in steps of 0.025 (the 'down' branch: the slow ramp from the straight "
    "state, half the rate of the ramp of docs/results/pattern_selection.md). The figure and the tables read the "
    "down branch only; each run is measured over its own 100 L_gb (A, λ over the last 70 %).")
RAMP_PROTOCOL_4F = (
    "Protocol (coilbench/sweeps/meander-ramp.toml, one chain per H_bar of onset-h-wide): selection-ramp-h33's "
    "protocol (v = 2 cm/s, vb stepped by v/20, 100 L_gb per run, each run continued from the last, dl 10 mm, dt "
    "10 ms, seed 0) between vb = 0.5 v and v: from the presets' start at eps 0.5 down to eps 0 (straight), then the "
    "down branch, the ramp from straight, eps 0.05-0.5 in steps of 0.05 (read here).")


def fig5_ramp_section(stores: dict, sfx: str) -> list[str]:
    from coilbench.benchmarking import markdown_table
    rows = _ok_rows(stores["5-ramp"])
    down = _branch(rows, "down")
    if not down:
        return [f"store {stores['5-ramp'].name} missing or without a down branch: not run\n"]
    res = _draw("5-ramp", stores["5-ramp"], sfx, branch="down")
    presets = {s: curvature_summary(r) for s, r in ((0, _ok_rows(stores["5"])),
                                                    *((s, _seed(_ok_rows(stores["5-seeds"]), s)) for s in (1, 2)))}
    presets = {s: v for s, v in presets.items() if v}
    ramp, ramp_w = curvature_summary(down), curvature_summary(_eps_window(down, 0.05, 0.125))
    twisted = _twisted_turns(rows)
    ramp_t = curvature_summary([r for r in down if r["sweep"] not in twisted])
    from coilbench.fits import PAPER
    l00 = PAPER["B2@15"][0] - PAPER["B1@15"][0] ** 2 * PAPER["kappa_c@15"][0]
    tab = []
    for q, key in CURV_QUANTITIES:
        ref = PAPER[key][0] if key else l00
        tab.append([q, _paper_curv(q, key), _pm(presets.get(0, {}).get(q)),
                    _spread([v.get(q) for v in presets.values()]), _pm(ramp.get(q)), _pm(ramp_w.get(q)),
                    _pm(ramp_t.get(q)), _closer(ref, presets.get(0, {}).get(q), ramp.get(q)),
                    _closer(ref, presets.get(0, {}).get(q), ramp_t.get(q))])
    tab.append(["lambda_0 from the smallest to the largest kappa_n_bar", "-9.1 % (Eq. 7, 0 to 0.5)",
                _drop(presets.get(0, {})), "-", _drop(ramp), _drop(ramp_w), _drop(ramp_t), "-", "-"])
    tab.append(["kappa_n_bar values with a lambda_0", "-", str(presets.get(0, {}).get("n_kappa", "-")), "-",
                str(ramp.get("n_kappa", 0)), str(ramp_w.get("n_kappa", 0)), str(ramp_t.get("n_kappa", 0)), "-", "-"])
    L = [RAMP_PROTOCOL_5 + "\n",
         "Beside the paper and the presets' start (errors: 1 sigma of the hinge fit; 'presets' start, seeds 0-2': "
         "mean ± sample standard deviation over the seeds, the section above; 'ramp, eps 0.05-0.125': the ramp's "
         "runs on the presets' start's eps window only; 'ramp, twist-free turns': without the chains whose turning "
         "run at eps 0 holds more than pi of twist at the heel, left there by the up branch's loops, so that their "
         "ramp does not start from the twist-free straight state" + (": " + ", ".join(
             f"{sw} ({tw:+.1f} rad)" for sw, tw in sorted(twisted.items())) if twisted else ": none") + "; "
         "'closer': presets' start (seed 0) against the ramp, all eps / twist-free turns):\n",
         markdown_table(["quantity", "paper (H_bar 15)", "presets' start, seed 0", "presets' start, seeds 0-2",
                         "ramp from straight (all eps)", "ramp, eps 0.05-0.125", "ramp, twist-free turns",
                         "closer to the paper (all)", "closer to the paper (twist-free)"], tab), ""]
    if res["numbers"]:
        L.append(markdown_table(["quantity (figure)", "ramp from straight"], [[k, v] for k, v in res["numbers"].items()]))
    L += [f"- {n}" for n in res["notes"]]
    L += ["", *(f"- {t}" for t in fig5_checks(down))]
    st, ranges = fig5_states(down)
    if st:
        L.append("\nState of each run of the down branch (the ramp from straight; cells as in the Fig. 5 table):\n")
        L.append(markdown_table(["kappa_n_bar"] + [f"eps {e:g}" for e in st[0][1]], [[k] + v for k, _, v in st]))
        L += ["", *(f"- {t}" for t in ranges), "", _onsets(st, "kappa_n_bar")]
    up, _ = fig5_states(_branch(rows, "up"))
    if up:
        L.append("\nThe up branch for comparison (the presets' start at eps 0.2, then eps lowered by 0.025 per 100 "
                 "L_gb; not used by the figure):\n")
        L.append(markdown_table(["kappa_n_bar"] + [f"eps {e:g}" for e in up[0][1]], [[k] + v for k, _, v in up]))
    if res["png"]:
        L.append(f"\n![5 ramp](../figures/{res['png'].name})\n")
    return L


def _onsets(states: list, axis: str) -> str:
    """Onset along the ramp: per axis value, the smallest eps whose run is a usable meander (fig5_states' cells),
    and whether every larger eps of the branch is one too."""
    parts = []
    for k, eps, cells in states:
        use = [c.startswith("meandering, A") for c in cells]
        if not any(use):
            parts.append(f"{k:g}: none")
            continue
        i = use.index(True)
        parts.append(f"{k:g}: eps {eps[i]:g}" + ("" if all(use[i:]) else " (not every larger eps)"))
    return (f"Onset along the ramp (the smallest eps with a usable meander), per {axis}: " + "; ".join(parts)
            + ". The runs are 100 L_gb each, so an onset is the eps at which the meander has grown within the "
            "ramp's dwell, an upper bound of the bifurcation's.")


def fig4f_ramp_section(stores: dict, sfx: str) -> list[str]:
    from coilbench.benchmarking import markdown_table
    from coilbench.fits import PAPER
    down = _branch(_ok_rows(stores["4F-ramp"]), "down")
    if not down:
        return [f"store {stores['4F-ramp'].name} missing or without a down branch: not run\n"]
    res = _draw("4F-ramp", stores["4F-ramp"], sfx, branch="down")
    pre = onset_summary(_ok_rows(stores["4F"]))
    ramp, ramp_w = onset_summary(down), onset_summary(_eps_window(down, 0.05, 0.3))
    tab = [[q, f"{PAPER[q][0]:g} ± {PAPER[q][1]:g}", _pm(pre.get(q)), _pm(ramp.get(q)), _pm(ramp_w.get(q)),
            _closer(PAPER[q][0], pre.get(q), ramp.get(q))] for q in ("D1", "beta")]
    tab.append(["H_bar values in the fit (> 8)", "-", str(pre.get("n_h", "-")), str(ramp.get("n_h", "-")),
                str(ramp_w.get("n_h", "-")), "-"])
    for h in sorted(set(pre["lambda0"]) | set(ramp["lambda0"])):
        eq6 = PAPER["D1"][0] * math.log(h) + PAPER["beta"][0]
        tab.append([f"lambda_0 at H_bar {h:g}", f"{eq6:.2f} (Eq. 6)", _pm(pre["lambda0"].get(h)),
                    _pm(ramp["lambda0"].get(h)), _pm(ramp_w["lambda0"].get(h)),
                    _closer(eq6, pre["lambda0"].get(h), ramp["lambda0"].get(h))])
    for h in sorted(set(pre["A0"]) | set(ramp["A0"])):
        eq4 = (PAPER["D1"][0] * math.log(h) + PAPER["beta"][0]) / PAPER["C2"][0]
        tab.append([f"A0 at H_bar {h:g}", f"{eq4:.2f} (Eq. 6 over C2)", _pm(pre["A0"].get(h)),
                    _pm(ramp["A0"].get(h)), _pm(ramp_w["A0"].get(h)),
                    _closer(eq4, pre["A0"].get(h), ramp["A0"].get(h))])
    L = [RAMP_PROTOCOL_4F + "\n",
         "Beside the paper and the presets' start (the Fig. 4F section above; its runs at eps 0.1-0.3); "
         "'ramp, eps 0.05-0.3': the ramp's runs on that window only:\n",
         markdown_table(["quantity", "paper", "presets' start", "ramp from straight (eps 0.05-0.5)",
                         "ramp, eps 0.05-0.3", "closer to the paper"], tab), ""]
    L += [f"- {n}" for n in res["notes"]]
    tw = _twisted_turns(_ok_rows(stores["4F-ramp"]))
    L.append("- chains whose turning run at eps 0 holds more than pi of heel twist: "
             + (", ".join(f"{sw} ({v:+.1f} rad)" for sw, v in sorted(tw.items())) if tw else "none"))
    st, ranges = fig5_states(down, axis="H_bar")
    if st:
        L.append("\nState of each run of the down branch (A, λ in L_gb; cells as in the Fig. 5 table):\n")
        L.append(markdown_table(["H_bar"] + [f"eps {e:g}" for e in st[0][1]], [[k] + v for k, _, v in st]))
        L += ["", *(f"- {t}" for t in ranges), "", _onsets(st, "H_bar")]
    L += _full_range_check(down)
    fine = _branch(_ok_rows(stores["4F-ramp-fine"]), "down")
    st, _ = fig5_states(fine, axis="H_bar")
    if st:
        L.append("\nThe check at finer steps (coilbench/sweeps/meander-ramp-fine-h21.toml: eps raised by 0.025 every "
                 "100 L_gb from straight, to 0.2; not in the fit above), its down branch:\n")
        L.append(markdown_table(["H_bar"] + [f"eps {e:g}" for e in st[0][1]], [[k] + v for k, _, v in st]))
        L += ["", _onsets(st, "H_bar")]
        fs = onset_summary(fine)
        for h, v in sorted(fs["lambda0"].items()):
            eq6 = PAPER["D1"][0] * math.log(h) + PAPER["beta"][0]
            L.append(f"\nIts lambda_0 at H_bar {h:g} (the eps -> 0 intercept through its regular meanders): {_pm(v)}, "
                     f"A0 {_pm(fs['A0'].get(h))}; Eq. 6: {eq6:.2f}; the presets' start: {_pm(pre['lambda0'].get(h))}.")
        if tw:
            L.append(f"(its turning run holds {', '.join(f'{v:+.1f}' for v in tw.values())} rad of heel twist)")
    if res["png"]:
        L.append(f"\n![4F ramp](../figures/{res['png'].name})\n")
    return L


# the full-range ramps of the same protocol (vb from 0 up to v and back down to 0): H_bar -> (store, sweep)
FULL_RANGE_RAMPS = {15.0: (ROOT / "runs" / "coiling-full-3a.sqlite", "phase-v-vb-2cm"),
                    33.0: (ROOT / "runs" / "selection-ramp-h33.sqlite", "selection-ramp-h33")}


def _full_range_check(down: list[dict]) -> list[str]:
    """A and lambda of the down branch beside those of the full-range chain at the same H_bar (whose up branch
    starts at eps 1 instead of 0.5): whether the ramp's state depends on where the chain started."""
    from coilbench.benchmarking import markdown_table
    from coilbench.figures import _metric, _num
    out = []
    for h, (store, sweep) in FULL_RANGE_RAMPS.items():
        mine = {round(r["derived"]["epsilon"], 4): r for r in down if abs(r["derived"]["H_bar"] - h) < 0.05}
        other = {round(r["derived"]["epsilon"], 4): r for r in _branch(_ok_rows(store), "down") if r["sweep"] == sweep}
        both = sorted(set(mine) & set(other))
        for e in both:
            a, b = mine[e], other[e]
            def cell(r):
                pat = _metric(r, "pattern")
                return pat + (f", A {_num(r, 'amplitude_bar'):.2f}, λ {_num(r, 'wavelength_bar'):.2f}"
                              if pat == "meandering" else "")
            out.append([f"{h:g}", f"{e:g}", cell(a), cell(b), f"{sweep} ({store.name})"])
    if not out:
        return []
    return ["\nThe down branch beside the full-range chain of the same protocol at the same H_bar (vb from 0 up "
            "to v and back: its up branch starts at eps 1, this one's at eps 0.5):\n",
            markdown_table(["H_bar", "eps", "this chain", "full-range chain", "full-range chain's sweep"], out)]


def _coil_row(r: dict, label: str) -> list:
    from coilbench.compare import load_run
    from coilbench.figures import COIL_STARTUP_BAR, coil_turn_radii
    d = r["derived"]
    radii = coil_turn_radii(load_run(r["backend"], Path(r["out_dir"])).trace, d["Lgb_m"], d["H_bar"] + COIL_STARTUP_BAR)
    q = np.percentile(radii, [25, 50, 75]) if radii else (None, None, None)
    return [label, r["metrics"].get("pattern"), len(radii), q[1], q[0], q[2], r["metrics"].get("coil_radius_bar")]


def fig2c_ramp_section(stores: dict, sfx: str) -> list[str]:
    """R_C (coilbench.figures.coil_turn_radii, as the Fig. 2C section) of the static coil at eps 1 reached by the
    slow ramp from straight (the last run of a full hysteresis chain) beside the chain's first run (the presets'
    start at eps 1, also 100 L_gb) and the Fig. 2C section's run: kappa_n_bar 0 from Fig. 3A's v = 2 cm/s chain,
    0.69 from coiling-full-ramp-2c. Writes a PNG of the two coils' top views."""
    from coilbench.benchmarking import markdown_table
    from solvers import closed_forms
    chains = [(0.0, [r for r in _ok_rows(stores["3A"]) if r["sweep"] == "phase-v-vb-2cm"], "phase-v-vb-2cm (Fig. 3A)"),
              (0.69, _ok_rows(stores["2C-ramp"]), "coiling-full-ramp-2c")]
    _, static = fig2c_table(stores["2C"])
    tab, pairs = [], []
    for k, rows, name in chains:
        ends = [r for r in rows if r["derived"]["epsilon"] > 1 - 1e-9]
        first = [r for r in ends if r["direction"] == "up"]
        last = [r for r in ends if r["direction"] == "down"]
        if not first or not last:
            tab.append([f"{k:g}", name, "not run"] + ["-"] * 8)
            continue
        eq3 = float(closed_forms.coil_radius_eq3(k)[0])
        pre = static.get(k, {}).get("R_C_turns")
        for r, lab in ((first[0], "chain's first run: the presets' start"), (last[-1], "after the ramp from straight")):
            row = _coil_row(r, lab)
            tab.append([f"{k:g}", name] + row + [pre, eq3])
        pairs.append((k, first[0], last[-1]))
    L = ["The static coil (eps 1) that the slow ramp from straight reaches (the last run of a full hysteresis chain, "
         "eps raised by 0.05 every 100 L_gb from the straight state) beside the same chain's first run (the presets' "
         "start at eps 1, 100 L_gb) and the Fig. 2C section's presets'-start run (120 s); R_C as there (median of "
         "the turns' circles past H_bar + 20 L_gb, quartiles). The figure shows each coil's steady part from above, "
         "with a circle of radius R_C about the trace's mean for scale (a curved rod's coil wanders and reverses, so "
         "its turns are not concentric):\n",
         markdown_table(["kappa_n_bar", "chain", "run", "pattern", "turns", "R_C (median of turns)", "q25", "q75",
                         "coil_radius_bar", "Fig. 2C section: R_C", "Eq. 3"], tab)]
    if pairs:
        png = FIG_DIR / f"coiling_full_2c_ramp{sfx}.png"
        _plot_coils(pairs, png)
        L.append(f"\n![2C ramp](../figures/{png.name})\n")
    return L


def summary_section(stores: dict) -> list[str]:
    """One table of the headline numbers of Fig. 5, 4F and 2C: the paper's, the presets' start's (with the seed
    spread of Fig. 5) and the slow ramp from straight's, recomputed from the stores (onset_table, fits)."""
    from coilbench.benchmarking import markdown_table
    from coilbench.fits import PAPER
    from solvers import closed_forms
    rows = []
    p5 = {s: curvature_summary(r) for s, r in ((0, _ok_rows(stores["5"])),
                                               *((s, _seed(_ok_rows(stores["5-seeds"]), s)) for s in (1, 2)))}
    p5 = {s: v for s, v in p5.items() if v}
    r5rows = _ok_rows(stores["5-ramp"])
    down5 = _branch(r5rows, "down")
    twisted = _twisted_turns(r5rows)
    r5, r5t = curvature_summary(down5), curvature_summary([r for r in down5 if r["sweep"] not in twisted])
    l00 = PAPER["B2@15"][0] - PAPER["B1@15"][0] ** 2 * PAPER["kappa_c@15"][0]
    for q, key in CURV_QUANTITIES:
        ref, err = (PAPER[key][0], PAPER[key][1]) if key else (l00, 0.0)
        rows.append(["5", q, _paper_curv(q, key), _pm(p5.get(0, {}).get(q)), _spread([v.get(q) for v in p5.values()]),
                     _pm(r5.get(q)) + " (twist-free turns: " + _pm(r5t.get(q)) + ")",
                     _closer(ref, p5.get(0, {}).get(q), r5t.get(q)),
                     _within(ref, err, p5.get(0, {}).get(q)) + " / " + _within(ref, err, r5t.get(q))])
    pre4, r4 = onset_summary(_ok_rows(stores["4F"])), onset_summary(_branch(_ok_rows(stores["4F-ramp"]), "down"))
    r4w = onset_summary(_eps_window(_branch(_ok_rows(stores["4F-ramp"]), "down"), 0.05, 0.3))
    for q in ("D1", "beta"):
        rows.append(["4F", q, f"{PAPER[q][0]:g} ± {PAPER[q][1]:g}", _pm(pre4.get(q)), "-",
                     _pm(r4.get(q)) + " (eps <= 0.3: " + _pm(r4w.get(q)) + ")", _closer(PAPER[q][0], pre4.get(q), r4.get(q)),
                     _within(*PAPER[q], pre4.get(q)) + " / " + _within(*PAPER[q], r4.get(q))])
    _, static = fig2c_table(stores["2C"])
    for k, rws in ((0.0, [r for r in _ok_rows(stores["3A"]) if r["sweep"] == "phase-v-vb-2cm"]),
                   (0.69, _ok_rows(stores["2C-ramp"]))):
        last = [r for r in _branch(rws, "down") if r["derived"]["epsilon"] > 1 - 1e-9]
        got = _coil_row(last[-1], "")[3] if last else None
        eq3 = float(closed_forms.coil_radius_eq3(k)[0])
        pre = static.get(k, {}).get("R_C_turns")
        rows.append(["2C", f"R_C at kappa_n_bar {k:g}", f"{eq3:.3f} (Eq. 3)", "-" if pre is None else f"{pre:.3f}", "-",
                     "-" if got is None else f"{got:.3f}",
                     "-" if got is None or pre is None else _closer(eq3, (pre, 0.0), (got, 0.0)),
                     _within(eq3, 0.1 * eq3, None if pre is None else (pre, 0.0), sigmas=1.0) + " / "
                     + _within(eq3, 0.1 * eq3, None if got is None else (got, 0.0), sigmas=1.0)])
    return ["Recomputed from the stores by `report` (details in the sections below). 'Closer to the paper' compares "
            "the presets' start (seed 0) with the ramp: for Fig. 5 the ramp without the chains of twisted turns, for "
            "Fig. 4F the ramp over its whole meandering range (eps 0.05-0.5, the paper's 0 < eps < 0.5). 'Within the "
            "paper's tolerance': within 2 sigma of the paper's value, its error and ours combined (Fig. 2C: within the "
            "paper's 10 % of Eq. 3), presets' start / ramp.\n",
            markdown_table(["figure", "quantity", "paper", "presets' start (seed 0)", "presets' start, seed spread",
                            "ramp from straight", "closer to the paper", "within the paper's tolerance"], rows), ""]


def _plot_coils(pairs, png: Path) -> None:
    """Top views (belt frame, L_gb, about the trace's mean) of the steady part of each pair's two coils, with a
    circle of the median turn radius."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from coilbench.compare import load_run
    from coilbench.figures import COIL_STARTUP_BAR, coil_turn_radii
    from coilbench.paths import save_figure
    from coilbench.patterns.metrics import prepare_trace
    fig, axes = plt.subplots(len(pairs), 2, figsize=(8, 3.6 * len(pairs)), squeeze=False)
    for i, (k, a, b) in enumerate(pairs):
        for j, (r, lab) in enumerate(((a, "presets' start"), (b, "after the ramp from straight"))):
            d, ax = r["derived"], axes[i, j]
            skip = d["H_bar"] + COIL_STARTUP_BAR
            tr = load_run(r["backend"], Path(r["out_dir"])).trace
            pts, ds = prepare_trace(tr, d["Lgb_m"])[:2]
            pts = pts[np.arange(len(pts)) * ds >= skip]
            radii = coil_turn_radii(tr, d["Lgb_m"], skip)
            pts = pts - pts.mean(axis=0)
            ax.plot(pts[:, 0], pts[:, 1], lw=0.6, color="k")
            if radii:
                t = np.linspace(0, 2 * np.pi, 200)
                rc = float(np.median(radii))
                ax.plot(rc * np.cos(t), rc * np.sin(t), "--", color="C3", lw=1,
                        label=f"R̄C = {rc:.2f} ({len(radii)} turns)")
                ax.legend(fontsize=7, loc="upper right")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"κ̄n = {k:g}, ε = 1, {lab}:\n{r['metrics'].get('pattern')}", fontsize=8)
            ax.set_xlabel("x / L_gb (belt frame, about the trace's mean)")
            ax.set_ylabel("y / L_gb")
    fig.tight_layout()
    save_figure(fig, png, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------ report

def _draw(fig: str, store: Path, sfx: str, **select) -> dict:
    """coilbench.figures.draw of figure ``fig`` from ``store`` into docs/figures; select: draw's branch / seed."""
    from coilbench.figures import draw
    from coilbench.schema import ConfigError
    png = FIG_DIR / f"coiling_full_{fig.lower().replace('-', '_')}{sfx}.png"
    if not store.exists():
        return {"png": None, "numbers": {}, "notes": [f"store {store.name} missing: not run"], "n": 0}
    try:
        res = draw(FIGS[fig][1], store, png, **select)
    except ConfigError as exc:
        return {"png": None, "numbers": {}, "notes": [str(exc)], "n": 0}
    return {"png": png, "numbers": res.numbers, "notes": res.notes, "n": res.n_runs}


def _counts(store: Path) -> str:
    from coilbench.sweep.store import ResultStore
    if not store.exists():
        return "not run"
    st = ResultStore(store, create=False)
    try:
        c = st.counts()
    finally:
        st.close()
    return "; ".join(f"{s}: " + ", ".join(f"{k} {n}" for k, n in sorted(v.items())) for s, v in sorted(c.items()))


def fig3a_section(store: Path) -> list[str]:
    from coilbench.benchmarking import markdown_table
    pts, _ = phase_runs(store)
    if not pts:
        return []
    L = ["\nBoundaries per branch: 'up' = vb stepped up from 0 to v (eps from 1 down to 0), 'down' = vb stepped back "
         "down (eps from 0 up to 1). eps_b is the midpoint between the last run of one pattern and the first of the "
         "next along eps (± half the gap, or half the overlap), between consecutive patterns of "
         "coilbench.fits.PATTERN_ORDER that occur on the branch ('other' is not a phase); the slope of the boundary "
         "line is vb/v = 1 - eps_b. Hysteresis width = eps_b(down) - eps_b(up). The paper gives no boundary values "
         "in its text: its Fig. 3B points put each boundary between the eps of the two patterns' points "
         "(straight at 0, I 0.13, II 0.33, III 0.50, IV 0.70, static at 1), the column 'paper bracket'.\n",
         markdown_table(["v [cm/s]", "boundary", "up: eps_b", "up: vb/v", "down: eps_b", "down: vb/v",
                         "hysteresis width", "paper bracket: eps (vb/v)", "in the bracket (up / down)"],
                        fig3a_boundaries(pts)),
         "\nEps range of each state per branch (min-max over the branch's runs that carry it, and their number), per "
         "speed [cm/s] and pooled:\n",
         markdown_table(["state", "branch"] + [f"v = {100 * v:g}" for v in
                                               sorted({r["params"]["deploy.speed"] for r in pts})] + ["pooled"],
                        fig3a_ranges(pts)),
         "\nLines vb_b = k v + c fitted through the per-speed boundary points of each branch (a line through the "
         "origin has c = 0). ± is the fit's standard error: it is 0 when the boundary falls in the same eps cell at "
         "every speed; the boundaries themselves are resolved to the eps grid, ± 0.025 (vb steps of v/20):\n",
         markdown_table(["branch", "boundary", "speeds", "k = vb/v", "c [cm/s]"], fig3a_lines(pts)),
         "\nState at the paper's Fig. 3B points, per speed and branch (the chain's run nearest that eps):\n",
         markdown_table(["point", "eps", "paper", "v [cm/s]", "branch", "run eps", "this run", "same"], fig3b_states(pts)),
         "\nCost of the protocol (one process, runs in sequence; 'runs' sums over the store's finished runs, "
         "'invocations' over the `run` calls that finished them):\n",
         markdown_table(["sweep", "runs", "simulated [s]", "steps", "sum of run walls [s]", "ms / step",
                         "invocations: wall [s]", "invocations: CPU [s]", "runs finished by them"],
                        protocol_cost(store, pts))]
    return L


def _old_sections(out: Path) -> dict[str, str]:
    """The sections of an existing report: heading line -> the section's text (up to the next heading). A section
    without its own commit line gets the one of the report's header ("repository at COMMIT")."""
    import re
    if not out.exists():
        return {}
    secs, cur, text = {}, None, out.read_text()
    for line in text.splitlines(keepends=True):
        if line.startswith("## "):
            cur = line.strip()
            secs[cur] = ""
        if cur is not None:
            secs[cur] += line
    m = re.search(r"repository at ([0-9a-f]{7,}(?:[+-]dirty)?)", text.split("\n## ")[0])
    for k, s in secs.items():
        if m and "Written at repository" not in s:
            head, _, rest = s.partition("\n")
            secs[k] = f"{head}\n\nWritten at repository {m.group(1)}.{rest}"
    return secs


SECTIONS = (("3A", "Fig. 3A: (v, vb) phase diagram, both branches, three speeds"),
            ("2C", "Fig. 2C: static coil radius against R_n (H_bar 15)"),
            ("4F", "Fig. 4F: lambda_0 against H_bar (L_gb 3.3 cm): D1, beta"),
            ("5", "Fig. 5: lambda_0 against kappa_n_bar (H_bar 15): B1, B2, kappa_c"),
            ("5-seeds", "Fig. 5 at seeds 0, 1 and 2 (the presets' start)"),
            ("5-ramp", "Fig. 5 from the slow belt-speed ramp from straight"),
            ("4F-ramp", "Fig. 4F from the slow belt-speed ramp from straight"),
            ("2C-ramp", "Fig. 2C: the static coil after the slow ramp from straight"))
SECTION_WRITERS = {"5-seeds": fig5_seeds_section, "5-ramp": fig5_ramp_section, "4F-ramp": fig4f_ramp_section,
                   "2C-ramp": fig2c_ramp_section}

def report(out: Path, extra: dict, figs: list[str] | None = None) -> None:
    """Write the report; with ``figs``, only those figures' sections are redrawn and the others are kept as the
    existing report has them (each section names the commit it was written at)."""
    from coilbench.benchmarking import markdown_table
    from coilbench.commands.figure import PAPER_VALUES
    from coilbench.paths import write_text
    sfx = _suffix(extra)
    stores = _stores(extra)
    head = git_head()
    old = _old_sections(out) if figs is not None else {}
    model = "today's model (every option at its default)" if not extra else f"the option {extra}"
    L = [f"# The coiling figures at full size: {model}\n",
         f"Written by `python tools/coiling_figures_full.py report{' --extra ...' if extra else ''}` from the stores "
         + ", ".join(f"`{p.relative_to(ROOT)}` (Fig. {f})" for f, p in stores.items()) + "; each section names the repository commit it was written at. "
         "Runs: the packaged sweep specs, run by `python tools/coiling_figures_full.py run` (`coilbench sweep`); "
         "figures: `coilbench figure` (coilbench.figures, coilbench.fits). All DER, dl = 10 mm.\n",
         "The model: the pattern-selection study (docs/results/pattern_selection.md) found no option better "
         "supported than the defaults (implicit Euler, no material damping, frictionless rigid belt, the presets' "
         "start, alpha 5), so the figures use them; `--extra` redraws them with an option. What it found to select "
         "the meander is the belt-speed history: the sections 'from the slow belt-speed ramp from straight' redraw "
         "Fig. 5, 4F and 2C from the down branch of hysteresis chains (each run continued from the last, eps raised "
         "step by step from the straight state), beside the presets' start.\n",
         "Store contents: " + " | ".join(_counts(p) for p in stores.values()) + "\n",
         "## Summary: the paper, the presets' start and the slow ramp from straight\n",
         f"Written at repository {head}.\n", *summary_section(stores)]
    for fig, title in SECTIONS:
        store = stores[fig]
        if figs is not None and fig not in figs and f"## {title}" in old:
            L.append(old[f"## {title}"].rstrip("\n") + "\n")
            continue
        if fig in SECTION_WRITERS:
            L += [f"## {title}\n", f"Written at repository {head}.\n", *SECTION_WRITERS[fig](stores, sfx), ""]
            continue
        res = _draw(fig, store, sfx)
        L.append(f"## {title}\n")
        L.append(f"Written at repository {head}. Paper: {PAPER_VALUES.get(FIGS[fig][1], '-')}.\n")
        if res["numbers"]:
            L.append(markdown_table(["quantity", "this run"], [[k, v] for k, v in res["numbers"].items()]))
        for n in res["notes"]:
            L.append(f"- {n}")
        if fig == "3A":
            L += fig3a_section(store)
        if fig == "5":
            L.append(FIG5_PROTOCOL)
            beside = fig5_beside(res["numbers"])
            if beside:
                L.append("\nBeside the paper (errors: 1 sigma of the hinge fit, its covariance scaled by the residuals; "
                         "difference: over both errors combined; points: the kappa_n_bar values with a lambda_0):\n")
                L.append(markdown_table(["quantity", "paper (H_bar 15)", "this run", "difference [sigma]", "points"],
                                        beside))
                L += ["", *(f"- {t}" for t in fig5_checks(_ok_rows(store)))]
            rows, ranges = fig5_states(_ok_rows(store))
            if rows:
                L.append("\nState of each run (A, λ in L_gb over the analysed window, the last 70 % of the trace). The "
                         "figure uses a run if it is a regular meander (coilbench.figures.meander_groups: each half of "
                         "the window a sinusoid, R^2 >= 0.8, no self-crossing, the halves' λ within 10 % and A within "
                         "20 %), and fits A0 and λ0 at a kappa_n_bar from >= 3 eps values of such runs "
                         "(coilbench.figures.onset_table: A = A0 eps^1/2, λ = λ0 + s eps, Eqs. 4-5, the paper's "
                         "measurement), then Eqs. 7-8 through the λ0 (coilbench.fits.fit_curvature_threshold):\n")
                L.append(markdown_table(["kappa_n_bar"] + [f"eps {e:g}" for e in rows[0][1]], [[k] + v for k, _, v in rows]))
                L.append("")
                L += [f"- {t}" for t in ranges]
        if fig == "2C":
            from coilbench.figures import COIL_STARTUP_BAR, FIG2C_H_BAR
            rows, _ = fig2c_table(store)
            if rows:
                L.append("\n**R_C, as drawn** (coilbench.figures.coil_turn_radii; the paper's Fig. 2C inset is a top "
                         "view of the coil beside a circle of diameter 2 L_gb): the trace past its first H_bar + "
                         f"{COIL_STARTUP_BAR:g} L_gb is split where the coiling direction reverses, each run of one "
                         "direction is cut into turns of 2 pi of heading, each turn gets a geometric least-squares "
                         "circle, and R_C is the median of the turns' radii (q25, q75: their quartiles). Only runs "
                         f"at H_bar = {FIG2C_H_BAR:g} (the paper's). Beside it the metric coil_radius_bar, one circle "
                         "through the whole steady part of the trace, and Eq. 3 (kappa_C (kappa_C - kappa_n)^2 = 1/8):\n")
                L.append(markdown_table(["kappa_n_bar", "R_n", "pattern", "turns", "R_C (median of turns)", "q25", "q75",
                                         "coil_radius_bar (one circle)", "Eq. 3", "R_C / Eq. 3 - 1"], rows))
        if res["png"]:
            L.append(f"\n![{fig}](../figures/{res['png'].name})\n")
        L.append("")
    write_text(out, "\n".join(L) + "\n")
    print(out)


def _extra(items) -> dict:
    """KEY=VALUE pairs, each value read as TOML (a number, true/false, or a quoted string; else a bare string)."""
    out = {}
    for it in items or []:
        k, _, v = it.partition("=")
        try:
            out[k.strip()] = tomllib.loads(f"v = {v.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[k.strip()] = v.strip()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("spec")
    for name in ("run", "report"):
        p = sub.add_parser(name)
        p.add_argument("--extra", action="append", metavar="KEY=VALUE", help="a scene key of a model option")
        if name == "run":
            p.add_argument("--figures", default="2C,5,4F,3A", help="comma-separated, in running order: "
                           + ", ".join(FIGS))
        else:
            p.add_argument("--out", default=str(DEFAULT_OUT))
            p.add_argument("--figures", help="comma-separated: redraw only these sections (the others are kept "
                           "from the existing report)")
    a = ap.parse_args(argv)
    if a.cmd == "spec":
        for p in write_specs():
            print(p)
        return 0
    extra = _extra(a.extra)
    chosen = [f.strip() for f in (a.figures or "").split(",") if f.strip()]
    bad = [f for f in chosen if f not in FIGS]
    if bad:
        print(f"--figures: unknown figure {', '.join(bad)} (figures: {', '.join(FIGS)})", file=sys.stderr)
        return 2
    if a.cmd == "run":
        write_specs()
        run(chosen, extra)
    else:
        out = Path(a.out)
        if extra and a.out == str(DEFAULT_OUT):
            out = out.with_name(out.stem + _suffix(extra) + ".md")
        report(out, extra, chosen or None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
