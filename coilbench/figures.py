"""The coiling study's figures, drawn from whatever runs a results store holds, as PNG files.

Each figure takes the finished ('ok') runs of the store (optionally one sweep), plots them, overlays
what the seed gives (the paper's fits and reference points; the seed has no tabulated data points),
and returns the numbers it fitted. A selection without suitable runs is an error and writes nothing.

Names (``coilbench figure --list``):
    phase-v-vb       Fig. 3A   pattern of each run in (v, vb); boundary lines vb = (1 - eps_b) v
    phase-kappa-eps  Fig. S5A  pattern in (kappa_n_bar, eps)
    phase-h-eps      Fig. S5B  pattern in (H_bar, eps)
    coil-radius      Fig. 2C   R_C against R_n = 1/kappa_n_bar, with Eq. 3
    inversion-length Fig. 2D   L_inv against H_bar, slope fitted per kappa_n_bar
    meander-eps      Fig. 4C-D A and lambda against eps, with Eqs. 4-6
    tau-eps          Fig. 4E   decay length tau against eps, exponent fitted per (L_gb, H_bar)
    onset-lgb-h      Fig. 4F   lambda_0 against L_gb and against H_bar; D1 and beta fitted
    curvature        Fig. 5A-B A0 and lambda_0 against R_n; B1, B2 and kappa_c fitted

Metrics read from each run's summary (names of the DER belt backend): pattern, amplitude_bar,
wavelength_bar, coil_radius_bar, inversion_length_bar, decay_length_bar (or tau_bar). A run without a
``pattern`` metric is classified from its trace.csv by :mod:`coilbench.patterns.classify`.
Lengths are in units of L_gb; speeds in cm/s on the (v, vb) axes.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import fits  # noqa: E402
from .analysis import meander_regularity, trace_analysis  # noqa: E402
from .backends import is_synthetic  # noqa: E402
from solvers import closed_forms  # noqa: E402

PATTERN_COLORS = {"straight": "#777777", "meandering": "#1f77b4", "stretched coiling": "#2ca02c",
                  "alternating loops": "#ff7f0e", "translated coiling": "#d62728", "static coiling": "#9467bd",
                  "other": "#000000"}
PAPER_POINTS_V_VB = [("I", 2.3, 2.0), ("II", 4.5, 3.0), ("III", 2.0, 1.0), ("IV", 2.0, 0.6)]  # cm/s, Fig. 3B
PAPER_TAU = [(3.3, 33, 0.49, 0.05), (3.3, 15, 0.47, 0.06), (1.8, 28, 0.47, 0.05)]  # Lgb cm, H_bar, a, err


@dataclass
class FigureResult:
    """path: the PNG written; numbers: fitted values as text (name -> 'value ± error'); notes: caveats."""
    name: str
    path: Path
    n_runs: int
    numbers: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _metric(row, *names):
    for n in names:
        v = row["metrics"].get(n)
        if v is not None:
            return v
    if "pattern" in names:
        return _classified(row)
    return None


def _from_trace(row, key, compute):
    """compute(trace, derived) of a run's trace.csv, cached in the row under key; None without a readable trace."""
    if key in row:
        return row[key]
    res = None
    f = row.get("files", {}).get("trace")
    if f and Path(f).is_file() and row["derived"].get("Lgb_m"):
        try:
            res = compute(np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2), row["derived"])
        except Exception:  # an unreadable trace leaves the run without the value, never breaks a figure
            res = None
    row[key] = res
    return res


def _classified(row):
    """The pattern of a run without a 'pattern' metric, from its trace.csv and the classifier (cached)."""
    return _from_trace(row, "_pattern", lambda tr, d: trace_analysis(tr, d["Lgb_m"])["pattern"])


def _num(row, *names):
    v = _metric(row, *names)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def _key(row):
    """Group of (L_gb [cm], H_bar, kappa_n_bar) rounded for grouping runs of one configuration."""
    d = row["derived"]
    return (round(100 * d["Lgb_m"], 2), round(d.get("H_bar") or 0.0, 1), round(d.get("kappa_n_bar") or 0.0, 3))


def _empty_note(ax, text="no suitable runs in the store"):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


_SOURCE_NOTE = {"text": ""}  # set by draw(): which backends the store's runs came from


def _legend(ax, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=kw.pop("fontsize", 6), loc=kw.pop("loc", "best"), **kw)


def _finish_panels(fig, path: Path, *panels) -> None:
    """Label each panel (ax, xlabel, ylabel, title), add its legend, save the figure."""
    for ax, xlabel, ylabel, title in panels:
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=8)
        _legend(ax)
    _save(fig, path)


def _save(fig, path) -> None:
    """Finish and write the figure: to ``path`` atomically, or into an open binary file (PNG)."""
    fig.tight_layout()
    if _SOURCE_NOTE["text"]:
        fig.text(0.995, 0.005, _SOURCE_NOTE["text"], ha="right", va="bottom", fontsize=6, color="0.35")
    if hasattr(path, "write"):
        fig.savefig(path, format="png", dpi=120)
    else:
        from .paths import save_figure
        save_figure(fig, path, dpi=120)
    plt.close(fig)


def _pattern_scatter(ax, xs, ys, labels, marker="o", size=36, offset=(0.0, 0.0)):
    xs, ys, labels = np.asarray(xs, float), np.asarray(ys, float), np.asarray(labels, dtype=object)
    for lab in dict.fromkeys(labels):
        m = labels == lab
        ax.scatter(xs[m] + offset[0], ys[m] + offset[1], s=size, c=PATTERN_COLORS.get(lab, PATTERN_COLORS["other"]),
                   marker=marker, edgecolors="k", linewidths=0.4, zorder=3)
    ax._coilbench_patterns = getattr(ax, "_coilbench_patterns", set()) | set(labels)


def _legend_patterns(ax, extra=()):
    """One colour patch per pattern present (whatever the marker), plus extra (handle, label) pairs."""
    from matplotlib.patches import Patch
    present = getattr(ax, "_coilbench_patterns", set())
    order = list(fits.PATTERN_ORDER) + sorted(p for p in present if p not in fits.PATTERN_ORDER)
    handles = [Patch(facecolor=PATTERN_COLORS.get(p, PATTERN_COLORS["other"]), edgecolor="k", label=p)
               for p in order if p in present]
    handles += list(extra)
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="best")


# ------------------------------------------------------------------------------------ figures

def _boundary_line(ax, b, vmax: float, ls: str, tag: str = "") -> None:
    """The boundary vb = (1 - eps_b) v of a :class:`fits.Boundary`, labelled at the right edge."""
    vv = np.array([0, vmax])
    ax.plot(vv, (1 - b.eps) * vv, ls, lw=0.8, color="0.3")
    ax.text(vmax * 0.99, (1 - b.eps) * vmax, f"{tag}ε={b.eps:.3f}±{b.half_width:.3f}", fontsize=6,
            ha="right", va="bottom", color="0.2", backgroundcolor=(1, 1, 1, 0.7))


# scene keys that vary between the runs of one (v, vb) phase sweep: the two speeds, the duration (a hysteresis
# run injects a fixed arclength, so run.duration = lgb_per_run / v) and the state a chained run starts from
_PHASE_SWEEP_KEYS = ("deploy.speed", "belt.speed", "run.duration", "run.initial_state")


def phase_sweep_runs(rows) -> tuple[list[dict], list[str]]:
    """The runs of one (v, vb) phase sweep among ``rows`` (a store may hold other sweeps) and notes naming what
    was left out. Kept: straight rods with a pattern; the runs of hysteresis chains when there are any (a run
    started from scratch follows another protocol than a branch); of one configuration (every scene parameter
    but those of _PHASE_SWEEP_KEYS), the one with the most runs."""
    import json
    cand = [r for r in rows if r["params"].get("deploy.speed") is not None
            and not r["derived"].get("kappa_n_bar") and _metric(r, "pattern")]  # straight rods
    notes = []
    chained = [r for r in cand if r.get("direction") in ("up", "down")]
    if chained and len(chained) < len(cand):
        other = sorted({r.get("sweep", "?") for r in cand if r.get("direction") not in ("up", "down")})
        notes.append(f"left out {len(cand) - len(chained)} runs not on a hysteresis branch (sweeps: {', '.join(other)})")
        cand = chained

    def config(r):
        return json.dumps({k: v for k, v in r["params"].items() if k not in _PHASE_SWEEP_KEYS}, sort_keys=True,
                          default=str)
    groups = defaultdict(list)
    for r in cand:
        groups[config(r)].append(r)
    if len(groups) <= 1:
        return cand, notes
    best_key = max(groups, key=lambda k: len(groups[k]))
    best = groups[best_key][0]["params"]
    for k, g in groups.items():
        if k == best_key:
            continue
        p = g[0]["params"]
        diff = sorted(n for n in set(p) | set(best) if n not in _PHASE_SWEEP_KEYS and p.get(n) != best.get(n))
        notes.append(f"left out {len(g)} runs of another configuration (sweeps: "
                     f"{', '.join(sorted({r.get('sweep', '?') for r in g}))}; "
                     + ", ".join(f"{n} = {p.get(n)!r} vs {best.get(n)!r}" for n in diff[:4]) + ")")
    return groups[best_key], notes


def fig_phase_v_vb(rows, path) -> FigureResult:
    res = FigureResult("phase-v-vb", path, 0)
    pts, res.notes = phase_sweep_runs(rows)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    vmax = 5.0
    if pts:
        up = [r for r in pts if r["direction"] == "up"]
        down = [r for r in pts if r["direction"] == "down"]
        single = [r for r in pts if r["direction"] not in ("up", "down")]
        for grp, mk, off in ((up, "^", -0.03), (down, "v", 0.03), (single, "o", 0.0)):
            if grp:
                _pattern_scatter(ax, [100 * r["params"]["deploy.speed"] for r in grp],
                                 [100 * r["params"]["belt.speed"] for r in grp],
                                 [_metric(r, "pattern") for r in grp], marker=mk, size=22, offset=(off, 0))
        vmax = max(vmax, 1.35 * max(100 * r["params"]["deploy.speed"] for r in pts))  # labels right of the data
        res.n_runs = len(pts)
        eps = [r["derived"]["epsilon"] for r in pts]
        labs = [_metric(r, "pattern") for r in pts]
        branches = [(d, g) for d, g in (("up", up), ("down", down)) if g]
        both = len(branches) == 2
        for b in fits.phase_boundaries(eps, labs):
            res.numbers[f"eps boundary {b.lower} | {b.upper}"] = (f"{b.eps:.4f} ± {b.half_width:.4f}"
                                                                  + (" (multistable overlap)" if b.overlap else ""))
            if not both:
                _boundary_line(ax, b, vmax, "--")
        # hysteresis: each branch's own boundaries, pooled over v and per v (a line through the origin has the
        # same eps at every v); drawn dashed (vb stepped up) and dotted (stepped down)
        per_branch = {d: fits.phase_boundaries([r["derived"]["epsilon"] for r in grp],
                                               [_metric(r, "pattern") for r in grp]) for d, grp in branches} if both else {}
        same = ({(b.lower, b.upper, b.eps, b.half_width) for b in per_branch["up"]}
                & {(b.lower, b.upper, b.eps, b.half_width) for b in per_branch["down"]}) if both else set()
        for d, grp in branches if both else []:
            for b in per_branch[d]:
                res.numbers[f"{d} branch: eps boundary {b.lower} | {b.upper}"] = (
                    f"{b.eps:.4f} ± {b.half_width:.4f}" + (" (multistable overlap)" if b.overlap else ""))
                key = (b.lower, b.upper, b.eps, b.half_width)
                if key not in same:
                    _boundary_line(ax, b, vmax, "--" if d == "up" else ":", tag="↑" if d == "up" else "↓")
                elif d == "up":   # the same boundary on both branches: one line
                    _boundary_line(ax, b, vmax, "-.", tag="↑↓")
            for v in sorted({r["params"]["deploy.speed"] for r in grp}):
                gv = [r for r in grp if r["params"]["deploy.speed"] == v]
                for b in fits.phase_boundaries([r["derived"]["epsilon"] for r in gv],
                                               [_metric(r, "pattern") for r in gv]):
                    res.numbers[f"{d} branch, v = {100 * v:g} cm/s: eps boundary {b.lower} | {b.upper}"] = (
                        f"{b.eps:.4f} ± {b.half_width:.4f}" + (" (multistable overlap)" if b.overlap else ""))
        lines = fits.boundary_lines([r["params"]["deploy.speed"] for r in pts],
                                    [r["params"]["belt.speed"] for r in pts], labs)
        for (lo, hi), fr in lines.items():
            if fr.status is fits.FitStatus.OK:
                res.numbers[f"line {lo} | {hi}: intercept vb(v=0) [cm/s]"] = (
                    f"{100 * fr['c']:.4f} ± {100 * fr.stderr['c']:.4f} (0 = through the origin)")
    else:
        _empty_note(ax)
    vv = np.array([0, vmax])
    ax.plot(vv, vv, "-", color="0.6", lw=0.8)
    ax.text(vmax * 0.12, vmax * 0.16, "ε = 0 (v = vb)", fontsize=7, color="0.4", rotation=38)
    for lab, v, vb in PAPER_POINTS_V_VB:
        ax.scatter(v, vb, marker="*", s=260, facecolors="none", edgecolors="0.3", linewidths=0.8, zorder=2)
        ax.annotate(f"paper {lab}", (v, vb), textcoords="offset points", xytext=(5, -10), fontsize=7)
    ax.set_xlim(0, vmax)
    ax.set_ylim(0, vmax)
    ax.set_xlabel("v, injection speed [cm/s]")
    ax.set_ylabel("vb, belt speed [cm/s]")
    ax.set_title("Fig. 3A: patterns in (v, vb); boundaries vb = (1 - ε) v\n(dashed: vb up, dotted: vb down, "
                 "dash-dot: both)"
                 if any(r["direction"] == "down" for r in pts) else
                 "Fig. 3A: patterns in (v, vb); dashed: boundaries vb = (1 - ε) v", fontsize=9)
    from matplotlib.lines import Line2D
    extra = []
    if any(r["direction"] in ("up", "down") for r in pts):
        extra += [Line2D([], [], ls="", marker="^", mfc="w", mec="k", label="vb stepped up"),
                  Line2D([], [], ls="", marker="v", mfc="w", mec="k", label="vb stepped down")]
    extra.append(Line2D([], [], ls="", marker="*", ms=12, mfc="none", mec="0.3", label="paper's Fig. 3B points I-IV"))
    _legend_patterns(ax, extra=extra)
    _save(fig, path)
    return res


def _phase_xy(name, rows, path, xkey, xlabel, title, extra: Callable | None = None,
              straight_only: bool = False) -> FigureResult:
    res = FigureResult(name, path, 0)
    pts = [r for r in rows if _metric(r, "pattern") and r["derived"].get("epsilon") is not None
           and r["derived"].get(xkey) is not None and not (straight_only and r["derived"].get("kappa_n_bar"))]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if pts:
        xs = [r["derived"][xkey] for r in pts]
        ys = [r["derived"]["epsilon"] for r in pts]
        _pattern_scatter(ax, xs, ys, [_metric(r, "pattern") for r in pts])
        res.n_runs = len(pts)
        by_x = defaultdict(list)
        for r in pts:
            by_x[round(r["derived"][xkey], 3)].append(r)
        for x, grp in sorted(by_x.items()):
            for b in fits.phase_boundaries([r["derived"]["epsilon"] for r in grp], [_metric(r, "pattern") for r in grp]):
                ax.plot([x], [b.eps], "_", ms=14, color="k")
                res.numbers[f"{xkey}={x:g}: eps boundary {b.lower} | {b.upper}"] = f"{b.eps:.3f} ± {b.half_width:.3f}"
    else:
        _empty_note(ax)
    if extra:
        extra(ax)
    ax.set_ylim(0, 1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("ε = (v - vb)/v")
    ax.set_title(title, fontsize=9)
    _legend_patterns(ax)
    _save(fig, path)
    return res


def fig_phase_kappa_eps(rows, path):
    def extra(ax):
        ax.axvline(0.17, ls=":", color="0.4")
        ax.text(0.175, 0.03, "paper: translated coiling gone for κn ≳ 0.17;\n3-D patterns for κn ≳ 0.17, ε ≳ 0.7",
                fontsize=6, color="0.3")
    return _phase_xy("phase-kappa-eps", rows, path, "kappa_n_bar", "κ̄n = κn L_gb",
                     "Fig. S5A: patterns in (κ̄n, ε); bars: eps boundaries at each κ̄n", extra)


def fig_phase_h_eps(rows, path):
    def extra(ax):
        ax.text(0.02, 0.97, "paper: boundaries nearly vertical (H enters logarithmically)", transform=ax.transAxes,
                fontsize=6, va="top", color="0.3")
    return _phase_xy("phase-h-eps", rows, path, "H_bar", "H̄ = H / L_gb",
                     "Fig. S5B: patterns in (H̄, ε), straight rods; bars: eps boundaries at each H̄", extra,
                     straight_only=True)


FIG2C_H_BAR = 15.0          # the paper's Fig. 2C height
COIL_STARTUP_BAR = 20.0     # L_gb of trace left out besides H_bar (the initial rod laid down, the heel forming)


def coil_turn_radii(trace_xy, lgb: float, skip_bar: float) -> list[float]:
    """R_C as the paper's Fig. 2C inset suggests (a top view of the coil): the radius of each turn of the laid coil.

    trace_xy: (n, 2) [m]; lgb [m]; skip_bar: arclength left out at the start [L_gb]. The trace past skip_bar is
    split where the coiling direction reverses (monotone runs of the heading, :func:`patterns.metrics.turning_runs`,
    hysteresis pi), each run is cut into successive turns of 2 pi of heading, and each turn gets a geometric
    least-squares circle (:func:`patterns.metrics.circle_fit`). Returns the radii [L_gb] in laying order."""
    import math
    from .patterns.metrics import circle_fit, prepare_trace, turning_runs
    tr = np.asarray(trace_xy, dtype=float).reshape(-1, 2)
    if len(tr) < 10:
        return []
    pts, ds = prepare_trace(tr, lgb)[:2]
    pts = pts[np.arange(len(pts)) * ds >= skip_bar]
    if len(pts) < 10:
        return []
    d = np.diff(pts, axis=0)
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    radii = []
    for a, b in turning_runs(theta):
        start = a
        for i in range(a + 1, b + 1):   # a turn ends where the heading has turned by 2 pi since its start
            if abs(theta[i] - theta[start]) >= 2 * math.pi:
                if i - start >= 10:
                    radii.append(float(circle_fit(pts[start:i + 1], geometric=True)[1]))
                start = i
    return radii


def _turn_radii(row):
    """coil_turn_radii of a run's trace.csv past H_bar + COIL_STARTUP_BAR (cached in the row); None without a trace."""
    return _from_trace(row, "_turn_radii", lambda tr, d: coil_turn_radii(
        tr, d["Lgb_m"], (d.get("H_bar") or 0.0) + COIL_STARTUP_BAR))


def fig_coil_radius(rows, path) -> FigureResult:
    """Fig. 2C at H_bar = FIG2C_H_BAR: R_C against R_n. R_C is the median of the turn radii (coil_turn_radii), with
    their quartiles; runs without a trace have only the one circle fitted to the whole steady part
    (``coil_radius_bar``), drawn as open circles beside it."""
    res = FigureResult("coil-radius", path, 0)
    static = [r for r in rows if _num(r, "coil_radius_bar") is not None]
    sel = [r for r in static if abs((r["derived"].get("H_bar") or 0.0) - FIG2C_H_BAR) < 0.5]
    others = sorted({round(r["derived"].get("H_bar") or 0.0, 1) for r in static} - {FIG2C_H_BAR})
    if len(sel) < len(static):
        res.notes.append(f"left out: {len(static) - len(sel)} static runs at H_bar "
                         f"{', '.join(f'{h:g}' for h in others)} (Fig. 2C is at H_bar = {FIG2C_H_BAR:g})")
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    rn = np.linspace(0.6, 12, 300)
    ax.plot(rn, closed_forms.coil_radius_eq3(1 / rn), "-", color="k", lw=1, label="Eq. 3: κC(κC - κn)² = 1/8")
    ax.axhline(2.0, ls=":", color="0.5", lw=0.8)
    ax.text(7.5, 2.02, "R̄C = 2 (κn = 0)", ha="center", va="bottom", fontsize=7, color="0.4")
    x_inf = 13.5   # where kappa_n = 0 (R_n = inf) is drawn, past the R_n axis
    if sel:
        res.n_runs = len(sel)
        k = np.array([r["derived"]["kappa_n_bar"] or 0.0 for r in sel])
        x = np.where(k > 0, 1 / np.maximum(k, 1e-12), x_inf)
        eq3 = closed_forms.coil_radius_eq3(k)
        one = np.array([_num(r, "coil_radius_bar") for r in sel])
        turns = [_turn_radii(r) or [] for r in sel]
        has = np.array([len(t) > 0 for t in turns])
        ax.plot(x, one, "o", mfc="none", color="0.45", ms=5, label="one circle over the steady part (coil_radius_bar)")
        if has.any():
            med = np.array([np.median(t) if t else np.nan for t in turns])
            q = np.array([np.percentile(t, [25, 75]) if t else [np.nan, np.nan] for t in turns])
            ax.errorbar(x[has], med[has], yerr=[med[has] - q[has, 0], q[has, 1] - med[has]], fmt="o", color="C0",
                        capsize=2, label="R̄C: median of the turns' circles (bars: quartiles)")
            for name, m in (("R_C (median of turns)", med), ("coil_radius_bar (one circle)", one)):
                ok = has & (k > 0)
                if ok.any():
                    dev = m[ok] / eq3[ok] - 1
                    res.numbers[f"{name}: |R_C/Eq.3 - 1| over curved rods"] = (
                        f"{np.min(np.abs(dev)):.3f} to {np.max(np.abs(dev)):.3f} ({int(ok.sum())} runs)")
            z = has & (k == 0)
            if z.any():
                res.numbers["R_C (median of turns) at kappa_n = 0 (Eq. 3: 2)"] = (
                    f"{np.mean(med[z]):.3f} ({int(z.sum())} runs, {sum(len(t) for t, h in zip(turns, z) if h)} turns)")
            res.numbers["turns measured per run"] = ", ".join(str(len(t)) for t in turns)
        else:
            dev = one[k > 0] / eq3[k > 0] - 1
            if dev.size:
                res.numbers["coil_radius_bar (one circle): |R_C/Eq.3 - 1| over curved rods"] = (
                    f"{np.min(np.abs(dev)):.3f} to {np.max(np.abs(dev)):.3f} ({dev.size} runs)")
        if (k == 0).any():
            z = one[k == 0]
            res.numbers["coil_radius_bar (one circle) at kappa_n = 0 (Eq. 3: 2)"] = (
                f"{np.mean(z):.3f} ± {np.std(z) / max(len(z) ** 0.5, 1):.3f}")
    else:
        _empty_note(ax)
    ax.set_xlabel("R̄n = 1/κ̄n")
    ax.set_ylabel("R̄C = RC / L_gb")
    ax.set_xticks([0, 2, 4, 6, 8, 10, 12, x_inf], ["0", "2", "4", "6", "8", "10", "12", "∞"])
    ax.axvline(0.5 * (rn.max() + x_inf), color="0.8", lw=0.6)
    ax.set_xlim(0, 14.0)
    ax.set_ylim(0, 2.6)
    ax.set_title(f"Fig. 2C: static coil radius against natural radius, H̄ = {FIG2C_H_BAR:g}", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    _save(fig, path)
    return res


def fig_inversion_length(rows, path) -> FigureResult:
    res = FigureResult("inversion-length", path, 0)
    pts = [r for r in rows if _num(r, "inversion_length_bar") is not None and r["derived"].get("H_bar")]
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    if pts:
        res.n_runs = len(pts)
        groups = defaultdict(list)
        for r in pts:
            groups[round(r["derived"]["kappa_n_bar"] or 0.0, 3)].append((r["derived"]["H_bar"],
                                                                          _num(r, "inversion_length_bar")))
        for i, (k, g) in enumerate(sorted(groups.items())):
            x, y = np.array(g).T
            ax.plot(x, y, "o", color=f"C{i}", label=f"κ̄n = {k:g}")
            fr = fits.fit_slope(x, y)
            if fr.status is fits.FitStatus.OK:
                xx = np.linspace(0, x.max() * 1.05, 10)
                ax.plot(xx, fr["m"] * xx, "-", color=f"C{i}", lw=0.8)
                res.numbers[f"kappa_n_bar={k:g}: L_inv slope dL_inv/dH_bar"] = fr.text("m")
    else:
        _empty_note(ax)
    ax.text(0.02, 0.97, "L̄inv = θ̄'c R̄C H̄ (paper: linear in H̄; inversions for κ̄n ≳ 0.3)",
            transform=ax.transAxes, va="top", fontsize=7, color="0.3")
    ax.set_xlabel("H̄")
    ax.set_ylabel("L̄inv")
    ax.set_title("Fig. 2D: inversion length against height", fontsize=9)
    if pts:
        ax.legend(fontsize=7, loc="lower right")
    _save(fig, path)
    return res


def _regularity(row):
    """meander_regularity of a run's trace.csv (cached in the row), or None if the run has no trace."""
    if "_regularity" in row:
        return row["_regularity"]
    res = None
    f = row.get("files", {}).get("trace")
    lgb = row["derived"].get("Lgb_m")
    if f and Path(f).is_file() and lgb:
        tr = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
        res = meander_regularity(tr, lgb) if len(tr) > 10 else {"regular": False, "reason": "trace too short",
                                                                 "halves": []}
    row["_regularity"] = res
    return res


def _continued(rows) -> set[str]:
    """out_dirs of the runs that another run of ``rows`` continues (run.initial_state = their final state)."""
    starts = {str(Path(p).resolve().parent) for r in rows
              if (p := r.get("params", {}).get("run.initial_state"))}
    return {r["out_dir"] for r in rows if r.get("out_dir") and str(Path(r["out_dir"]).resolve()) in starts}


def meander_groups(rows, excluded: list | None = None):
    """(Lgb cm, H_bar, kappa_n_bar) -> list of (eps, A, lambda) for meandering runs.

    A run counts if its pattern is 'meandering' (or unknown) and, when it has a trace, the meander is
    regular over the analysed window (:func:`meander_regularity`). Every run of the group counts (several
    seeds at one eps are separate points), except a run that another run continues (run.initial_state):
    one trajectory gives one point, from its latest part (the continuation's own trace, further from the
    start-up). excluded: if a list, gets (key, eps, seed, reason) for each run with amplitude and
    wavelength metrics, or continued, that was left out.
    """
    groups = defaultdict(list)
    continued = _continued(rows)
    for r in rows:
        a, lam, eps = _num(r, "amplitude_bar"), _num(r, "wavelength_bar"), r["derived"].get("epsilon")
        pat = _metric(r, "pattern")
        seed = r.get("params", {}).get("run.seed")
        if r.get("out_dir") in continued:
            if excluded is not None and eps is not None:
                excluded.append((_key(r), eps, seed, "continued by another run (that run's part is used)"))
            continue
        if eps is None or eps <= 0:
            continue
        if pat is not None and pat != "meandering":
            if excluded is not None:
                excluded.append((_key(r), eps, seed, f"pattern '{pat}'"))
            continue
        if a is None or lam is None:
            continue
        reg = _regularity(r)
        if reg is not None and not reg["regular"]:
            if excluded is not None:
                excluded.append((_key(r), eps, seed, f"irregular meander: {reg['reason']}"))
            continue
        groups[_key(r)].append((eps, a, lam))
    return groups


def onset_table(rows, excluded: list | None = None):
    """Per group with >= 3 meandering eps values: A0 (Eq. 4) and lambda_0 (intercept of Eq. 5), with errors.

    Every counted run is a point of the fits (several seeds at one eps: several points). excluded: as in
    :func:`meander_groups`."""
    out = {}
    for key, g in meander_groups(rows, excluded).items():
        if len({e for e, _, _ in g}) < 3:
            continue
        e, a, lam = np.array(sorted(g)).T
        fa = fits.fit_amplitude(e, a)
        fw = fits.fit_wavelength(e, lam, a0=fa["A0"] if fa.status is fits.FitStatus.OK else None)
        if fa.status is fits.FitStatus.OK and fw.status is fits.FitStatus.OK:
            out[key] = {"A0": fa, "lambda": fw, "n": len(e)}
    return out


MARKERS = "osD^vP*X<>"


def _styles(keys):
    """(colour, marker) per (L_gb, H_bar, ...) key: colour by H_bar, marker by L_gb."""
    hs = sorted({k[1] for k in keys})
    ls = sorted({k[0] for k in keys})
    return {k: (f"C{hs.index(k[1]) % 10}", MARKERS[ls.index(k[0]) % len(MARKERS)]) for k in keys}


def fig_meander_eps(rows, path) -> FigureResult:
    res = FigureResult("meander-eps", path, 0)
    groups = {k: g for k, g in meander_groups(rows).items() if k[2] == 0.0}  # straight rods (Fig. 4C-D)
    table = onset_table(rows)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    ee = np.linspace(0.001, 0.5, 200)
    if groups:
        sty = _styles(list(groups))
        for key, g in sorted(groups.items()):
            e, a, lam = np.array(sorted(g)).T
            res.n_runs += len(e)
            col, mk = sty[key]
            lab = f"Lgb={key[0]:g} cm, H̄={key[1]:g}"
            a1.plot(e, a, mk, color=col, label=lab, mfc="none")
            a2.plot(e, lam, mk, color=col, label=lab, mfc="none")
            a1.plot(ee, closed_forms.amplitude_eq4(ee, key[1]), ":", color=col, lw=0.8)
            a2.plot(ee, closed_forms.wavelength_eq6(ee, key[1]), ":", color=col, lw=0.8)
            if key in table:
                t = table[key]
                a1.plot(ee, t["A0"]["A0"] * np.sqrt(ee), "-", color=col, lw=0.6)
                a2.plot(ee, t["lambda"]["lambda0"] + t["lambda"]["slope"] * ee, "-", color=col, lw=0.6)
                a2.plot(ee, t["A0"]["A0"] * closed_forms.f_eps(ee), "--", color=col, lw=0.5)
                res.numbers[f"{lab}: A0"] = t["A0"].text("A0")
                res.numbers[f"{lab}: lambda_0"] = t["lambda"].text("lambda0")
                res.numbers[f"{lab}: C1, C2 (paper -2.48, 3.20)"] = (f"{t['lambda']['C1']:.3f}, {t['lambda']['C2']:.3f}")
                fp = fits.fit_amplitude(e, a, free_exponent=True)
                if fp.status is fits.FitStatus.OK:
                    res.numbers[f"{lab}: amplitude exponent (paper 1/2)"] = fp.text("p")
    else:
        _empty_note(a1)
        _empty_note(a2)
        for h, c in ((15, "0.3"), (33, "0.6")):
            a1.plot(ee, closed_forms.amplitude_eq4(ee, h), ":", color=c, label=f"paper Eq. 4/6, H̄={h}")
            a2.plot(ee, closed_forms.wavelength_eq6(ee, h), ":", color=c, label=f"paper Eq. 6, H̄={h}")
    a1.set_xlabel("ε")
    a1.set_ylabel("Ā (semi-amplitude / L_gb)")
    a1.set_title("Fig. 4C: amplitude; solid: A0 ε^½ fit, dotted: paper Eq. 4/6", fontsize=8)
    a2.set_xlabel("ε")
    a2.set_ylabel("λ̄")
    a2.set_title("Fig. 4D: wavelength; solid: linear fit, dashed: A0 f(ε) (S12), dotted: Eq. 6", fontsize=8)
    for ax in (a1, a2):
        ax.set_xlim(0, 0.5)
        ax.legend(fontsize=6, loc="best")
    _save(fig, path)
    return res


def fig_tau_eps(rows, path) -> FigureResult:
    res = FigureResult("tau-eps", path, 0)
    groups = defaultdict(list)
    for r in rows:
        t, e = _num(r, "decay_length_bar", "tau_bar"), r["derived"].get("epsilon")
        if t is not None and e is not None and e > 0 and t > 0:
            groups[_key(r)[:2]].append((e, t))
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    if groups:
        sty = _styles(list(groups))
        for key, g in sorted(groups.items()):
            e, t = np.array(sorted(g)).T
            res.n_runs += len(e)
            col, mk = sty[key]
            lab = f"Lgb={key[0]:g} cm, H̄={key[1]:g}"
            ax.loglog(e, t, mk, color=col, label=lab, mfc="none")
            fr = fits.fit_decay_exponent(e, t)
            if fr.status is fits.FitStatus.OK:
                ee = np.geomspace(e.min(), e.max(), 20)
                ax.loglog(ee, fr["C"] * ee ** -fr["a"], "-", color=col, lw=0.6)
                res.numbers[f"{lab}: tau exponent a (paper 0.47-0.49)"] = fr.text("a")
    else:
        _empty_note(ax)
    ax.text(0.02, 0.03, "paper: a = " + ", ".join(f"{a}±{e} (Lgb {l} cm, H̄ {h})" for l, h, a, e in PAPER_TAU),
            transform=ax.transAxes, fontsize=6, color="0.3")
    ax.set_xlabel("ε before the switch to 0")
    ax.set_ylabel("τ̄, decay length")
    ax.set_title("Fig. 4E: critical slowing down, τ ~ ε^(-a)", fontsize=9)
    if groups:
        ax.legend(fontsize=7)
    _save(fig, path)
    return res


def fig_onset_lgb_h(rows, path) -> FigureResult:
    res = FigureResult("onset-lgb-h", path, 0)
    excluded: list = []
    table = {k: v for k, v in onset_table(rows, excluded).items() if k[2] == 0.0}
    for (lgb, h, kn), eps, seed, why in sorted(excluded, key=lambda t: (t[0], t[1], t[2] or 0)):
        if kn == 0.0:
            res.notes.append(f"left out: Lgb={lgb:g} cm, H_bar={h:g}, eps={eps:.3g}, seed {seed}: {why}")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    hh = np.geomspace(5, 200, 100)
    a2.semilogx(hh, 1.22 * np.log(hh) + 7.14, ":", color="k", label="paper: 1.22 ln H̄ + 7.14")
    a2.axhline(4 * np.pi, ls="--", color="0.6", lw=0.7)
    a2.text(6, 4 * np.pi + 0.1, "S5 estimate 4π", fontsize=6, color="0.4")
    if table:
        res.n_runs = sum(v["n"] for v in table.values())
        by_h = defaultdict(list)
        for (lgb, h, _), v in table.items():
            by_h[h].append((lgb, v["lambda"]["lambda0"], v["lambda"].stderr["lambda0"]))
        for i, (h, g) in enumerate(sorted(by_h.items())):
            x, y, e = np.array(sorted(g)).T
            a1.errorbar(x, y, yerr=e, fmt="o", color=f"C{i}", label=f"H̄ = {h:g}")
            a1.axhline(1.22 * np.log(h) + 7.14, ls=":", color=f"C{i}", lw=0.8)
        hs = np.array([k[1] for k in table])
        l0 = np.array([v["lambda"]["lambda0"] for v in table.values()])
        s0 = np.array([v["lambda"].stderr["lambda0"] for v in table.values()])
        a2.errorbar(hs, l0, yerr=s0, fmt="o", color="C0", label="runs (all L_gb)")
        ok = hs > 8  # Eq. 6 fails for H_bar <~ 8 (paper)
        fr = fits.fit_onset_wavelength(hs[ok], l0[ok])
        if fr.status is fits.FitStatus.OK:
            a2.semilogx(hh, fr["D1"] * np.log(hh) + fr["beta"], "-", color="C0", lw=0.8,
                        label=f"fit: D1={fr['D1']:.3f}±{fr.stderr['D1']:.3f}, β={fr['beta']:.3f}±{fr.stderr['beta']:.3f}")
            res.numbers["D1 (paper 1.22 ± 0.01)"] = fr.text("D1")
            res.numbers["beta (paper 7.14 ± 0.02)"] = fr.text("beta")
            res.numbers["points used (H_bar > 8)"] = str(int(ok.sum()))
        else:
            res.notes.append(fr.message)
        for (lgb, h, _), v in sorted(table.items()):
            res.numbers[f"lambda_0 at Lgb={lgb:g} cm, H_bar={h:g}"] = v["lambda"].text("lambda0")
            res.numbers[f"A0 at Lgb={lgb:g} cm, H_bar={h:g}"] = v["A0"].text("A0")
            res.numbers[f"runs fitted at Lgb={lgb:g} cm, H_bar={h:g}"] = str(v["n"])
    else:
        _empty_note(a1, "no (L_gb, H̄) group with >= 3 meandering ε values")
    a1.set_xscale("log")
    _finish_panels(fig, path, (a1, "L_gb [cm]", "λ̄0", "Fig. 4F: onset wavelength against L_gb (dotted: paper Eq. 6)"),
                   (a2, "H̄", "λ̄0", "Fig. 4F inset: λ̄0 against H̄ (fit over H̄ > 8)"))
    return res


def fig_curvature(rows, path) -> FigureResult:
    res = FigureResult("curvature", path, 0)
    excluded: list = []
    table = onset_table(rows, excluded)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    rn = np.linspace(1.0, 22.0, 200)
    x_inf = 24.0   # where kappa_n = 0 (R_n = inf) is drawn, past the R_n axis
    paper_l0 = np.where(1 / rn < 0.189, 11.2 - 1.76 ** 2 * 0.189, -1.76 ** 2 / rn + 11.2)
    a2.plot(rn, paper_l0, ":", color="k", label="paper H̄=15: B1=1.76, B2=11.2, κc=0.189")
    a1.plot(rn, paper_l0 / 3.20, ":", color="k", label="paper (λ0/C2)")
    by_h = defaultdict(list)
    for (lgb, h, k), v in table.items():
        by_h[(lgb, h)].append((k, v))
    # the runs of each (L_gb, H_bar, kappa_n_bar) that the table could not use (fewer than 3 meandering eps)
    dropped = defaultdict(lambda: defaultdict(int))
    for r in rows:
        e = r["derived"].get("epsilon")
        if e is None or e <= 0 or not r["derived"].get("H_bar") or _key(r) in table:
            continue
        dropped[_key(r)][str(_metric(r, "pattern"))] += 1
    # the fit needs at least 4 curvatures per (L_gb, H_bar); groups with fewer are drawn and say so
    if by_h:
        for i, ((lgb, h), g) in enumerate(sorted(by_h.items())):
            g.sort(key=lambda kv: kv[0])
            k = np.array([kv[0] for kv in g])
            a0 = np.array([kv[1]["A0"]["A0"] for kv in g])
            sa = np.array([kv[1]["A0"].stderr["A0"] for kv in g])
            l0 = np.array([kv[1]["lambda"]["lambda0"] for kv in g])
            s0 = np.array([kv[1]["lambda"].stderr["lambda0"] for kv in g])
            res.n_runs += sum(kv[1]["n"] for kv in g)
            x = np.where(k > 0, 1 / np.maximum(k, 1e-12), x_inf)
            lab = f"Lgb={lgb:g} cm, H̄={h:g}"
            a1.errorbar(x, a0, yerr=sa, fmt="o", color=f"C{i}", label=lab)
            a2.errorbar(x, l0, yerr=s0, fmt="o", color=f"C{i}", label=lab)
            res.numbers[f"{lab}: kappa_n_bar values (runs)"] = ", ".join(f"{kv[0]:g} ({kv[1]['n']})" for kv in g)
            kk = 1 / rn
            fr = fits.fit_curvature_threshold(k, l0)
            if fr.status is fits.FitStatus.OK:
                a2.plot(rn, np.where(kk < fr["kappa_c"], fr["lambda0_0"], -fr["B1"] ** 2 * kk + fr["B2"]), "-",
                        color=f"C{i}", lw=0.8)
                for name in ("B1", "B2", "kappa_c", "lambda0_0"):
                    res.numbers[f"{lab}: {name}"] = fr.text(name)
                res.numbers[f"{lab}: rms residual of lambda_0 fit"] = f"{fr.rms:.3f} ({fr.n} points)"
            else:
                res.notes.append(f"{lab}: {fr.message}")
            # the same hinge through A0 (A0 = lambda_0/C2 in the paper): an independent estimate of kappa_c
            fa = fits.fit_curvature_threshold(k, a0)
            if fa.status is fits.FitStatus.OK:
                a1.plot(rn, np.where(kk < fa["kappa_c"], fa["lambda0_0"], -fa["B1_sq"] * kk + fa["B2"]), "-",
                        color=f"C{i}", lw=0.8)
                res.numbers[f"{lab}: kappa_c from A0"] = fa.text("kappa_c")
                res.numbers[f"{lab}: A0(kappa_n = 0) from the A0 fit"] = fa.text("lambda0_0").replace("lambda0_0", "A0_0")
            else:
                res.notes.append(f"{lab} (A0): {fa.message}")
            lines = []
            for key, pats in sorted(dropped.items()):
                if key[:2] == (lgb, h):
                    txt = ", ".join(f"{n} {p}" for p, n in sorted(pats.items()))
                    res.notes.append(f"{lab}: kappa_n_bar={key[2]:g} not used (needs 3 meandering eps values): {txt}")
                    lines.append(f"κ̄n = {key[2]:g}: {txt}")
            if lines:
                a2.text(0.25, 0.35, f"{lab}, not used (< 3 meandering ε):\n" + "\n".join(lines), transform=a2.transAxes,
                        fontsize=6, va="bottom", color=f"C{i}")
            # the runs left out of the curvatures that are used (not a regular meander)
            out = defaultdict(list)
            for key, eps, seed, why in sorted(excluded, key=lambda t: (t[0], t[1], t[2] or 0)):
                if key in table and key[:2] == (lgb, h):
                    out[key[2]].append(f"ε {eps:.4g}" + (f" seed {seed}" if seed else "") + f": {why}")
            for kn, why in sorted(out.items()):
                res.notes.append(f"{lab}: kappa_n_bar={kn:g}: left out " + "; ".join(why))
            if out:
                def _eps_list(why):
                    es = list(dict.fromkeys(w.split(":")[0][2:] for w in why))
                    return ", ".join(es[:6]) + (f", ... ({len(why)} runs)" if len(es) > 6 else "")
                a2.text(0.25, 0.05, "left out (not a regular meander):\n" + "\n".join(
                    f"κ̄n = {kn:g}: ε {_eps_list(why)}" for kn, why in sorted(out.items())),
                    transform=a2.transAxes, fontsize=6, va="bottom", color=f"C{i}")
    else:
        _empty_note(a1)
        _empty_note(a2)
    for ax in (a1, a2):
        ax.set_xticks([1, 5, 10, 15, 20, x_inf], ["1", "5", "10", "15", "20", "∞"])
        ax.axvline(0.5 * (rn.max() + x_inf), color="0.8", lw=0.6)
    _finish_panels(fig, path, (a1, "R̄n = 1/κ̄n", "Ā0", "Fig. 5A: A0 against R̄n; solid: the same hinge fitted to A0"),
                   (a2, "R̄n = 1/κ̄n", "λ̄0", "Fig. 5B: λ̄0 against R̄n; solid: fit of Eqs. 7-8"))
    return res


FIGURES: dict[str, tuple[Callable, str]] = {
    "phase-v-vb": (fig_phase_v_vb, "Fig. 3A: patterns in (v, vb), boundary eps"),
    "phase-kappa-eps": (fig_phase_kappa_eps, "Fig. S5A: patterns in (kappa_n_bar, eps)"),
    "phase-h-eps": (fig_phase_h_eps, "Fig. S5B: patterns in (H_bar, eps)"),
    "coil-radius": (fig_coil_radius, "Fig. 2C: R_C against R_n with Eq. 3"),
    "inversion-length": (fig_inversion_length, "Fig. 2D: L_inv against H_bar, slope"),
    "meander-eps": (fig_meander_eps, "Fig. 4C-D: A and lambda against eps, Eqs. 4-6"),
    "tau-eps": (fig_tau_eps, "Fig. 4E: tau against eps, exponent"),
    "onset-lgb-h": (fig_onset_lgb_h, "Fig. 4F: lambda_0 against Lgb and H_bar, D1 and beta"),
    "curvature": (fig_curvature, "Fig. 5A-B: A0 and lambda_0 against R_n, B1, B2, kappa_c"),
}


def draw(name: str, store_path, out: str | Path | None = None, *, sweep: str | None = None,
         branch: str | None = None, seed: int | None = None) -> FigureResult:
    """Draw figure ``name`` from the 'ok' runs of the store (optionally of one sweep) into the PNG ``out``
    (default STORE-NAME.png beside the store), written atomically. branch: "up" or "down" keeps only the runs of
    that branch of the store's hysteresis chains (e.g. "down", the belt-speed ramp from the straight state);
    seed: only the runs with that run.seed.

    ConfigError, before drawing: an unknown figure or sweep, an unwritable ``out``, no 'ok' run in the selection.
    ConfigError after drawing, with nothing written (an existing PNG is kept): no run suits the figure."""
    from .paths import atomic_write, check_out_file
    from .schema import ConfigError
    from .sweep.store import ResultStore
    if name not in FIGURES:
        import difflib
        near = difflib.get_close_matches(name, list(FIGURES), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"figure: unknown figure '{name}'{hint} (figures: {', '.join(FIGURES)})")
    if branch not in (None, "up", "down"):
        raise ConfigError(f"figure: branch must be 'up' or 'down' (a hysteresis branch), got {branch!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ConfigError(f"figure: seed must be an integer >= 0 (run.seed), got {seed!r}")
    path = check_out_file(out if out else Path(store_path).with_name(f"{Path(store_path).stem}-{name}.png"),
                          "--out", suffix=".png")
    store = ResultStore(store_path, create=False)
    try:
        if sweep is not None:
            store.require_sweep(sweep)
        rows = store.rows(sweep, status=("ok",))
    finally:
        store.close()
    if branch is not None:
        rows = [r for r in rows if r.get("direction") == branch]
    if seed is not None:
        rows = [r for r in rows if (r["params"].get("run.seed") or 0) == seed]
    where = (f"{store_path}" + (f", sweep '{sweep}'" if sweep else "") + (f", {branch} branch" if branch else "")
             + (f", seed {seed}" if seed is not None else ""))
    if not rows:
        raise ConfigError(f"figure {name}: no finished ('ok') run in {where}: nothing to draw; {path} not written")
    backends = sorted({r["backend"] for r in rows})
    _SOURCE_NOTE["text"] = (f"{len(rows)} ok runs in {Path(store_path).name}" + (f" [{sweep}]" if sweep else "")
                            + (f" ({branch} branch)" if branch else "") + (f" (seed {seed})" if seed is not None else "")
                            + (f", backend: {', '.join(backends)}" if backends else "")
                            + (" (SYNTHETIC, not physics)" if any(is_synthetic(b) for b in backends) else ""))
    try:
        with atomic_write(path, "wb") as fh:
            res = FIGURES[name][0](rows, fh)
            if res.n_runs == 0:  # the temporary file is dropped: a good figure is never replaced by an empty one
                raise ConfigError(f"figure {name}: none of the {len(rows)} 'ok' runs of {where} suits it "
                                  f"({FIGURES[name][1]}); {path} not written")
    finally:
        _SOURCE_NOTE["text"] = ""
    res.path = path
    return res
