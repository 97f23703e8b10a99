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
          "3A": ROOT / "runs" / "coiling-full-3a.sqlite"}
CONT_SPEC = ROOT / "docs" / "results" / "onset_h_wide_cont.toml"
FIG_DIR = ROOT / "docs" / "figures"
DEFAULT_OUT = ROOT / "docs" / "results" / "coiling_figures_full.md"
V3 = 0.02                  # m/s: Fig. 3A's third speed (the paper's points I, III and IV are at 2.0-2.3 cm/s)
# figure -> (the sweeps it needs, in running order: (spec path, store), the figure's name for coilbench figure)
FIGS = {
    "2C": (["static-coil-h15"], "coil-radius"),
    "5": (["curvature-onset", "curvature-onset-mid"], "curvature"),
    "4F": (["onset-h-wide", str(CONT_SPEC)], "onset-lgb-h"),
    "3A": (["phase-v-vb-2cm", "phase-v-vb"], "phase-v-vb"),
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


def fig5_states(store: Path) -> tuple[list, list[str]]:
    """The Fig. 5 runs per kappa_n_bar and eps: rows (kappa_n_bar, eps values, [cell per eps]), each cell the
    state of each run there (seed > 0 tagged): 'meandering A, lambda' when the figure can use it (a regular
    meander, coilbench.figures.meander_groups), else the label and why it is left out; and per eps the
    kappa_n_bar values where the model lays a usable meander."""
    from collections import defaultdict
    from coilbench.figures import _metric, _num, _regularity
    rows = _ok_rows(store)
    cells, usable = defaultdict(list), defaultdict(list)
    for r in sorted(rows, key=lambda r: r["params"].get("run.seed") or 0):
        k, e = round(r["derived"]["kappa_n_bar"] or 0.0, 3), round(r["derived"]["epsilon"], 4)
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
    ranges = [f"eps {e:g}: usable meanders at kappa_n_bar " + (", ".join(f"{k:g}" for k in sorted(set(usable[e])))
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


def fig5_checks(store: Path) -> list[str]:
    """Two checks of the Fig. 5 fit: B1, B2, kappa_c, lambda_0(0) refitted (coilbench.figures.onset_table,
    coilbench.fits) from the runs at the eps values where every kappa_n_bar of the store lays a regular meander
    (the fit does not come from the curvatures' different eps ranges); and how much lambda_0 and A0 fall from
    kappa_n_bar 0 to the largest, beside the paper's Eq. 7."""
    from coilbench import fits
    from coilbench.figures import meander_groups, onset_table
    rows = _ok_rows(store)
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


# ------------------------------------------------------------------------------------------------ report

def _draw(fig: str, store: Path, sfx: str) -> dict:
    from coilbench.figures import draw
    from coilbench.schema import ConfigError
    png = FIG_DIR / f"coiling_full_{fig.lower()}{sfx}.png"
    if not store.exists():
        return {"png": None, "numbers": {}, "notes": [f"store {store.name} missing: not run"], "n": 0}
    try:
        res = draw(FIGS[fig][1], store, png)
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
         "start, alpha 5), so the figures use them; `--extra` redraws them with an option.\n",
         "Store contents: " + " | ".join(_counts(p) for p in stores.values()) + "\n"]
    for fig, title in (("3A", "Fig. 3A: (v, vb) phase diagram, both branches, three speeds"),
                       ("2C", "Fig. 2C: static coil radius against R_n (H_bar 15)"),
                       ("4F", "Fig. 4F: lambda_0 against H_bar (L_gb 3.3 cm): D1, beta"),
                       ("5", "Fig. 5: lambda_0 against kappa_n_bar (H_bar 15): B1, B2, kappa_c")):
        store = stores[fig]
        if figs is not None and fig not in figs and f"## {title}" in old:
            L.append(old[f"## {title}"].rstrip("\n") + "\n")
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
                L += ["", *(f"- {t}" for t in fig5_checks(store))]
            rows, ranges = fig5_states(store)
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
            p.add_argument("--figures", default="2C,5,4F,3A", help="comma-separated: 2C, 5, 4F, 3A (running order)")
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
    if a.cmd == "run":
        write_specs()
        run([f.strip() for f in a.figures.split(",") if f.strip()], extra)
    else:
        out = Path(a.out)
        if extra and a.out == str(DEFAULT_OUT):
            out = out.with_name(out.stem + _suffix(extra) + ".md")
        report(out, extra, None if not a.figures else [f.strip() for f in a.figures.split(",") if f.strip()])
    return 0


if __name__ == "__main__":
    sys.exit(main())
