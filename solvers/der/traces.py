"""Pattern measurements on a deposited trace for the DER reproductions (numpy/scipy only; independent of
coilbench.patterns, so that the solver's reproductions can be checked on their own).

Traces are (n, 2) arrays [m] of the deposited centreline in the belt frame, in deposition order; lengths in
the results are in units of L_gb ("_bar").
"""
from __future__ import annotations

import numpy as np


def eq3_coil_radius_bar(kappa_n_bar):
    """Eq. 3 of the paper, kappa_C (kappa_C - kappa_n)^2 = 0.125 in L_gb units: R_C / L_gb (root kappa_C > kappa_n)."""
    from scipy.optimize import brentq
    return 1.0 / brentq(lambda k: k * (k - kappa_n_bar) ** 2 - 0.125, kappa_n_bar + 1e-12, kappa_n_bar + 2.0)


def coil_analysis(trace, lgb, series=None, skip_bar=10.0, window_bar=1.0, min_run_bar=3.0):
    """Static coiling from the deposited trace (n, 2) [m], independent of coilbench.patterns.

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
    """Meandering from the last last_bar L_gb of deposited arclength of the trace (n, 2) [m], independent of
    coilbench.patterns: y(x) in the belt frame; maxima and minima by scipy.signal.find_peaks (prominence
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
