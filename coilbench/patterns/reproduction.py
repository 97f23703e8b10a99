"""Measurements of the paper's reproductions that need more than :func:`coilbench.patterns.metrics.trace_metrics`:
the static coil radius by several definitions (Fig. 2C), inversions from curvature sign runs, peak-based meander
amplitude and wavelength over the last part of a trace, and the deposition time of each trace node.

Traces are (n, 2) arrays [m] of the deposited centreline in the belt frame, in deposition order; lengths in the
results are in units of L_gb ("_bar"). Circle fits are :func:`coilbench.patterns.metrics.circle_fit`.
"""
from __future__ import annotations

import numpy as np

from .metrics import circle_fit

def coil_analysis(trace, lgb, series=None, skip_bar=10.0, window_bar=1.0, min_run_bar=3.0):
    """Static coiling from the deposited trace (n, 2) [m], 

    The signed curvature of the trace [1/L_gb] is the turning angle over window_bar L_gb of arclength
    divided by that arclength. After skip_bar L_gb (the initial heel), R_C/L_gb = 1 / mean |curvature|;
    an inversion is a change of sign of the curvature between runs of one sign at least min_run_bar L_gb
    long (the loops between two inversions); L_inv is the mean arclength between inversions. From the
    heel-twist series: the extrema between inversions (theta'_c L_gb)."""
    tr = np.asarray(trace) / lgb
    d = np.diff(tr, axis=0)
    ds = np.linalg.norm(d, axis=1)
    ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    s = np.cumsum(ds)
    w = max(1, int(round(window_bar / ds.mean())))
    k = (ang[w:] - ang[:-w]) / (s[w:] - s[:-w])
    sm = 0.5 * (s[w:] + s[:-w])
    sel = sm > skip_bar
    out = {"deposited_bar": float(s[-1]),
           "coil_radius_bar": float(1.0 / np.mean(np.abs(k[sel]))) if sel.any() else None,
           "coil_radius_min_bar": float(1.0 / np.percentile(np.abs(k[sel]), 95)) if sel.any() else None,
           "coil_radius_max_bar": float(1.0 / np.percentile(np.abs(k[sel]), 5)) if sel.any() else None}
    # runs of constant sign (after the heel), keeping only runs longer than min_run_bar
    sg = np.sign(k[sel])
    ss = sm[sel]
    runs = []  # (sign, s_start, s_end)
    start = 0
    for i in range(1, sg.size + 1):
        if i == sg.size or sg[i] != sg[start]:
            runs.append((sg[start], ss[start], ss[i - 1]))
            start = i
    runs = [r for r in runs if r[2] - r[1] >= min_run_bar]
    merged = []
    for r in runs:
        if merged and merged[-1][0] == r[0]:
            merged[-1] = (r[0], merged[-1][1], r[2])
        else:
            merged.append(r)
    inv = [0.5 * (a[2] + b[1]) for a, b in zip(merged[:-1], merged[1:])]
    out["inversions"] = len(inv)
    out["inversion_s_bar"] = [round(float(x), 2) for x in inv]
    out["inversion_length_bar"] = float(np.mean(np.diff(inv))) if len(inv) >= 2 else None
    if series is not None and len(series.get("heel_twist_bar", [])):
        ht = np.asarray(series["heel_twist_bar"])
        out["heel_twist_abs_max_bar"] = float(np.max(np.abs(ht)))
    return out


def meander_analysis(trace, lgb, last_bar=40.0):
    """Meandering from the last last_bar L_gb of deposited arclength of the trace (n, 2) [m]: y(x) in the belt frame; maxima and minima by scipy.signal.find_peaks (prominence
    > 0.05 L_gb); semi-amplitude A = mean(max - min)/2 over successive extrema, wavelength = mean x-distance
    between successive maxima; the same on the two halves of the window measures steadiness."""
    from scipy.signal import find_peaks
    tr = np.asarray(trace) / lgb
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr, axis=0), axis=1))])
    win = tr[s >= s[-1] - last_bar]

    def stats(w):
        if w.shape[0] < 10:
            return None, None, 0
        y = w[:, 1] - np.mean(w[:, 1])
        ip, _ = find_peaks(y, prominence=0.05)
        im, _ = find_peaks(-y, prominence=0.05)
        if ip.size < 2 or im.size < 1:
            return None, None, int(ip.size)
        ext = np.sort(np.concatenate([ip, im]))
        amps = 0.5 * np.abs(np.diff(y[ext]))
        lam = np.abs(np.diff(w[ip, 0]))
        return float(np.mean(amps)), float(np.mean(lam)), int(ip.size)

    A, lam, npk = stats(win)
    h = win.shape[0] // 2
    A1, lam1, _ = stats(win[:h])
    A2, lam2, _ = stats(win[h:])
    return {"window_bar": last_bar, "amplitude_bar": A, "wavelength_bar": lam, "n_maxima": npk,
            "amplitude_halves_bar": [A1, A2], "wavelength_halves_bar": [lam1, lam2]}


def deposition_times(n_trace, series, dl):
    """Time [s] at which each of the n_trace trace nodes was deposited, from a belt run's series (t [s],
    deposited_m [m] = number of trace nodes times dl, sampled every record_every steps): node i is in the
    trace from the first sample with deposited_m >= (i + 1) dl on (the first sample's time for the nodes
    already there; NaN for nodes after the last sample)."""
    t = np.asarray(series["t"], dtype=float)
    count = np.round(np.asarray(series["deposited_m"], dtype=float) / dl).astype(np.int64)
    count = np.maximum.accumulate(count)
    k = np.searchsorted(count, np.arange(1, n_trace + 1), side="left")
    out = np.full(n_trace, np.nan)
    ok = k < t.size
    out[ok] = t[k[ok]]
    return out


def _pct_range(v):
    v = np.asarray(v, dtype=float)
    return [float(np.percentile(v, 5)), float(np.percentile(v, 95))] if v.size else [None, None]


def loop_analysis(trace, lgb, series=None, dl=None, skip_bar=10.0, window_bar=1.0, min_run_bar=3.0,
                  margin_bar=1.0):
    """The coil radius of static coiling by several definitions, on one deposited trace (n, 2) [m].

    Curvature samples k (as in :func:`coil_analysis`: turning angle over window_bar L_gb of arclength) after
    skip_bar L_gb. Inversions as in coil_analysis; the trace between two inversions (and before the first,
    after the last), less margin_bar L_gb on either side of each inversion, is cut into loops: consecutive
    stretches over which the tangent turns by 2 pi (a remainder shorter than one loop is dropped; a loop ends at
    the first edge whose direction has turned by 2 pi or more, and the next loop starts at that edge). Per loop:
    R_turn = the arclength between the mid-points of its first and last edges / their turning angle, the circle fit radius R_fit (:func:`circle_fit`; geometric radius) and its
    rms, R_half_extent = half the largest distance between two of its points, the centre, and ``after_inversion``
    (0 for the first loop after an inversion, 1 the next, ...; None before the first inversion).

    With series (t, heel_twist_bar, deposited_m, contact_x, contact_y) and dl [m]: each trace node's heel twist
    at the time it was deposited (:func:`deposition_times`), and the **coiling-sense twist** tw = -heel_twist_bar
    * sign(k) (mirror invariant; coiling in one sense adds positive tw, 2 pi per loop), per sample and per loop.

    R [L_gb] by definition, each with the 5-95 % range of its samples or loops:
    * mean_abs_curvature: 1 / mean |k| (coil_analysis's coil_radius_bar), range 1/p95..1/p5 of |k|;
    * median_abs_curvature: 1 / median |k|;
    * loop_turn, loop_fit, loop_half_extent: means over the loops;
    * first_loop_after_inversion: loop_fit over the loops with after_inversion == 0;
    * zero_twist: 1 / a from the least-squares line |k| = a + b tw over the samples at least margin_bar from an
      inversion (``slope`` b, ``tw_range``: an extrapolation when 0 is outside it);
    * contact_distance: mean distance of the contact point from the nozzle axis (x = y = 0) over the series
      samples after skip_bar L_gb deposited (belt frame = lab frame at vb = 0 only; the caller's choice).
    """
    tr = np.asarray(trace, dtype=float) / lgb
    d = np.diff(tr, axis=0)
    ds = np.linalg.norm(d, axis=1)
    ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    s_node = np.concatenate([[0.0], np.cumsum(ds)])
    s = s_node[1:]
    w = max(1, int(round(window_bar / ds.mean())))
    k = (ang[w:] - ang[:-w]) / (s[w:] - s[:-w])
    sm = 0.5 * (s[w:] + s[:-w])
    ca = coil_analysis(trace, lgb, None, skip_bar=skip_bar, window_bar=window_bar, min_run_bar=min_run_bar)
    inv = np.asarray(ca["inversion_s_bar"], dtype=float)
    sel = sm > skip_bar
    far = sel & np.all(np.abs(sm[:, None] - inv[None, :]) > margin_bar, axis=1) if inv.size else sel
    have_twist = series is not None and dl is not None and len(series.get("heel_twist_bar", [])) > 0
    if have_twist:
        t_node = deposition_times(tr.shape[0], series, dl)
        ht_node = np.interp(t_node, np.asarray(series["t"]), np.asarray(series["heel_twist_bar"]))
        # sample j of k spans edges j .. j+w-1, i.e. nodes j .. j+w; its twist: that of its middle node
        ht_k = ht_node[np.arange(k.size) + (w + 1) // 2]
        tw_k = -ht_k * np.sign(k)
    # loops between inversions
    bounds = np.concatenate([[skip_bar], inv, [s[-1]]])
    loops = []
    for seg in range(bounds.size - 1):
        lo = bounds[seg] + (margin_bar if seg > 0 else 0.0)
        hi = bounds[seg + 1] - (margin_bar if seg < bounds.size - 2 else 0.0)
        i0 = int(np.searchsorted(s_node, lo))
        n_after = 0
        while i0 < ang.size:
            j = i0 + 1
            while j < ang.size and s_node[j] <= hi and abs(ang[j - 1] - ang[i0]) < 2.0 * np.pi:
                j += 1
            if j >= ang.size or s_node[j] > hi or abs(ang[j - 1] - ang[i0]) < 2.0 * np.pi:
                break
            pts = tr[i0:j + 1]  # nodes i0..j: edges i0..j-1 turn by 2 pi
            (xc, yc), rf, rms = circle_fit(pts, geometric=True)
            diam = float(np.max(np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)))
            turn = abs(ang[j - 1] - ang[i0])  # from edge i0 to edge j - 1: >= 2 pi by one edge at most
            rec = {"s_bar": [float(s_node[i0]), float(s_node[j])], "sign": int(np.sign(ang[j - 1] - ang[i0])),
                   "R_turn_bar": float(0.5 * (s_node[j] + s_node[j - 1] - s_node[i0] - s_node[i0 + 1]) / turn),
                   "R_fit_bar": rf,
                   "fit_rms_bar": rms, "R_half_extent_bar": 0.5 * diam, "centre_bar": [xc, yc],
                   "after_inversion": n_after if seg > 0 else None}
            if have_twist:
                ht = float(np.mean(ht_node[i0:j + 1]))
                rec["heel_twist_bar"] = ht
                rec["twist_coil_bar"] = -ht * rec["sign"]
            loops.append(rec)
            n_after += 1
            i0 = j - 1  # the next loop starts at this loop's last edge
    ak = np.abs(k[sel])
    R = {"mean_abs_curvature": {"value": float(1.0 / np.mean(ak)) if ak.size else None,
                                "range": [float(1 / np.percentile(ak, 95)), float(1 / np.percentile(ak, 5))]
                                if ak.size else [None, None]},
         "median_abs_curvature": {"value": float(1.0 / np.median(ak)) if ak.size else None,
                                  "range": [float(1 / np.percentile(ak, 95)), float(1 / np.percentile(ak, 5))]
                                  if ak.size else [None, None]}}
    for key, name in (("R_turn_bar", "loop_turn"), ("R_fit_bar", "loop_fit"), ("R_half_extent_bar", "loop_half_extent")):
        v = [lp[key] for lp in loops]
        R[name] = {"value": float(np.mean(v)) if v else None, "range": _pct_range(v), "n_loops": len(v)}
    v = [lp["R_fit_bar"] for lp in loops if lp["after_inversion"] == 0]
    R["first_loop_after_inversion"] = {"value": float(np.mean(v)) if v else None, "range": _pct_range(v),
                                       "n_loops": len(v)}
    if have_twist and np.count_nonzero(far) >= 3:
        b, a = np.polyfit(tw_k[far], np.abs(k[far]), 1)
        rng = [float(np.min(tw_k[far])), float(np.max(tw_k[far]))]
        R["zero_twist"] = {"value": float(1.0 / a) if a > 0 else None, "slope": float(b), "tw_range": rng,
                           "extrapolated": not (rng[0] <= 0.0 <= rng[1]),
                           "rms_residual": float(np.sqrt(np.mean((np.abs(k[far]) - a - b * tw_k[far]) ** 2)))}
    if series is not None and len(series.get("contact_x", [])) and len(series.get("deposited_m", [])):
        cs = np.asarray(series["deposited_m"]) / lgb > skip_bar
        r = np.hypot(np.asarray(series["contact_x"])[cs], np.asarray(series["contact_y"])[cs]) / lgb
        r = r[np.isfinite(r)]
        R["contact_distance"] = {"value": float(np.mean(r)) if r.size else None, "range": _pct_range(r)}
    out = {"coil": ca, "R": R, "loops": loops, "window_samples": int(w)}
    if have_twist:
        out["samples"] = {"s_bar": sm[sel].tolist(), "abs_k_bar": ak.tolist(), "twist_coil_bar": tw_k[sel].tolist(),
                          "far_from_inversion": far[sel].tolist()}
    return out
