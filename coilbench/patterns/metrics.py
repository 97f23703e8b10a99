"""Geometric metrics of a deposited trace (the rod's centreline left on the belt).

Entry point: :func:`trace_metrics` (``trace_xy`` (n, 2) [m] in deposition order, ``lgb`` [m]) returns a
dict of dimensionless metrics (lengths over L_gb). A metric that does not apply to the trace is ``None``,
never NaN.

Conventions
-----------
* The trace is resampled uniformly in arclength (step ``ds_bar`` L_gb) and lightly smoothed
  (Savitzky-Golay over ``smooth_bar`` L_gb) before tangents are taken; the curvature is the
  Savitzky-Golay derivative of the tangent angle over ``kappa_smooth_bar`` L_gb, so that a trace
  extracted from an image (pixel noise) and a solver trace give the same numbers.
* Drift frame: ``u`` is the coordinate along the mean drift of the steady part (end minus start, or the
  principal axis when the trace barely drifts), ``w`` the lateral coordinate, positive to the LEFT of the
  drift direction (u, w is a right-handed frame).
* Steady part: the trace from arclength fraction ``steady_from`` to the end. Every metric except
  ``length_bar`` and ``length_total_bar`` is computed on it.
* Meander metrics (``amplitude_*``, ``wavelength_*``) need a steady part without self-crossings spanning
  at least 1.5 wavelengths. If it is a graph w(u) (it never runs backwards along the drift), they are
  taken from w(u); otherwise (a meander folding over) from w(s) against arclength, the wavelength
  then being converted to the drift direction by the drift ratio. ``amplitude_bar`` is the
  semi-amplitude A of w = A sin(2 pi u / lambda + phi): the A of the SI's Eq. S3, the one for which
  lambda/A0 = f(epsilon) (Eq. S12) holds. The main text calls A "peak-to-peak"; that value is
  ``amplitude_pp_bar`` (median over whole periods of max(w) - min(w), w detrended). By fit:
  ``curve_fit`` of a sinusoid plus a linear trend; by spectrum: the Hann-windowed, zero-padded FFT peak
  (parabolic interpolation). ``amplitude_bar``/``wavelength_bar`` are the fit values.
  ``meander_r2`` is the fit's coefficient of determination.
* Self-crossings: proper intersections between non-adjacent segments of the resampled trace.
* Loops: each self-crossing closes a sub-curve between its two arclength positions. Loops are the largest
  set of such sub-curves that do not overlap in arclength (interval scheduling, earliest end first), each
  at least ``min_loop_bar`` long. A loop's sense is the sign of its signed (shoelace) area: positive =
  counter-clockwise = the curve turns left to make it = ``loops_left``; negative = ``loops_right``. For
  cursive loops and trochoids the loop also lies on that side of the centreline.
* Turning: the unwrapped tangent angle theta(s) is split into monotone runs with a hysteresis of pi
  (wiggles smaller than that do not end a run). A "coiling run" turns by at least 1.5 pi. ``turns`` is
  the total |turning| of the coiling runs over 2 pi.
* Inversions (reversals of the coiling direction): when the trace has at least two loops and they are
  well separated (at most two self-crossings per loop), a reversal is a change of sense between
  successive loops, placed midway between them (``inversion_source`` = "loops"; alternating loops
  reverse at every loop). Otherwise (coils lying on top of each other, as in static coiling, where
  crossings are many and degenerate) a reversal is a sign change between successive coiling runs,
  placed at the extremum of theta (``inversion_source`` = "turning"). ``inversion_length_bar`` is the
  mean arclength between successive reversals (None with fewer than two).
* ``coil_radius_bar``: for static coiling (``drift_ratio`` < 0.15 and ``turns`` >= 1) the radius of a
  least-squares circle fitted to the steady part. ``loop_radius_bar``: the median equivalent radius
  sqrt(|area|/pi) of the loops. ``curvature_regularity``: the fraction of the steady arclength whose
  |curvature| is within 35 % of the median |curvature| (1 for a circle; low for irregular wandering).
* ``loop_length_bar``, ``loop_length_cv``: median arclength of the loops and its coefficient of
  variation; ``crossings_per_loop``: self-crossings over loops (1 when each loop only crosses itself).
  ``side_consistency``: the fraction of loops whose centroid lies on the side of the centreline (the
  least-squares line w(u)) given by their sense (left for counter-clockwise).
* ``coil_spacing_bar``: median distance along the drift between the centroids of successive loops
  (needs >= 2 loops). ``straight_gap_bar``: median over successive loop pairs of the total arclength
  between them that is nearly straight (|curvature| <
  ``straight_kappa_bar``/L_gb and heading within 15 degrees of the drift) stretches between successive
  loops; ``straight_fraction``: the fraction of the steady arclength in straight stretches at least 1 L_gb
  long.
* ``excursion_bar``: half the peak-to-peak lateral range of w about its least-squares line in u.
* ``drift_ratio``: the norm of the Hann-weighted least-squares slope of position against arclength
  over the steady part (the mean drift velocity over the laying speed). For an inextensible rod laid at
  speed v on a belt at vb it tends to vb/v = 1 - epsilon.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..schema import ConfigError
from ..schema.base import check_positive

__all__ = ["trace_metrics", "prepare_trace", "self_crossings", "find_loops", "turning_runs", "circle_fit",
           "resample_polyline", "sinusoid_fit", "METRIC_KEYS"]

METRIC_KEYS = (
    "length_total_bar", "length_bar", "n_points", "drift_ratio", "excursion_bar",
    "amplitude_bar", "amplitude_fit_bar", "amplitude_spec_bar", "amplitude_pp_bar",
    "wavelength_bar", "wavelength_fit_bar", "wavelength_spec_bar", "meander_r2", "max_heading_deg",
    "coil_radius_bar", "loop_radius_bar", "loop_length_bar", "loop_length_cv", "crossings_per_loop",
    "side_consistency", "curvature_regularity", "coil_spacing_bar", "straight_gap_bar", "straight_fraction",
    "loop_count", "loops_left", "loops_right", "loop_alternation", "turns", "coiling_runs",
    "inversions", "inversion_length_bar", "inversion_source", "self_crossings",
)


_check_positive = check_positive  # shared with the schema's message shape


def _check_trace(trace_xy) -> np.ndarray:
    try:
        tr = np.asarray(trace_xy, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"trace_xy: must be an (n, 2) array of finite numbers [m], got {type(trace_xy).__name__}") from None
    if tr.ndim != 2 or tr.shape[1] != 2:
        raise ConfigError(f"trace_xy: must be an (n, 2) array [m], got shape {tr.shape}")
    if tr.shape[0] < 2:
        raise ConfigError(f"trace_xy: must have at least 2 points [m], got {tr.shape[0]}")
    if not np.all(np.isfinite(tr)):
        bad = int(np.argmax(~np.all(np.isfinite(tr), axis=1)))
        raise ConfigError(f"trace_xy: must be finite [m], got {tr[bad].tolist()} at row {bad}")
    return tr


def prepare_trace(trace_xy, lgb: float, *, ds_bar: float = 0.02, smooth_bar: float = 0.2,
                  max_points: int = 40000) -> tuple[np.ndarray, float]:
    """Scale by L_gb, resample uniformly in arclength, smooth.

    Returns (pts (m, 2) [L_gb], ds [L_gb]). Raises ConfigError on bad input or a zero-length trace.
    """
    from scipy.signal import savgol_filter
    tr = _check_trace(trace_xy)
    lgb = _check_positive("lgb", lgb, "m")
    p = tr / lgb
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    p = p[keep]
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s[-1])
    if total <= 0.0:
        raise ConfigError(f"trace_xy: must have a positive length [m], got all {p.shape[0]} points equal")
    ds = max(float(ds_bar), total / max_points)
    m = max(int(math.ceil(total / ds)) + 1, 2)
    si = np.linspace(0.0, total, m)
    ds = total / (m - 1)
    q = np.column_stack([np.interp(si, s, p[:, 0]), np.interp(si, s, p[:, 1])])
    win = int(round(smooth_bar / ds)) | 1
    if win >= 5 and m > win:
        q = savgol_filter(q, win, 3, axis=0, mode="interp")
    return q, ds


def _seg_intersections(p: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Proper intersections of segments p[i]->p[i+1] and p[j]->p[j+1]; returns (mask, ti, tj)."""
    a, b = p[i], p[i + 1]
    c, d = p[j], p[j + 1]
    r = b - a
    q = d - c
    den = r[:, 0] * q[:, 1] - r[:, 1] * q[:, 0]
    ac = c - a
    with np.errstate(divide="ignore", invalid="ignore"):
        ti = (ac[:, 0] * q[:, 1] - ac[:, 1] * q[:, 0]) / den
        tj = (ac[:, 0] * r[:, 1] - ac[:, 1] * r[:, 0]) / den
    ok = (np.abs(den) > 1e-15) & (ti >= 0) & (ti < 1) & (tj >= 0) & (tj < 1)
    return ok, ti, tj


def self_crossings(pts: np.ndarray, ds: float) -> np.ndarray:
    """Self-intersections of a uniformly resampled polyline.

    pts: (m, 2), consecutive points ``ds`` apart. Returns (k, 2) array of arclength pairs (s_a, s_b),
    s_a < s_b, sorted by s_a; crossings closer than 2 ds on both branches are merged.
    """
    from scipy.spatial import cKDTree
    if len(pts) < 4:
        return np.zeros((0, 2))
    mid = 0.5 * (pts[1:] + pts[:-1])
    seglen = np.hypot(*np.diff(pts, axis=0).T)
    r = float(seglen.max()) * 1.0001
    pairs = cKDTree(mid).query_pairs(r, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2))
    i, j = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    far = (j - i) > 1
    i, j = i[far], j[far]
    ok, ti, tj = _seg_intersections(pts, i, j)
    sa = (i[ok] + ti[ok]) * ds
    sb = (j[ok] + tj[ok]) * ds
    if len(sa) == 0:
        return np.zeros((0, 2))
    order = np.argsort(sa)
    sa, sb = sa[order], sb[order]
    out = [(sa[0], sb[0])]
    for a, b in zip(sa[1:], sb[1:]):
        if any(abs(a - a0) < 2 * ds and abs(b - b0) < 2 * ds for a0, b0 in out[-4:]):
            continue
        out.append((a, b))
    return np.asarray(out)


def _sub_curve(pts: np.ndarray, ds: float, sa: float, sb: float) -> np.ndarray:
    ka, kb = int(sa // ds) + 1, int(sb // ds) + 1
    return pts[ka:kb]


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def find_loops(pts: np.ndarray, ds: float, crossings: np.ndarray, *, min_loop_bar: float = 0.5) -> list[dict]:
    """Non-overlapping loops closed by self-crossings (interval scheduling, earliest end first).

    Each loop: dict(s_start, s_end, length, area (signed, >0 = counter-clockwise), radius_eq, centroid (2,)).
    """
    loops: list[dict] = []
    if len(crossings) == 0:
        return loops
    order = np.argsort(crossings[:, 1])
    last_end = -np.inf
    for k in order:
        sa, sb = crossings[k]
        if sb - sa < min_loop_bar or sa < last_end:
            continue
        poly = _sub_curve(pts, ds, sa, sb)
        if len(poly) < 3:
            continue
        area = _signed_area(poly)
        loops.append({"s_start": float(sa), "s_end": float(sb), "length": float(sb - sa), "area": area,
                      "radius_eq": math.sqrt(abs(area) / math.pi), "centroid": poly.mean(axis=0)})
        last_end = sb
    loops.sort(key=lambda d: d["s_start"])
    return loops


def turning_runs(theta: np.ndarray, *, hysteresis: float = math.pi) -> list[tuple[int, int]]:
    """Split an unwrapped angle series into monotone runs, ignoring reversals smaller than ``hysteresis``.

    theta: (m,) [rad]. Returns a list of (i_start, i_end) index pairs covering the series; consecutive runs
    share their end/start index (an extremum of theta).
    """
    n = len(theta)
    if n < 2:
        return [(0, max(n - 1, 0))]
    pivots = [0]
    direction = 0
    hi_i = lo_i = ext_i = 0
    for k in range(1, n):
        t = theta[k]
        if direction == 0:
            if t > theta[hi_i]:
                hi_i = k
            if t < theta[lo_i]:
                lo_i = k
            if t - theta[lo_i] >= hysteresis:
                direction, ext_i = 1, k
            elif theta[hi_i] - t >= hysteresis:
                direction, ext_i = -1, k
        elif direction == 1:
            if t > theta[ext_i]:
                ext_i = k
            elif theta[ext_i] - t >= hysteresis:
                pivots.append(ext_i)
                direction, ext_i = -1, k
        else:
            if t < theta[ext_i]:
                ext_i = k
            elif t - theta[ext_i] >= hysteresis:
                pivots.append(ext_i)
                direction, ext_i = 1, k
    if pivots[-1] != n - 1:
        pivots.append(n - 1)
    return list(zip(pivots[:-1], pivots[1:]))


def circle_fit(points, *, geometric: bool = False) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through ``points`` (n >= 3, 2), any length unit.

    The algebraic (Kasa) fit; with ``geometric`` it is refined by Gauss-Newton on the geometric residuals
    |p - c| - R, which removes the algebraic fit's bias on a partial arc. Returns (centre (2,), radius, rms of the
    geometric residuals)."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise ValueError(f"points: must have shape (n >= 3, 2), got shape {p.shape}")
    a = np.column_stack([2.0 * p, np.ones(p.shape[0])])
    sol = np.linalg.lstsq(a, np.sum(p * p, axis=1), rcond=None)[0]
    c = sol[:2].copy()
    r = math.sqrt(max(float(sol[2] + c @ c), 0.0))
    if geometric:
        for _ in range(50):
            d = p - c
            rho = np.linalg.norm(d, axis=1)
            rho = np.where(rho > 0, rho, 1e-300)
            jac = np.column_stack([-d / rho[:, None], -np.ones(p.shape[0])])
            step = np.linalg.lstsq(jac, -(rho - r), rcond=None)[0]
            c += step[:2]
            r += float(step[2])
            if np.linalg.norm(step) <= 1e-13 * max(abs(r), 1e-300):
                break
        r = abs(r)
    rms = float(np.sqrt(np.mean((np.linalg.norm(p - c, axis=1) - r) ** 2)))
    return c, float(r), rms


def resample_polyline(x, n: int) -> np.ndarray:
    """``n`` points equally spaced in arclength along the polyline ``x`` (k, d), any unit; (n, d).
    A single point is repeated; an empty polyline gives zeros of shape (n, d) (d = 3 if unknown)."""
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return np.repeat(x[:1], n, axis=0) if len(x) else np.zeros((n, x.shape[1] if x.ndim == 2 else 3))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, x[:, j]) for j in range(x.shape[1])], axis=1)


def sinusoid_fit(u: np.ndarray, w: np.ndarray) -> dict:
    """Sinusoid metrics of a graph w(u) (u increasing, any length unit). Keys of METRIC_KEYS; None where not defined."""
    from scipy.optimize import curve_fit
    out = dict.fromkeys(["amplitude_bar", "amplitude_fit_bar", "amplitude_spec_bar", "amplitude_pp_bar",
                         "wavelength_bar", "wavelength_fit_bar", "wavelength_spec_bar", "meander_r2"])
    span = float(u[-1] - u[0])
    if span <= 0:
        return out
    n = max(256, min(65536, int(span / 0.02)))
    ug = np.linspace(u[0], u[-1], n)
    wg = np.interp(ug, u, w)
    du = ug[1] - ug[0]
    c1, c0 = np.polyfit(ug - ug[0], wg, 1)
    wd = wg - (c0 + c1 * (ug - ug[0]))
    if float(np.max(np.abs(wd))) < 1e-9:
        out.update(amplitude_bar=0.0, amplitude_fit_bar=0.0, amplitude_spec_bar=0.0, amplitude_pp_bar=0.0)
        return out
    win = np.hanning(n)
    nfft = 1 << int(math.ceil(math.log2(8 * n)))
    spec = np.abs(np.fft.rfft(wd * win, nfft))
    freqs = np.fft.rfftfreq(nfft, du)
    kmin = int(math.ceil(1.5 / span / (freqs[1] - freqs[0])))
    if kmin >= len(spec) - 2:
        return out
    k = kmin + int(np.argmax(spec[kmin:-1]))
    if k <= kmin or k >= len(spec) - 1:  # no interior peak: the signal has no resolved period
        amp_spec = 2.0 * spec[k] / win.sum()
        out.update(amplitude_spec_bar=float(amp_spec))
        out["amplitude_pp_bar"] = float(np.ptp(wd))
        out["amplitude_bar"] = out["amplitude_fit_bar"] = float(0.5 * np.ptp(wd))
        return out
    y0, y1, y2 = np.log(spec[k - 1:k + 2] + 1e-300)
    den = y0 - 2 * y1 + y2
    delta = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    f_peak = (k + delta) * (freqs[1] - freqs[0])
    amp_spec = 2.0 * math.exp(y1 - 0.25 * (y0 - y2) * delta) / win.sum()
    lam_spec = 1.0 / f_peak
    out.update(amplitude_spec_bar=float(amp_spec), wavelength_spec_bar=float(lam_spec))

    def model(x, a, b, lam, c, d):
        return a * np.sin(2 * np.pi * x / lam) + b * np.cos(2 * np.pi * x / lam) + c + d * x

    x = ug - ug[0]
    try:
        # phase from a linear least-squares fit at the spectral wavelength, then the full nonlinear fit
        M = np.column_stack([np.sin(2 * np.pi * x / lam_spec), np.cos(2 * np.pi * x / lam_spec),
                             np.ones_like(x), x])
        lin, *_ = np.linalg.lstsq(M, wg, rcond=None)
        popt, _ = curve_fit(model, x, wg, p0=[lin[0], lin[1], lam_spec, lin[2], lin[3]], maxfev=4000)
        a_fit = float(math.hypot(popt[0], popt[1]))
        lam_fit = float(abs(popt[2]))
        resid = wg - model(x, *popt)
        r2 = 1.0 - float(np.sum(resid ** 2)) / float(np.sum(wd ** 2))
    except (RuntimeError, ValueError):
        a_fit, lam_fit, r2 = None, None, None
    if lam_fit is not None and (not math.isfinite(lam_fit) or lam_fit > span / 1.2):
        a_fit, lam_fit, r2 = None, None, None
    out.update(amplitude_fit_bar=a_fit, wavelength_fit_bar=lam_fit, meander_r2=r2)
    lam = lam_fit if lam_fit is not None else lam_spec
    if span >= 1.5 * lam:
        pps = []
        start = ug[0]
        while start + lam <= ug[-1] + 1e-12:
            sel = (ug >= start) & (ug <= start + lam)
            pps.append(float(np.ptp(wd[sel])))
            start += lam
        out["amplitude_pp_bar"] = float(np.median(pps))
    else:
        out["amplitude_spec_bar"] = out["wavelength_spec_bar"] = None
        out["amplitude_fit_bar"] = out["wavelength_fit_bar"] = out["meander_r2"] = None
    out["amplitude_bar"] = out["amplitude_fit_bar"] if out["amplitude_fit_bar"] is not None else out["amplitude_spec_bar"]
    out["wavelength_bar"] = out["wavelength_fit_bar"] if out["wavelength_fit_bar"] is not None else out["wavelength_spec_bar"]
    return out


def trace_metrics(trace_xy, lgb: float, *, steady_from: float = 0.3, ds_bar: float = 0.02,
                  smooth_bar: float = 0.2, kappa_smooth_bar: float = 1.0, min_loop_bar: float = 0.5,
                  straight_kappa_bar: float = 0.2,
                  with_details: bool = False) -> dict:
    """Dimensionless metrics of a deposited trace.

    trace_xy: (n, 2) [m], the centreline in the belt frame, in deposition order.
    lgb: gravito-bending length L_gb [m] (lengths are returned over it).
    steady_from: fraction of the arclength (at the start) discarded as transient, in [0, 1).
    ds_bar, smooth_bar, min_loop_bar: resampling step, smoothing window and shortest loop [L_gb].
    kappa_smooth_bar: window of the Savitzky-Golay derivative giving the curvature [L_gb].
    straight_kappa_bar: curvature below which the trace counts as straight [1/L_gb].
    with_details: also return "_loops" (list of loop dicts) and "_runs" (coiling runs) for plots.
    Returns a dict with the keys of METRIC_KEYS (None where a metric does not apply).
    """
    try:
        sf = float(steady_from)
    except (TypeError, ValueError):
        sf = float("nan")
    if not (0.0 <= sf < 1.0):
        raise ConfigError(f"steady_from: must be a finite number in [0, 1) [-], got {steady_from!r}")
    for name, val in (("ds_bar", ds_bar), ("smooth_bar", smooth_bar), ("min_loop_bar", min_loop_bar),
                      ("kappa_smooth_bar", kappa_smooth_bar),
                      ("straight_kappa_bar", straight_kappa_bar)):
        _check_positive(name, val, "L_gb" if name != "straight_kappa_bar" else "1/L_gb")
    pts_all, ds = prepare_trace(trace_xy, lgb, ds_bar=ds_bar, smooth_bar=smooth_bar)
    total = ds * (len(pts_all) - 1)
    k0 = int(round(sf * (len(pts_all) - 1)))
    pts = pts_all[k0:]
    if len(pts) < 4:
        pts = pts_all[-4:] if len(pts_all) >= 4 else pts_all
    length = ds * (len(pts) - 1)
    m: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    m.update(length_total_bar=float(total), length_bar=float(length), n_points=int(np.asarray(trace_xy).shape[0]))

    # drift frame: least-squares velocity of the position against arclength
    # (Hann-weighted, so that a periodic pattern cut at an arbitrary phase does not tilt the drift)
    sl = np.arange(len(pts)) * ds
    wt = np.hanning(len(pts) + 2)[1:-1]
    sc = sl - np.average(sl, weights=wt)
    vel = ((wt * sc) @ (pts - np.average(pts, axis=0, weights=wt))) / float((wt * sc) @ sc)
    vnorm = float(np.hypot(*vel))
    m["drift_ratio"] = vnorm
    if vnorm >= 0.1:
        e = vel / vnorm
    else:
        c = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        e = vt[0]
        if np.dot(e, vel) < 0:
            e = -e
    nrm = np.array([-e[1], e[0]])
    rel = pts - pts[0]
    u, w = rel @ e, rel @ nrm
    wl = w - np.polyval(np.polyfit(u, w, 1), u) if np.ptp(u) > 0 else w - w.mean()
    m["excursion_bar"] = float(0.5 * np.ptp(wl))

    # tangent angle and curvature
    d = np.gradient(pts, ds, axis=0)
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    heading = theta - math.atan2(e[1], e[0])
    heading -= 2 * math.pi * round(float(np.median(heading)) / (2 * math.pi))
    # curvature: Savitzky-Golay derivative of theta over kappa_smooth_bar (loops have radii ~ L_gb)
    from scipy.signal import savgol_filter
    kw = int(round(kappa_smooth_bar / ds)) | 1
    if kw >= 5 and len(theta) > kw:
        kappa = savgol_filter(theta, kw, 2, deriv=1, delta=ds, mode="nearest")
    else:
        kappa = np.gradient(theta, ds)
    m["max_heading_deg"] = float(np.degrees(np.max(np.abs(heading))))
    kabs = np.abs(kappa)
    kmed = float(np.median(kabs))
    m["curvature_regularity"] = float(np.mean(np.abs(kabs - kmed) <= 0.35 * kmed)) if kmed > 0 else 0.0

    # crossings and loops
    cr = self_crossings(pts, ds)
    m["self_crossings"] = int(len(cr))
    loops = find_loops(pts, ds, cr, min_loop_bar=min_loop_bar)
    m["loop_count"] = len(loops)
    m["loops_left"] = sum(1 for lp in loops if lp["area"] > 0)
    m["loops_right"] = sum(1 for lp in loops if lp["area"] < 0)
    if loops:
        m["loop_radius_bar"] = float(np.median([lp["radius_eq"] for lp in loops]))
        lens = np.array([lp["length"] for lp in loops])
        m["loop_length_bar"] = float(np.median(lens))
        m["loop_length_cv"] = float(np.std(lens) / np.mean(lens))
        m["crossings_per_loop"] = float(len(cr) / len(loops))
        line = np.polyfit(u, w, 1) if np.ptp(u) > 0 else np.array([0.0, float(np.mean(w))])
        side = []
        for lp in loops:
            cu_, cw_ = (lp["centroid"] - pts[0]) @ e, (lp["centroid"] - pts[0]) @ nrm
            side.append(np.sign(cw_ - np.polyval(line, cu_)) == np.sign(lp["area"]))
        m["side_consistency"] = float(np.mean(side))
    if len(loops) >= 2:
        signs = np.sign([lp["area"] for lp in loops])
        m["loop_alternation"] = float(np.mean(signs[1:] != signs[:-1]))
        cu = np.array([(lp["centroid"] - pts[0]) @ e for lp in loops])
        m["coil_spacing_bar"] = float(np.median(np.abs(np.diff(cu))))

    # straight stretches
    wrapped = np.angle(np.exp(1j * (theta - math.atan2(e[1], e[0]))))
    straight = (np.abs(kappa) < straight_kappa_bar) & (np.abs(wrapped) < math.radians(15))
    edges = np.diff(np.concatenate([[0], straight.astype(np.int8), [0]]))
    runs_straight = list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))
    long_runs = [(a, b) for a, b in runs_straight if (b - a) * ds >= 1.0]
    m["straight_fraction"] = float(sum((b - a) * ds for a, b in long_runs) / length) if length > 0 else 0.0
    if len(loops) >= 2:
        gaps = []
        for la, lb in zip(loops[:-1], loops[1:]):
            ia, ib = int(la["s_end"] / ds), int(lb["s_start"] / ds)
            tot = 0.0
            for a, b in runs_straight:
                lo, hi = max(a, ia), min(b, ib)
                if hi > lo:
                    tot += (hi - lo) * ds
            gaps.append(tot)
        m["straight_gap_bar"] = float(np.median(gaps))

    # turning runs, coiling direction, inversions
    # (on theta every ~0.1 L_gb: the hysteresis is pi, so the subsampling loses nothing)
    sub = max(1, int(round(0.1 / ds)))
    idx = np.arange(0, len(theta), sub)
    if idx[-1] != len(theta) - 1:
        idx = np.append(idx, len(theta) - 1)
    runs = [(int(idx[a]), int(idx[b])) for a, b in turning_runs(theta[idx])]
    coil = [(a, b, theta[b] - theta[a]) for a, b in runs if abs(theta[b] - theta[a]) >= 1.5 * math.pi]
    m["coiling_runs"] = len(coil)
    m["turns"] = float(sum(abs(t) for _, _, t in coil) / (2 * math.pi))
    if len(loops) >= 2 and len(cr) <= 2 * len(loops):
        rev = [0.5 * (la["s_end"] + lb["s_start"]) / ds for la, lb in zip(loops[:-1], loops[1:])
               if np.sign(la["area"]) != np.sign(lb["area"])]
        m["inversion_source"] = "loops"
    else:
        rev = [coil[q][1] for q in range(len(coil) - 1) if np.sign(coil[q][2]) != np.sign(coil[q + 1][2])]
        m["inversion_source"] = "turning"
    m["inversions"] = len(rev)
    if len(rev) >= 2:
        m["inversion_length_bar"] = float(np.mean(np.diff(rev)) * ds)

    # static coiling: circle fit
    if m["drift_ratio"] < 0.15 and m["turns"] >= 1.0:
        _, r, _ = circle_fit(pts)
        m["coil_radius_bar"] = float(r)

    # meanders: a graph w(u) gives amplitude and wavelength along the drift; a trace without crossings
    # that runs backwards (a meander about to fold) is fitted as w(s) against arclength, and its
    # wavelength along the drift is the arclength period times drift_ratio
    du = np.diff(u)
    if len(du) and m["self_crossings"] == 0:
        if np.all(du > 0):
            m.update(sinusoid_fit(u, w))
        elif m["drift_ratio"] > 0.05:
            mm = sinusoid_fit(sl - sl[0], w)
            for key in ("wavelength_bar", "wavelength_fit_bar", "wavelength_spec_bar"):
                if mm[key] is not None:
                    mm[key] *= m["drift_ratio"]
            m.update(mm)

    if with_details:
        m["_loops"] = loops
        m["_runs"] = coil
    return m
