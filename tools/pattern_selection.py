"""Pattern selection: the DER belt with and without the candidate physics, at the four Fig. 3B
points and on a reduced scan of the meandering range.

    python tools/pattern_selection.py spec      # (re)write coilbench/sweeps/selection-*.toml
    nice -n 5 coilbench sweep coilbench/sweeps/selection-fig3b.toml --store runs/selection.sqlite --workers 2
    nice -n 5 coilbench sweep coilbench/sweeps/selection-scan.toml --store runs/selection-scan.sqlite --workers 1
    nice -n 5 coilbench sweep coilbench/sweeps/selection-from-straight-scan.toml --store runs/selection-from-straight.sqlite --workers 1
    python tools/pattern_selection.py report [--store runs/selection.sqlite --store runs/selection-scan.sqlite]
        [--out runs/selection]
    nice -n 5 coilbench sweep coilbench/sweeps/selection-ramp-der.toml --store runs/selection-ramp-der.sqlite --workers 0
    nice -n 5 coilbench sweep coilbench/sweeps/selection-ramp-mujoco.toml --store runs/selection-ramp-mujoco.sqlite --workers 0
    python tools/pattern_selection.py ramp-report [--store runs/selection-ramp-der.sqlite
        --store runs/selection-ramp-mujoco.sqlite] [--out runs/selection-ramp]

The ramp campaign (sweeps selection-ramp-der, -mujoco; RAMP_* below): the slow belt-speed ramp from the straight
state in one run per point, with the scene's belt-speed history (belt.ramp_*): the belt at deploy.speed (eps 0) for
START_LGB L_gb, then eps raised by RAMP_EPS_STEP every RAMP_LGB L_gb of injected rod up to the point's eps, in the
DER and in MuJoCo 4 (dl 10 mm both). The report splits each run's trace at the steps (metric schedule_trace_index)
and reads each speed's window as a run of its own: the state after SKIP L_gb of the window (trace_state), the
runner's label, A and lambda over the window's last 70 % (coilbench.analysis.trace_analysis).

Options (scene keys of the DER belt driver, solvers/der/belt.py; OPTIONS below): the baseline (today's
model: frictionless sliding, sticking for good below belt.stick_speed, a rigid belt); ``coulomb``
(belt.friction = 'coulomb', belt.mu = 0.5: silicone rubber on a smooth polymer belt, 0.25-1); ``vib``
(belt.vibration = 1e-4 m RMS lateral belt displacement over 0.5-10 Hz) and, at the Fig. 3B points only,
``vib-strong`` (1e-3 m). Every run deposits DEPOSITED L_gb besides the initial rod (run.duration =
(DEPOSITED L_gb + H) / v); the state is read on the trace from SKIP L_gb on (the initial rod laid down and
the first overshoot after the start-up, where the notes found the state decided, at 20-24 L_gb).

The report gives, per run, the runner's pattern label (classified after 30 % of the trace; and, at the Fig. 3B
points, the label after LABEL_SKIP L_gb as tests/test_patterns_fig3b.py classifies), A and lambda (the sinusoid fit over the trace's
last 70 %), the loop count and straight fraction over the trace after SKIP L_gb, the state
('straight + loops': a loop and more than half straight; 'wiggle': no loop and less than 30 % straight;
else 'mixed'), and A, lambda against Eqs. 4 and 6 (solvers.closed_forms). It writes OUT/report.md,
OUT/report.json and the figures docs/figures/selection_*.png (traces and the scan's A, lambda against eps).
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

from coilbench.scene import toml_value

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "coilbench" / "sweeps"
LGB = 0.0330  # L_gb [m] of the presets' rod (r0 1.6 mm, E 1.3 MPa, rho 1180 kg/m^3); the report reads each run's own
DEPOSITED = 60.0  # L_gb deposited besides the initial rod
SKIP = 20.0  # L_gb of trace left out when the state is read
LABEL_SKIP = 5.0  # L_gb of trace left out by the second label (label5), as tests/test_patterns_fig3b.py does
STRAIGHT_K = 0.2  # |curvature| L_gb below which the trace counts as straight
OPTIONS = {
    "baseline": {},
    "coulomb": {"belt.friction": "coulomb", "belt.mu": 0.5},
    "vib": {"belt.vibration": 1e-4},
}
FIG3B_ONLY = {"vib-strong": {"belt.vibration": 1e-3}}
# The dynamics campaign (sweeps selection-dyn-*): material damping and the integrator. Kelvin-Voigt retardation
# times tau = tan(delta) / omega_heel for loss factors tan(delta) 0.05 and 0.2 at the heel's pendulum frequency
# omega_heel = sqrt(g / L_gb) = 17.2 rad/s (period 0.36 s); baseline-now reruns the baseline with today's code.
OMEGA_HEEL = math.sqrt(9.81 / LGB)
DYN_OPTIONS = {
    "baseline-now": {},
    "bdf2": {"numerics.integrator": "bdf2"},
    "kv-0.05": {"rod.retardation_time": round(0.05 / OMEGA_HEEL, 5)},
    "kv-0.2": {"rod.retardation_time": round(0.2 / OMEGA_HEEL, 5)},
    "bdf2-kv-0.1": {"numerics.integrator": "bdf2", "rod.retardation_time": round(0.1 / OMEGA_HEEL, 5)},
}
# on the scan: eps 0.05 left out (every option still grows its meander after 60 L_gb) and eps 0.5 (alternating
# loops at H_bar 33 with every earlier option), kv-0.05 (the Fig. 3B points only: the weaker of the two dampings)
DYN_SCAN_EPS = (0.15, 0.25, 0.35)
DYN_SCAN_OPTIONS = ("baseline-now", "bdf2", "kv-0.2", "bdf2-kv-0.1")
# The start-up, Froude and alpha campaign (sweeps selection-start-*), against baseline-now. from-coil: the belt is
# at rest while START_LGB L_gb of rod are laid (a static coil), then steps to vb (belt.speed_after at
# belt.switch_time); the state is then read from SKIP L_gb after the switch. froude-x2: v and vb doubled (H_bar,
# eps kept: Fr = v / sqrt(g L_gb) from 0.035 to 0.070 on the scan). alpha-2 / alpha-10: the frozen-twist
# distance behind the contact point (default 5 L_gb).
START_LGB = 30.0


def _from_coil(pt: dict) -> dict:
    pt = dict(pt)
    v = pt.get("deploy.speed", SCAN_V)
    if "eps" in pt:
        pt["deploy.height"] = round(pt.pop("H_bar") * LGB, 6)
        vb = v * (1 - pt.pop("eps"))
    else:
        vb = pt["belt.speed"]
    t0 = round(START_LGB * LGB / v, 1)
    pt.update({"belt.speed": 0.0, "belt.speed_after": round(vb, 6), "belt.switch_time": t0,
               "run.duration": round(pt["run.duration"] + t0, 1)})
    return pt


def _faster(k: float):
    def f(pt: dict) -> dict:
        pt = dict(pt)
        pt["deploy.speed"] = round(pt.get("deploy.speed", SCAN_V) * k, 6)
        if "belt.speed" in pt:
            pt["belt.speed"] = round(pt["belt.speed"] * k, 6)
        pt["run.duration"] = round(pt["run.duration"] / k, 1)
        return pt
    return f


def _from_straight(pt: dict) -> dict:
    """The opposite start to from-coil: the belt at deploy.speed (eps 0, the rod laid straight) for START_LGB L_gb,
    then vb."""
    pt = _from_coil(pt)
    pt["belt.speed"] = pt.get("deploy.speed", SCAN_V)
    return pt


START_OPTIONS = {"from-coil": _from_coil, "froude-x2": _faster(2.0), "alpha-2": {"belt.alpha": 2.0},
                 "alpha-10": {"belt.alpha": 10.0}}
# selection-from-straight: the from-straight start on the meandering-range scan (no Fig. 3B file), seeds 0 and 1 at
# every point before seed 2
STRAIGHT_OPTIONS = {"from-straight": _from_straight}
STRAIGHT_SCAN_EPS = (0.15, 0.25, 0.35, 0.05, 0.5)
STRAIGHT_SEEDS = (0, 1, 2)
START_SCAN_EPS = (0.15, 0.25, 0.35)
START_SCAN_OPTIONS = ("from-coil", "froude-x2")  # alpha at the Fig. 3B points only
# The nozzle campaign (sweeps selection-twist-fig3b, -probe): the rod free to spin in the nozzle (belt.nozzle =
# 'free'; the paper's nozzle is clamped): does the heel twist make the loops? Against the first campaign's baseline.
TWIST_OPTIONS = {"nozzle-free": {"belt.nozzle": "free"}}
TWIST_PROBE = [(33.0, 0.15, 0, "nozzle-free"), (33.0, 0.35, 0, "nozzle-free"), (15.0, 0.35, 1, "nozzle-free"),
               (33.0, 0.25, 0, "nozzle-free"), (15.0, 0.15, 0, "nozzle-free")]
# selection-dyn-probe: the integrator at the scan points where the baseline lays straight + loops with one seed or
# both (the first scan's store), most telling first; (H_bar, eps, seed, option)
DYN_PROBE = [(33.0, 0.25, 0, "bdf2"), (33.0, 0.25, 1, "bdf2"), (15.0, 0.35, 1, "bdf2"), (33.0, 0.35, 0, "bdf2"),
             (33.0, 0.35, 1, "bdf2"), (15.0, 0.35, 0, "bdf2"), (33.0, 0.25, 0, "bdf2-kv-0.1"),
             (15.0, 0.35, 1, "bdf2-kv-0.1"), (33.0, 0.25, 1, "kv-0.2"), (15.0, 0.5, 1, "bdf2"), (33.0, 0.5, 0, "bdf2")]
# the options' keys at their defaults (a run whose parameters lack a key, written before it existed, has the default)
OPTION_DEFAULTS = {"belt.friction": "none", "belt.vibration": 0.0, "rod.retardation_time": 0.0,
                   "numerics.integrator": "implicit-euler", "belt.alpha": 5.0, "belt.switch_time": None,
                   "belt.nozzle": "clamped"}
# Fig. 3B points (presets belt-meander, -stretched, -alternating, -translated): H = 50 cm, (v, vb) [m/s]
FIG3B = {"I": (0.023, 0.020, "meandering"), "II": (0.045, 0.030, "stretched coiling"),
         "III": (0.020, 0.010, "alternating loops"), "IV": (0.020, 0.006, "translated coiling")}
FIG3B_SEED = 1
SCAN_H = (15.0, 33.0)
# in the order the points run (a partial campaign holds the most telling points): eps 0.15 first, where the
# baseline is bistable at H_bar 33 (solvers/der/NOTES.md, "Stick threshold, time step and seed")
SCAN_EPS = (0.15, 0.25, 0.35, 0.05, 0.5)
SCAN_SEEDS = (0, 1)
SCAN_V = 0.02
CAMPAIGNS = {"selection": ({**OPTIONS, **FIG3B_ONLY}, OPTIONS, SCAN_EPS),
             "selection-dyn": (DYN_OPTIONS, {k: DYN_OPTIONS[k] for k in DYN_SCAN_OPTIONS}, DYN_SCAN_EPS),
             "selection-start": (START_OPTIONS, {k: START_OPTIONS[k] for k in START_SCAN_OPTIONS}, START_SCAN_EPS),
             "selection-twist": (TWIST_OPTIONS, {}, ()),
             "selection-from-straight": (STRAIGHT_OPTIONS, STRAIGHT_OPTIONS, STRAIGHT_SCAN_EPS)}
# the runs each campaign's options are compared with: (campaign, option)
CAMPAIGN_BASE = {"selection": ("selection", "baseline"), "selection-dyn": ("selection-dyn", "baseline-now"),
                 "selection-start": ("selection-dyn", "baseline-now"), "selection-twist": ("selection", "baseline"),
                 "selection-from-straight": ("selection-dyn", "baseline-now")}


# The ramp campaign: (name, H [m] or H_bar, v [m/s], eps of the last speed); the scan at H_bar 15 and 33 to eps 0.5,
# and the Fig. 3B points at H = 50 cm: I (eps 0.13) and II (eps 0.33) each a ramp to its eps, III (eps 0.50) and
# IV (eps 0.70) one ramp to 0.70, read at both (its windows to eps 0.50 are the H_bar 15 ramp's at H 0.50 m)
RAMP_EPS_STEP = 0.05
RAMP_LGB = 100.0
RAMP_SCAN = [("H_bar 15", 15.0, SCAN_V, 0.5), ("H_bar 33", 33.0, SCAN_V, 0.5)]
RAMP_FIG3B = [("I", 0.5, 0.023, 1 - 0.020 / 0.023), ("II", 0.5, 0.045, 1 - 0.030 / 0.045),
              ("III-IV", 0.5, 0.020, 1 - 0.006 / 0.020)]
RAMP_BACKENDS = {"der": (0, 1, 2), "mujoco": (0,)}  # seeds of the scan (the Fig. 3B ramps: seed 0)
# the DER at point II with a 4x smaller time step (MuJoCo's A and lambda there are 5-7 % above the DER's at dt 10 ms)
RAMP_DER_DT = [("II", 0.0025)]


def ramp_point(h: float, v: float, eps_end: float, seed: int, *, h_bar: bool) -> dict:
    """The scene keys of one ramp run: belt at v for START_LGB L_gb, then vb lowered by RAMP_EPS_STEP v every RAMP_LGB
    L_gb (interval RAMP_LGB L_gb / v) down to (1 - eps_end) v (the last step cut to it); run.duration ends one
    interval after the last step. h: H_bar (h_bar) or H [m]."""
    start, interval = round(START_LGB * LGB / v, 1), round(RAMP_LGB * LGB / v, 1)
    step, end = round(RAMP_EPS_STEP * v, 9), round((1 - eps_end) * v, 6)
    n = math.ceil((v - end) / step - 1e-9)
    return {("H_bar" if h_bar else "deploy.height"): h, "deploy.speed": v, "belt.speed": v, "belt.ramp_step": -step,
            "belt.ramp_interval": interval, "belt.ramp_start": start, "belt.ramp_end": end, "run.seed": seed,
            "run.duration": round(start + n * interval, 1)}


def write_ramp_specs() -> list[Path]:
    out = []
    for backend, seeds in RAMP_BACKENDS.items():
        text = ["# Written by tools/pattern_selection.py spec: the slow belt-speed ramp from the straight state in one\n"
                "# run per point (belt.ramp_*; tools/pattern_selection.py's docstring, 'The ramp campaign'). Resumable:\n"
                f"# coilbench sweep SPEC --workers 0 --store runs/selection-ramp-{backend}.sqlite. Append new points at\n"
                "# the end only (the store keys points by index).\n",
                f'[sweep]\nname = "selection-ramp-{backend}"\nscene = "belt-meander"\nbackend = "{backend}"\n'
                'mode = "list"\ndescription = "slow ramp from the straight state (eps +%g every %g L_gb after %g L_gb at '
                'eps 0), H_bar 15 and 33 and the Fig. 3B points, %s"\n\n' % (RAMP_EPS_STEP, RAMP_LGB, START_LGB, backend),
                '[set]\n"numerics.dl" = 0.01\n"numerics.dt" = 0.01\n' + ('"mujoco.dl" = 0.0\n' if backend == "mujoco" else "")
                + "\n"]
        order = ([(name, h, v, e, 0, True) for name, h, v, e in RAMP_SCAN]
                 + [(name, h, v, e, 0, False) for name, h, v, e in RAMP_FIG3B]
                 + [(name, h, v, e, seed, True) for seed in seeds[1:] for name, h, v, e in RAMP_SCAN])
        for name, h, v, e, seed, hb in order:
            text.append(f"# {name}, ramp to eps {e:.2f}, seed {seed}\n" + _point(ramp_point(h, v, e, seed, h_bar=hb)) + "\n")
        for name, dt in RAMP_DER_DT if backend == "der" else ():
            _, h, v, e = next(f for f in RAMP_FIG3B if f[0] == name)
            text.append(f"# {name}, ramp to eps {e:.2f}, seed 0, dt {dt:g} s\n"
                        + _point({**ramp_point(h, v, e, 0, h_bar=False), "numerics.dt": dt}) + "\n")
        path = SWEEPS / f"selection-ramp-{backend}.toml"
        tmp = path.with_suffix(".tmp")
        tmp.write_text("".join(text).rstrip() + "\n")
        os.replace(tmp, path)
        out.append(path)
    return out


def ramp_windows(trace: np.ndarray, params: dict, metrics: dict, lgb: float) -> list[dict]:
    """One record per belt speed of a ramp run: its eps, the trace laid at that speed (from the step's
    schedule_trace_index to the next), its state after SKIP L_gb (trace_state), and the runner's label, A and
    lambda over its last 70 % (coilbench.analysis.trace_analysis)."""
    from coilbench.analysis import trace_analysis
    v = params["deploy.speed"]
    idx = [0] + list(metrics.get("schedule_trace_index") or []) + [len(trace)]
    speeds = [params["belt.speed"]] + list(metrics.get("schedule_speeds_mps") or [])
    out = []
    for k, vb in enumerate(speeds):
        seg = trace[idx[k]: idx[k + 1]]
        an = trace_analysis(seg, lgb)
        rec = {"eps": 1.0 - vb / v, "vb": vb, "window": k, "points": len(seg), "pattern": an["pattern"],
               "A": an["amplitude_bar"], "lambda": an["wavelength_bar"], "R_loop": an["loop_radius_bar"]}
        rec.update(trace_state(seg, lgb) if len(seg) >= 2 else {"state": "too short", "loops": None, "straight": None})
        out.append(rec)
    return out


def ramp_collect(stores: list[Path]) -> list[dict]:
    """Per ramp run (sweeps selection-ramp-der / -mujoco) and belt speed: the window records of ramp_windows with the
    run's backend, point name (RAMP_SCAN, RAMP_FIG3B), seed, H_bar and Eqs. 4 and 6 at the window's eps."""
    from coilbench.sweep.store import ResultStore
    from solvers.closed_forms import amplitude_eq4, wavelength_eq6
    rows = []
    for path in stores:
        with ResultStore(path, create=False) as st:
            rows += [r for r in st.rows(status=["ok"]) if r["sweep"] in ("selection-ramp-der", "selection-ramp-mujoco")]
    out = []
    for r in rows:
        p, d, m = r["params"], r["derived"], r["metrics"]
        h, v, lgb = d["H_bar"], p["deploy.speed"], d["Lgb_m"]
        name = next((nm for nm, hh, vv, _ in RAMP_SCAN if math.isclose(h, hh, rel_tol=1e-3) and vv == v),
                    next((nm for nm, hh, vv, _ in RAMP_FIG3B if math.isclose(p["deploy.height"], hh) and vv == v), "other"))
        if p["numerics.dt"] != 0.01:
            name += f" dt {1e3 * p['numerics.dt']:g} ms"
        for w in ramp_windows(read_trace(r["out_dir"]), p, m, lgb):
            w.update({"backend": r["sweep"].rsplit("-", 1)[1], "run": name, "seed": p["run.seed"], "H_bar": h,
                      "A_eq4": float(amplitude_eq4(w["eps"], h)) if w["eps"] > 0 else None,
                      "lambda_eq6": float(wavelength_eq6(w["eps"], h)) if w["eps"] > 0 else None,
                      "cpu_s": r.get("wall_time_s"), "out_dir": r["out_dir"]})
            out.append(w)
    return out


def _ramp_cell(w: dict | None) -> str:
    if w is None:
        return "not run"
    al = (f"; A {_f(w['A'])}{_err(w['A'], w['A_eq4'])}, lambda {_f(w['lambda'])}{_err(w['lambda'], w['lambda_eq6'])}"
          if w["pattern"] == "meandering" and w["A"] is not None and w["lambda"] is not None and w["A_eq4"] else "")
    return f"{w['pattern']} / {w['state']} ({w['loops']}, {_f(w['straight'])}){al}"


def _agree(a: dict | None, b: dict | None) -> str:
    """DER against MuJoCo at one window: the same label and state, and where both meander, A and lambda apart."""
    if a is None or b is None:
        return "–"
    same = a["pattern"] == b["pattern"] and a["state"] == b["state"]
    txt = "yes" if same else "no"
    if a["pattern"] == b["pattern"] == "meandering" and None not in (a["A"], b["A"], a["lambda"], b["lambda"]):
        txt += f" (A {100 * (b['A'] / a['A'] - 1):+.0f} %, lambda {100 * (b['lambda'] / a['lambda'] - 1):+.0f} %)"
    return txt


def ramp_tables(ws: list[dict]) -> str:
    lines = ["# Campaign selection-ramp (one ramp run per point; a window = the trace laid at one belt speed)\n",
             "Per window: label / state (loops, straight fraction) / A, lambda [L_gb] where labelled meandering, with the "
             "error against Eqs. 4 and 6; 'agree': MuJoCo's label and state are the DER's (where both meander, MuJoCo's A "
             "and lambda relative to the DER's).\n"]
    runs = list(dict.fromkeys((w["run"], w["seed"]) for w in ws))
    names = [n for n, *_ in RAMP_SCAN + RAMP_FIG3B]
    runs.sort(key=lambda k: (names.index(k[0].split(" dt")[0]) if k[0].split(" dt")[0] in names else 99, k[0], k[1]))
    for run, seed in runs:
        sub = [w for w in ws if (w["run"], w["seed"]) == (run, seed)]
        h = sub[0]["H_bar"]
        lines += [f"## {run} (H_bar {h:.1f}, v = {100 * sub[0]['vb'] / (1 - sub[0]['eps']):.1f} cm/s), seed {seed}\n",
                  "| eps | Eq. 4 A, Eq. 6 lambda | DER | MuJoCo 4 | agree |", "|---|---|---|---|---|"]
        for e in sorted({round(w["eps"], 4) for w in sub}):
            cell = {w["backend"]: w for w in sub if round(w["eps"], 4) == e}
            any_w = next(iter(cell.values()))
            eq = f"{any_w['A_eq4']:.2f}, {any_w['lambda_eq6']:.2f}" if any_w["A_eq4"] else "–"
            lines.append(f"| {e:.3g} | {eq} | {_ramp_cell(cell.get('der'))} | {_ramp_cell(cell.get('mujoco'))} | "
                         f"{_agree(cell.get('der'), cell.get('mujoco'))} |")
        cpu = {w["backend"]: w["cpu_s"] for w in sub}
        lines.append("\nwall time per run [s]: " + ", ".join(f"{b} {_f(c, '{:.0f}')}" for b, c in cpu.items()) + "\n")
    return "\n".join(lines) + "\n"


def ramp_figure(ws: list[dict], path: Path) -> Path:
    """A and lambda against eps per ramp run (seed 0), DER and MuJoCo, Eqs. 4 and 6; filled = labelled meandering;
    and the traces of each run, split at the steps."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from solvers.closed_forms import amplitude_eq4, wavelength_eq6
    names = [n for n, *_ in RAMP_SCAN + RAMP_FIG3B]
    runs = [n for n in names if any(w["run"] == n and w["seed"] == 0 for w in ws)]
    fig, axes = plt.subplots(2, len(runs), figsize=(4.2 * len(runs), 6.5), squeeze=False)
    for j, run in enumerate(runs):
        sub = [w for w in ws if w["run"].split(" dt")[0] == run and w["seed"] == 0 and w["eps"] > 0]
        h = sub[0]["H_bar"]
        e = np.linspace(0.02, max(w["eps"] for w in sub) + 0.02, 100)
        axes[0, j].plot(e, amplitude_eq4(e, h), "k-", lw=1, label="Eq. 4")
        axes[1, j].plot(e, wavelength_eq6(e, h), "k-", lw=1, label="Eq. 6")
        # (backend, run name, marker, colour, legend): the DER and MuJoCo runs, and a DER rerun at another dt
        mark = [("der", run, "o", "C0", "DER"), ("mujoco", run, "s", "C3", "MuJoCo 4")] + [
            ("der", n, "^", "C2", "DER " + n.split(" ", 1)[1]) for n in dict.fromkeys(w["run"] for w in sub) if n != run]
        for b, name, mk, c, label in mark:
            for w in (w for w in sub if w["backend"] == b and w["run"] == name and w["A"] is not None):
                filled = w["pattern"] == "meandering"
                kw = dict(marker=mk, color=c, ls="none", mfc=c if filled else "none", ms=6)
                axes[0, j].plot(w["eps"], w["A"], **kw)
                if w["lambda"] is not None:
                    axes[1, j].plot(w["eps"], w["lambda"], **kw)
            axes[0, j].plot([], [], marker=mk, color=c, ls="none", label=label)
        _a_lambda_axes(axes[:, j], f"{run} (H_bar {h:.1f})", "eps (window)", 16)
    fig.suptitle("Slow ramp from the straight state (eps +0.05 every 100 L_gb), one run per panel, seed 0: sinusoid "
                 "fit per window; filled = labelled meandering, open = other labels", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def ramp_trace_figure(ws: list[dict], path: Path) -> Path:
    """Each seed-0 ramp run's trace, one strip per window (DER and MuJoCo one above the other), coloured by state."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = [n for n, *_ in RAMP_SCAN + RAMP_FIG3B]
    keys = [(n, b) for n in names for b in ("der", "mujoco") if any(w["run"] == n and w["backend"] == b
                                                                    and w["seed"] == 0 for w in ws)]
    n_win = max((sum(1 for w in ws if (w["run"], w["backend"], w["seed"]) == (n, b, 0)) for n, b in keys), default=1)
    fig, axes = plt.subplots(n_win, len(keys), figsize=(3.0 * len(keys), 0.75 * n_win + 0.8), squeeze=False)
    for j, (n, b) in enumerate(keys):
        sub = sorted((w for w in ws if (w["run"], w["backend"], w["seed"]) == (n, b, 0)), key=lambda w: w["window"])
        lgb = LGB  # (every ramp run has the presets' rod)
        tr = read_trace(sub[0]["out_dir"])
        for i in range(n_win):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            if i >= len(sub):
                ax.axis("off")
                continue
            w = sub[i]
            lo = sum(x["points"] for x in sub[:i])
            seg = tr[lo: lo + w["points"]] / lgb
            colour = "C3" if w["state"] == "straight + loops" else "C0" if w["state"] == "wiggle" else "C2"
            if len(seg):
                ax.plot(seg[:, 0] - seg[0, 0], seg[:, 1], lw=0.5, color=colour)
            ax.set_ylim(-4, 4)
            ax.text(0.01, 0.97, f"eps {w['eps']:.2f} {w['pattern']}", transform=ax.transAxes, fontsize=5.5, va="top")
            if i == 0:
                ax.set_title(f"{n} {'DER' if b == 'der' else 'MuJoCo 4'}", fontsize=7)
    fig.suptitle("Ramp windows (seed 0): x_belt from the window's start, y in -4..4 L_gb; red straight + loops, blue "
                 "wiggle, green mixed", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def ramp_report(stores: list[Path], out: Path) -> None:
    ws = ramp_collect(stores)
    out.mkdir(parents=True, exist_ok=True)
    text = ramp_tables(ws)
    for name, data in (("report.md", text), ("report.json", json.dumps(ws, indent=1, default=float))):
        tmp = out / (name + ".tmp")
        tmp.write_text(data)
        os.replace(tmp, out / name)
    print(text)
    if ws:
        print(ramp_figure(ws, ROOT / "docs" / "figures" / "selection_ramp_A_lambda.png"))
        print(ramp_trace_figure(ws, ROOT / "docs" / "figures" / "selection_ramp_traces.png"))


def _point(values: dict) -> str:
    return "[[points]]\n" + "".join(f'{json.dumps(k) if "." in k else k} = {toml_value(v)}\n'
                                    for k, v in values.items())


def _duration(h_bar: float, v: float) -> float:
    return float(round((DEPOSITED + h_bar) * LGB / v, 1))


def write_specs() -> list[Path]:
    head = ("# Written by tools/pattern_selection.py spec (what selects the belt pattern). Each option is a\n"
            "# set of DER belt scene keys (tools/pattern_selection.py OPTIONS, DYN_OPTIONS); run.duration lays %g L_gb\n"
            "# besides the initial rod. Resumable: coilbench sweep SPEC --store STORE (tools/pattern_selection.py's docstring)\n"
            % DEPOSITED)
    h_bar = 0.5 / LGB
    out = []
    for camp, (fig_opts, scan_opts, scan_eps) in CAMPAIGNS.items():
        fig = [head, "[sweep]\nname = \"%s-fig3b\"\nscene = \"belt-meander\"\nbackend = \"der\"\nmode = \"list\"\n"
               "description = \"Fig. 3B points I-IV (H = 50 cm) with each pattern-selection option, seed %d\"\n\n"
               "[set]\n\"run.seed\" = %d\n\n" % (camp, FIG3B_SEED, FIG3B_SEED)]
        for name, opts in fig_opts.items():
            for pid, (v, vb, _) in FIG3B.items():
                pt = {"deploy.speed": v, "belt.speed": vb, "run.duration": _duration(h_bar, v)}
                fig.append(f"# {pid}, {name}\n" + _point(opts(pt) if callable(opts) else {**pt, **opts}) + "\n")
        scan = [head, "[sweep]\nname = \"%s-scan\"\nscene = \"belt-meander\"\nbackend = \"der\"\nmode = \"list\"\n"
                "description = \"meandering range at H_bar 15 and 33, eps %g-%g, %s seeds, each option\"\n\n"
                "[set]\n\"deploy.speed\" = %r\n\"numerics.dl\" = 0.01\n\n"
                % (camp, min(scan_eps, default=0), max(scan_eps, default=0),
                   "three" if camp == "selection-from-straight" else "two", SCAN_V)]
        # the first campaign's order (seed, eps, H_bar); the later ones run each point's seeds together
        order = ([(seed, eps, h) for seed in SCAN_SEEDS for eps in scan_eps for h in SCAN_H[::-1]] if camp == "selection"
                 else [(seed, eps, h) for eps in scan_eps for h in SCAN_H[::-1] for seed in SCAN_SEEDS])
        if camp == "selection-from-straight":
            order += [(seed, eps, h) for seed in STRAIGHT_SEEDS[len(SCAN_SEEDS):] for eps in scan_eps for h in SCAN_H[::-1]]
        for seed, eps, h in order:
            for name, opts in scan_opts.items():
                pt = {"H_bar": h, "eps": eps, "run.seed": seed, "run.duration": _duration(h, SCAN_V)}
                scan.append(f"# {name}\n" + _point(opts(pt) if callable(opts) else {**pt, **opts}) + "\n")
        files = ([] if camp == "selection-from-straight" else [(f"{camp}-fig3b.toml", fig)]) + ([(f"{camp}-scan.toml", scan)] if scan_opts else [])
        probes = {"selection-dyn": (DYN_PROBE, DYN_OPTIONS), "selection-twist": (TWIST_PROBE, TWIST_OPTIONS)}
        if camp in probes:
            probe_list, probe_opts = probes[camp]
            probe = [head, "[sweep]\nname = \"%s-probe\"\nscene = \"belt-meander\"\nbackend = \"der\"\nmode = \"list\"\n"
                     "description = \"the option where the baseline lays straight + loops\"\n\n"
                     "[set]\n\"deploy.speed\" = %r\n\"numerics.dl\" = 0.01\n\n" % (camp, SCAN_V)]
            for h, eps, seed, name in probe_list:
                probe.append(f"# {name}\n" + _point({"H_bar": h, "eps": eps, "run.seed": seed,
                                                     "run.duration": _duration(h, SCAN_V), **probe_opts[name]}) + "\n")
            files.append((f"{camp}-probe.toml", probe))
        for fname, text in files:
            path = SWEEPS / fname
            tmp = path.with_suffix(".tmp")
            tmp.write_text("".join(text).rstrip() + "\n")
            os.replace(tmp, path)
            out.append(path)
    return out


def campaign_of(sweep: str) -> str | None:
    """The campaign (CAMPAIGNS) of a sweep name, None if it is not one of this tool's."""
    for camp in CAMPAIGNS:
        if sweep in (f"{camp}-fig3b", f"{camp}-scan", f"{camp}-probe"):
            return camp
    return None


def option_of(params: dict, campaign: str = "selection") -> str:
    """The option name of a run from its parameters: the option of the campaign whose keys it has, every other
    option key (OPTION_DEFAULTS) at its default."""
    for name, opts in CAMPAIGNS[campaign][0].items():
        if callable(opts):  # the start campaign's point transforms, told apart by their keys
            if name == "from-coil" and params.get("belt.switch_time") is not None and params.get("belt.speed") == 0.0:
                return name
            if name == "from-straight" and params.get("belt.switch_time") is not None and params.get("belt.speed", 0.0) > 0:
                return name
            if name == "froude-x2" and params.get("belt.switch_time") is None and any(
                    math.isclose(params.get("deploy.speed", 0.0), 2 * v) for v in (SCAN_V, *(f[0] for f in FIG3B.values()))):
                return name
            continue
        want = {**OPTION_DEFAULTS, **opts}
        if all(params.get(k, OPTION_DEFAULTS.get(k)) == v for k, v in want.items()):
            return name
    return "other"


def read_trace(out_dir) -> np.ndarray:
    return np.loadtxt(Path(out_dir) / "trace.csv", delimiter=",", skiprows=1).reshape(-1, 2)


def trace_state(trace: np.ndarray, lgb: float, skip: float = SKIP) -> dict:
    """Loops, straight fraction and state of the trace after skip L_gb (coilbench.patterns metrics)."""
    from coilbench.patterns.classify import classify_trace
    from coilbench.patterns.metrics import trace_metrics
    length = float(np.sum(np.hypot(*np.diff(trace, axis=0).T))) / lgb
    if length < skip + 10:
        return {"length_bar": length, "loops": None, "straight": None, "state": "too short", "label5": None}
    m = trace_metrics(trace, lgb, steady_from=skip / length, straight_kappa_bar=STRAIGHT_K)
    loops, straight = int(m["loop_count"] or 0), float(m["straight_fraction"])
    state = ("straight + loops" if loops and straight > 0.5 else "wiggle" if not loops and straight < 0.3
             else "mixed")
    label5 = classify_trace(trace, lgb, steady_from=LABEL_SKIP / length).label
    return {"length_bar": length, "loops": loops, "straight": straight, "state": state, "label5": label5}


def collect(stores: list[Path]) -> list[dict]:
    from coilbench.sweep.store import ResultStore
    from solvers.closed_forms import amplitude_eq4, wavelength_eq6
    out, rows = [], []
    for path in stores:
        with ResultStore(path, create=False) as st:
            rows += st.rows(status=["ok"])
    for r in rows:
        camp = campaign_of(r["sweep"])
        if camp is None:
            continue
        p, d, m = r["params"], r["derived"], r["metrics"]
        lgb, eps, h = d["Lgb_m"], d["epsilon"], d["H_bar"]
        switched = p.get("belt.switch_time") is not None   # from-coil: the belt's speed after the switch
        if switched:
            eps = 1.0 - p["belt.speed_after"] / p["deploy.speed"]
        rec = {"sweep": r["sweep"], "campaign": camp, "option": option_of(p, camp), "seed": p["run.seed"],
               "H_bar": h, "eps": eps,
               "v": p["deploy.speed"], "vb": p["belt.speed_after"] if switched else p["belt.speed"],
               "pattern": m.get("pattern"),
               "A": m.get("amplitude_bar"), "lambda": m.get("wavelength_bar"),
               "R_loop": m.get("loop_radius_bar"),
               "A_eq4": float(amplitude_eq4(eps, h)), "lambda_eq6": float(wavelength_eq6(eps, h)),
               "cpu_s": r.get("wall_time_s"), "out_dir": r["out_dir"]}
        if r["sweep"].endswith("-fig3b"):
            rec["point"] = next(k for k, (v, vb, _) in FIG3B.items()   # by eps: froude-x2 scales v and vb
                                if math.isclose(1 - vb / v, 1 - rec["vb"] / rec["v"], abs_tol=1e-6))
        rec["skip"] = SKIP + (START_LGB if switched else 0.0)
        rec.update(trace_state(read_trace(r["out_dir"]), lgb, rec["skip"]))
        out.append(rec)
    # one record per (sweep, option, point, seed): a run that two stores hold (a sweep restarted in a new store)
    return list({(r["sweep"], r["option"], round(r["H_bar"], 3), round(r["eps"], 3), r["seed"]): r
                 for r in out}.values())


def _f(x, fmt="{:.2f}"):
    return "–" if x is None else fmt.format(x)


def _err(a, b):
    return "" if a is None else f" ({100 * (a / b - 1):+.0f} %)"


def _scan_options(recs: list[dict], camp: str) -> list[str]:
    """The options of a campaign's scan and probe runs: its scan options, then any other option its probe ran."""
    probe = [r["option"] for r in recs if r["campaign"] == camp and r["sweep"].endswith(("-scan", "-probe"))]
    return list(dict.fromkeys(list(CAMPAIGNS[camp][1]) + probe))


def tables(recs: list[dict], camp: str = "selection") -> str:
    all_recs = recs
    recs = [r for r in recs if r["campaign"] == camp]
    order = list(CAMPAIGNS[camp][0])
    scan_opts = _scan_options(recs, camp)
    # a later campaign's scan table shows the first campaign's baseline beside its options
    first = [] if camp == "selection" else [dict(r, option="baseline (first campaign)") for r in all_recs
                                            if r["campaign"] == "selection" and r["option"] == "baseline"
                                            and r["sweep"].endswith("-scan")]
    scan_cols = scan_opts + (["baseline (first campaign)"] if first else [])
    lines = [f"# Campaign {camp}\n", "## Fig. 3B points (H_bar 15.2, seed %d, %g L_gb deposited; state after %g L_gb)\n" % (FIG3B_SEED, DEPOSITED, SKIP),
             "| point (paper) | option | label (label after 5 L_gb) | state (loops, straight) | loop radius [L_gb] | A [L_gb] (Eq. 4) | lambda [L_gb] (Eq. 6) |",
             "|---|---|---|---|---|---|---|"]
    fig = sorted((r for r in recs if r["sweep"].endswith("-fig3b")), key=lambda r: (r["point"], order.index(r["option"])))
    for r in fig:
        lines.append(f"| {r['point']} ({FIG3B[r['point']][2]}, eps {r['eps']:.2f}) | {r['option']} | {r['pattern']} ({r['label5']}) | "
                     f"{r['state']} ({r['loops']}, {_f(r['straight'])}) | {_f(r['R_loop'])} | {_f(r['A'])}{_err(r['A'], r['A_eq4'])} | "
                     f"{_f(r['lambda'])}{_err(r['lambda'], r['lambda_eq6'])} |")
    lines += ["", "## Meandering-range scan (v = 2 cm/s, dl = 1 cm, dt = 10 ms; %g L_gb deposited; state after %g L_gb)\n"
              % (DEPOSITED, SKIP),
              "Per (H_bar, eps, seed): label / state (loops, straight fraction) / A, lambda where the label is "
              "meandering, with the error against Eqs. 4 and 6.\n",
              "| H_bar | eps | seed | Eq. 4 A, Eq. 6 lambda | " + " | ".join(scan_cols) + " |",
              "|---|---|---|---|" + "---|" * len(scan_cols)]
    scan = [r for r in recs if r["sweep"].endswith(("-scan", "-probe"))] + first
    keys = sorted({(round(r["H_bar"]), round(r["eps"], 3), r["seed"]) for r in scan if r not in first})
    for key in keys:
        cell = {r["option"]: r for r in scan if (round(r["H_bar"]), round(r["eps"], 3), r["seed"]) == key}
        any_r = next(iter(cell.values()))
        row = f"| {key[0]} | {key[1]:g} | {key[2]} | {any_r['A_eq4']:.2f}, {any_r['lambda_eq6']:.2f} |"
        for o in scan_cols:
            r = cell.get(o)
            if r is None:
                row += " not run |"
                continue
            al = (f"; A {_f(r['A'])}{_err(r['A'], r['A_eq4'])}, lambda {_f(r['lambda'])}{_err(r['lambda'], r['lambda_eq6'])}"
                  if r["pattern"] == "meandering" and r["A"] is not None and r["lambda"] is not None else "")
            row += f" {r['pattern']} / {r['state']} ({r['loops']}, {_f(r['straight'])}){al} |"
        lines.append(row)
    # changes of state against the baselines, same point and seed: this campaign's base (CAMPAIGN_BASE) and the
    # first campaign's baseline (earlier code)
    lines += ["", "## State changed against the baseline (same point, same seed)\n",
              "| option | against | runs compared | label changed | state changed | straight + loops (option / baseline) |",
              "|---|---|---|---|---|---|"]
    def k(r):
        return ("fig3b" if r["sweep"].endswith("-fig3b") else "scan", round(r["H_bar"], 3), round(r["eps"], 3), r["seed"])
    bases = list(dict.fromkeys([CAMPAIGN_BASE[camp], ("selection", "baseline")]))
    for bc, bo in bases:
        base = {k(r): r for r in all_recs if r["campaign"] == bc and r["option"] == bo}
        for o in order:
            if (bc, bo) == (camp, o):
                continue
            pairs = [(r, base[k(r)]) for r in recs if r["option"] == o and k(r) in base]
            if not pairs:
                continue
            nl = sum(a["pattern"] != b["pattern"] for a, b in pairs)
            ns = sum(a["state"] != b["state"] for a, b in pairs)
            sl = (sum(a["state"] == "straight + loops" for a, _ in pairs),
                  sum(b["state"] == "straight + loops" for _, b in pairs))
            lines.append(f"| {o} | {bo} ({bc}) | {len(pairs)} | {nl} | {ns} | {sl[0]} / {sl[1]} |")
    return "\n".join(lines) + "\n"


def figures(recs: list[dict], fig_dir: Path, camp: str = "selection") -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from solvers.closed_forms import amplitude_eq4, wavelength_eq6
    out = []
    recs = [r for r in recs if r["campaign"] == camp]
    order = list(CAMPAIGNS[camp][0])
    scan_opts = _scan_options(recs, camp)
    stem = camp.replace("-", "_")
    fig3b = [r for r in recs if r["sweep"].endswith("-fig3b")]
    if fig3b:
        opts = [o for o in order if any(r["option"] == o for r in fig3b)]
        fig, axes = plt.subplots(len(opts), 4, figsize=(16, 2.2 * len(opts)), squeeze=False)
        for r in fig3b:
            ax = axes[opts.index(r["option"]), list(FIG3B).index(r["point"])]
            tr = read_trace(r["out_dir"]) / LGB
            ax.plot(tr[:, 0], tr[:, 1], lw=0.6)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{r['point']} {r['option']}: {r['pattern']} / {r['state']}", fontsize=8)
            ax.tick_params(labelsize=6)
        for ax in axes[-1]:
            ax.set_xlabel("x_belt / L_gb", fontsize=7)
        for ax in axes[:, 0]:
            ax.set_ylabel("y / L_gb", fontsize=7)
        fig.suptitle(f"Fig. 3B points (H_bar 15.2, seed {FIG3B_SEED}) with each option; the trace starts at x = 0 (right), the nozzle moves to -x in the belt frame", fontsize=10)
        fig.tight_layout()
        out.append(_save(fig, fig_dir / f"{stem}_fig3b_traces.png"))
        plt.close(fig)
    scan = [r for r in recs if r["sweep"].endswith(("-scan", "-probe"))]
    for h in SCAN_H:
        rs = sorted((r for r in scan if round(r["H_bar"]) == h),
                    key=lambda r: (r["eps"], r["seed"], scan_opts.index(r["option"])))
        if not rs:
            continue
        fig, axes = plt.subplots(len(rs), 1, figsize=(14, 0.62 * len(rs) + 0.6), squeeze=False)
        for ax, r in zip(axes[:, 0], rs):
            tr = read_trace(r["out_dir"]) / LGB
            s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))])
            colour = "C3" if r["state"] == "straight + loops" else "C0" if r["state"] == "wiggle" else "C2"
            ax.plot(tr[:, 0], tr[:, 1], lw=0.6, color=colour)
            k = np.searchsorted(s, r.get("skip", SKIP))
            if k < len(tr):
                ax.plot(tr[k, 0], tr[k, 1], "k|", ms=8)
            ax.set_ylim(-4, 4)
            ax.set_yticks([])
            ax.tick_params(labelsize=6)
            ax.text(1.005, 0.5, f"eps {r['eps']:.2f} s{r['seed']} {r['option']}\n{r['pattern']} / {r['state']}",
                    transform=ax.transAxes, fontsize=6, va="center")
        axes[-1, 0].set_xlabel("x_belt / L_gb (y range -4..4 L_gb per strip; | marks where the state is read: %g L_gb of "
                               "trace, %g after a static-coil start)" % (SKIP, SKIP + START_LGB), fontsize=7)
        fig.suptitle(f"Scan at H_bar {h:g}: red straight + loops, blue wiggle, green mixed", fontsize=9)
        fig.tight_layout(rect=(0, 0, 0.88, 0.99))
        out.append(_save(fig, fig_dir / f"{stem}_scan_h{h:g}_traces.png"))
        plt.close(fig)
    if scan:
        fig, axes = plt.subplots(2, len(SCAN_H), figsize=(5 * len(SCAN_H), 7), squeeze=False)
        e = np.linspace(0.02, 0.55, 100)
        marks = {"baseline": "o", "coulomb": "s", "vib": "^", "baseline-now": "o", "bdf2": "s", "kv-0.2": "^",
                 "bdf2-kv-0.1": "D", "from-coil": "v", "froude-x2": "s", "nozzle-free": "P"}
        for j, h in enumerate(SCAN_H):
            axes[0, j].plot(e, amplitude_eq4(e, h), "k-", lw=1, label="Eq. 4")
            axes[1, j].plot(e, wavelength_eq6(e, h), "k-", lw=1, label="Eq. 6")
            for i, o in enumerate(scan_opts):
                rs = [r for r in scan if round(r["H_bar"]) == h and r["option"] == o and r["A"] is not None]
                for r in rs:
                    filled = r["pattern"] == "meandering"
                    x = r["eps"] * (1 + 0.03 * (i - 1))
                    kw = dict(marker=marks.get(o, "x"), color=f"C{i}", ls="none",
                              mfc=f"C{i}" if filled else "none", label=o if r is rs[0] else None)
                    axes[0, j].plot(x, r["A"], **kw)
                    if r["lambda"] is not None:
                        axes[1, j].plot(x, r["lambda"], **kw)
            _a_lambda_axes(axes[:, j], f"H_bar {h:g}", "eps", 25)
        fig.suptitle("Sinusoid fit (last 70 % of the trace): filled = labelled meandering, open = other labels",
                     fontsize=9)
        fig.tight_layout()
        out.append(_save(fig, fig_dir / f"{stem}_scan_A_lambda.png"))
        plt.close(fig)
    return out


def _a_lambda_axes(pair, title: str, xlabel: str, lambda_max: float) -> None:
    """Titles, labels and legend of an (A, lambda) column of axes against eps."""
    pair[0].set_title(title, fontsize=9)
    pair[0].set_ylabel("A / L_gb")
    pair[1].set_ylabel("lambda / L_gb")
    pair[1].set_xlabel(xlabel)
    pair[1].set_ylim(0, lambda_max)
    pair[0].legend(fontsize=7)


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path


def report(stores: list[Path], out: Path) -> None:
    recs = collect(stores)
    out.mkdir(parents=True, exist_ok=True)
    camps = [c for c in CAMPAIGNS if any(r["campaign"] == c for r in recs)]
    text = "\n".join(tables(recs, c) for c in camps)
    for name, data in (("report.md", text), ("report.json", json.dumps(recs, indent=1, default=float))):
        tmp = out / (name + ".tmp")
        tmp.write_text(data)
        os.replace(tmp, out / name)
    print(text)
    for c in camps:
        for p in figures(recs, ROOT / "docs" / "figures", c):
            print(p)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("spec", help="write coilbench/sweeps/selection-*.toml")
    rr = sub.add_parser("ramp-report", help="the ramp campaign's tables and figures")
    rr.add_argument("--store", action="append", help="result store (repeatable; default: runs/selection-ramp-der.sqlite, "
                    "runs/selection-ramp-mujoco.sqlite)")
    rr.add_argument("--out", default=str(ROOT / "runs" / "selection-ramp"))
    rp = sub.add_parser("report", help="tables and figures from the store")
    rp.add_argument("--store", action="append", help="result store (repeatable; default: runs/selection.sqlite, "
                    "runs/selection-scan.sqlite, runs/selection-dyn.sqlite, runs/selection-dyn-scan.sqlite, "
                    "runs/selection-start.sqlite, runs/selection-twist.sqlite, runs/selection-twist-probe.sqlite, "
                    "runs/selection-from-straight.sqlite)")
    rp.add_argument("--out", default=str(ROOT / "runs" / "selection"))
    a = ap.parse_args(argv)
    if a.cmd == "spec":
        for p in write_specs() + write_ramp_specs():
            print(p)
    elif a.cmd == "ramp-report":
        stores = a.store or [str(ROOT / "runs" / f"selection-ramp-{b}.sqlite") for b in RAMP_BACKENDS]
        ramp_report([Path(s) for s in stores if Path(s).exists()], Path(a.out))
    else:
        stores = a.store or [str(ROOT / "runs" / n) for n in ("selection.sqlite", "selection-scan.sqlite",
                                                              "selection-dyn.sqlite", "selection-dyn-scan.sqlite",
                                                              "selection-dyn-probe.sqlite", "selection-start.sqlite",
                                                              "selection-twist.sqlite", "selection-twist-probe.sqlite",
                                                              "selection-from-straight.sqlite")]
        report([Path(s) for s in stores if Path(s).exists()], Path(a.out))


if __name__ == "__main__":
    main()
