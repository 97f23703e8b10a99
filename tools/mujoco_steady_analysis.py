#!/usr/bin/env python3
"""The steady part of a belt cross-check (DER against MuJoCo): the same analysis on every backend's outputs.

    python tools/mujoco_steady_analysis.py runs/cc-steady [--last 40] [--tail 0.25]

Reads OUT/<backend>/{summary.json, trace.csv, series.npz} as written by ``coilbench crosscheck`` and reports,
per backend, side by side:
- coilbench.patterns.reproduction.meander_analysis on the last ``--last`` L_gb of the deposited trace (A, lambda, and the
  same on the two halves of that window, which measures steadiness), and the coilbench.patterns label and
  metrics of that window;
- the contact point in the lab frame (nozzle axis at x = y = 0) over the last ``--tail`` fraction of the run:
  mean x, mean y, rms y, mean distance (the DER records it in the belt frame; x + vb t is added back);
- the final heel twist [rad] and the run's cost (wall time, wall per simulated second).

Writes OUT/steady.json, OUT/steady.md and OUT/steady_traces.png (the traces, last window highlighted).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def analyse_backend(d: Path, lgb: float, vb: float, last: float, tail: float) -> dict:
    from coilbench.patterns.reproduction import meander_analysis
    s = json.loads((d / "summary.json").read_text())
    out = {"status": s["status"], "message": s["message"], "sim_time_s": s["sim_time_s"],
           "wall_time_s": s["wall_time_s"], "cost_s_per_s": s["wall_time_s"] / max(s["sim_time_s"], 1e-12),
           "heel_twist_final_rad": s["metrics"].get("heel_twist_final_rad")}
    tr = np.loadtxt(d / "trace.csv", delimiter=",", skiprows=1, ndmin=2).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(tr, axis=0), axis=1)
    out["deposited_bar"] = float(np.sum(seg)) / lgb
    out["meander_last"] = meander_analysis(tr, lgb, last_bar=last)
    sl = np.concatenate([[0.0], np.cumsum(seg)]) / lgb
    win = tr[sl >= sl[-1] - last]
    try:
        from coilbench.patterns.classify import classify_trace
        from coilbench.patterns.metrics import trace_metrics
        tm = trace_metrics(win, lgb, steady_from=0.0)
        out["patterns_last"] = {k: tm.get(k) for k in ("amplitude_bar", "wavelength_bar", "coil_radius_bar",
                                                       "drift_ratio", "excursion_bar")}
        out["pattern_last"] = classify_trace(win, lgb).label
        out["pattern_whole"] = classify_trace(tr, lgb).label
    except Exception as exc:          # a too-short window: report, do not fail
        out["patterns_error"] = repr(exc)
    if (d / "series.npz").exists():
        with np.load(d / "series.npz") as z:
            t = np.array(z["t"])
            cx, cy = np.array(z["contact_x"], dtype=float), np.array(z["contact_y"], dtype=float)
            ok = np.array(z["has_contact"]) > 0 if "has_contact" in z.files else np.isfinite(cx)
            belt_frame = "deposited_m" in z.files            # the DER's series: contact in the belt frame
        if belt_frame:
            cx = cx + vb * t
        sel = ok & (t >= (1.0 - tail) * t[-1]) & np.isfinite(cx)
        if sel.any():
            out["contact_tail"] = {"t_from_s": float((1.0 - tail) * t[-1]),
                                   "x_mean_bar": float(np.mean(cx[sel])) / lgb,
                                   "y_mean_bar": float(np.mean(cy[sel])) / lgb,
                                   "y_rms_bar": float(np.sqrt(np.mean(cy[sel] ** 2))) / lgb,
                                   "distance_mean_bar": float(np.mean(np.hypot(cx[sel], cy[sel]))) / lgb}
    out["_trace"] = tr
    out["_window_start"] = int(np.searchsorted(sl, sl[-1] - last))
    return out


def _f(v, nd=3):
    from coilbench.benchmarking import fmt
    return "/".join(fmt(x, nd) for x in v) if isinstance(v, list) else fmt(v, nd)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="a crosscheck folder (OUT/<backend>/...)")
    ap.add_argument("--last", type=float, default=40.0, help="window at the end of the trace [L_gb]")
    ap.add_argument("--tail", type=float, default=0.25, help="fraction of the run for the contact statistics")
    a = ap.parse_args(argv)
    out = Path(a.out)
    rep = json.loads((out / "report.json").read_text())
    lgb, vb = rep["derived"]["Lgb_m"], rep["params"]["belt.speed"]
    res = {}
    for b in rep["backends"]:
        d = out / b["backend"]
        if (d / "summary.json").exists() and (d / "trace.csv").exists():
            res[b["backend"]] = analyse_backend(d, lgb, vb, a.last, a.tail)
    L = [f"# Steady part: {rep['scene']}, last {a.last:g} L_gb of the trace, contact over the last "
         f"{a.tail:.0%} of the run (L_gb = {lgb * 1e3:.3g} mm)", "",
         "| backend | T [s] | deposited [L_gb] | pattern (window / whole) | A (halves) | lambda (halves) | "
         "maxima | patterns A / lambda | contact x, y, y_rms, dist [L_gb] | heel twist [rad] | wall [s] | "
         "wall/sim |", "|" + "---|" * 12]
    for b, r in res.items():
        m, p, c = r["meander_last"], r.get("patterns_last", {}), r.get("contact_tail", {})
        L.append("| " + " | ".join([
            b, _f(r["sim_time_s"], 4), _f(r["deposited_bar"], 4),
            f"{r.get('pattern_last', '-')} / {r.get('pattern_whole', '-')}",
            f"{_f(m['amplitude_bar'])} ({_f(m['amplitude_halves_bar'])})",
            f"{_f(m['wavelength_bar'])} ({_f(m['wavelength_halves_bar'])})", str(m["n_maxima"]),
            f"{_f(p.get('amplitude_bar'))} / {_f(p.get('wavelength_bar'))}",
            ", ".join(_f(c.get(k)) for k in ("x_mean_bar", "y_mean_bar", "y_rms_bar", "distance_mean_bar")),
            _f(r["heel_twist_final_rad"]), _f(r["wall_time_s"], 4), _f(r["cost_s_per_s"])]) + " |")
    (out / "steady.md").write_text("\n".join(L) + "\n")
    (out / "steady.json").write_text(json.dumps({b: {k: v for k, v in r.items() if not k.startswith("_")}
                                                 for b, r in res.items()}, indent=2, default=float) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(len(res), 1, figsize=(10, 1.9 * len(res) + 0.6), squeeze=False)
    for ax, (b, r) in zip(axs[:, 0], res.items()):
        tr, i0 = r["_trace"] / lgb, r["_window_start"]
        ax.plot(tr[:, 0], tr[:, 1], color="0.6", lw=0.8, label="whole trace")
        ax.plot(tr[i0:, 0], tr[i0:, 1], color="C0" if b == "der" else "C1", lw=1.2, label=f"last {a.last:g} L_gb")
        ax.set_aspect("equal")
        ax.set_ylabel("y / L_gb")
        m = r["meander_last"]
        ax.set_title(f"{b}: T = {r['sim_time_s']:.4g} s, A = {_f(m['amplitude_bar'])}, "
                     f"lambda = {_f(m['wavelength_bar'])} L_gb (last window)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    axs[-1, 0].set_xlabel("x / L_gb (belt frame)")
    fig.tight_layout()
    fig.savefig(out / "steady_traces.png", dpi=110)
    plt.close(fig)
    print((out / "steady.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
