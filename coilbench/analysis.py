"""The analysis step of a run: the metrics computed the same way for every backend.

The runner calls :func:`analyse` once per run, after the backend returns its :class:`~coilbench.result.RunResult`
and before the outputs are written, so that no backend carries its own copy of these computations:

belt scenes
    :func:`trace_analysis` of the deposited trace: every scalar metric of
    :func:`coilbench.patterns.metrics.trace_metrics`, the pattern label and confidence of
    :func:`coilbench.patterns.classify.classify_trace`, and ``deposited_length_bar`` (the trace's arclength over
    L_gb). A trace too short to analyse leaves them None; a metric that cannot be computed is reported in
    ``pattern_error`` and never stops the run.
helix scenes
    :func:`helix_analysis` of the equilibrium centreline against the localized helix
    (:class:`solvers.closed_forms.LocalizedHelix`): PyElastica's envelope errors, the buckle's offset, the largest
    tangent angle and the lateral displacement, and the backend's end tension and torque against T and M.
cantilever scenes
    ``tip_deflection_theory_m`` from :func:`solvers.closed_forms.cantilever_tip_deflection` for a straight rod
    (None for a naturally curved one) and ``tip_deflection_rel_error`` (None when the deflection is below
    1e-3 L, where the relative error means nothing), from the backend's ``tip_deflection_m``.

The same :func:`trace_analysis` serves replay (a recording's final trace) and the sweep figures;
:func:`meander_regularity` tells the figures whether a meander is steady over its analysed window.
"""
from __future__ import annotations

import math

import numpy as np

from .patterns.metrics import METRIC_KEYS

MIN_TRACE_POINTS = 8       # shorter traces have no pattern metrics
# A meander is "regular" over the analysed window (the classifier's steady part, arclength fraction 0.3 to 1)
# if each half of the window is a sinusoid (no self-crossing, fit R^2 >= REGULAR_R2) and the two halves
# agree in wavelength and semi-amplitude within these fractions of their mean: a meander still growing out
# of the start-up (near onset) or changing state inside the window fails (see meander_regularity).
REGULAR_R2 = 0.8
REGULAR_DLAMBDA = 0.10
REGULAR_DA = 0.20

#: the keys :func:`trace_analysis` always returns (None where not defined)
TRACE_KEYS = ("deposited_length_bar", "pattern", "pattern_confidence") + tuple(
    k for k in METRIC_KEYS if k not in ("n_points",))


def trace_analysis(trace_xy, lgb: float, *, steady_from: float = 0.3) -> dict:
    """Pattern metrics of a deposited trace.

    trace_xy: (n, 2) [m], the centreline in the belt frame in deposition order, or None.
    lgb: the gravito-bending length L_gb [m]; lengths are returned over it ("_bar").
    steady_from: fraction of the trace's arclength discarded at the start as transient [-].
    Returns a dict with the keys of :data:`TRACE_KEYS` (None where a metric does not apply), plus
    ``pattern_error`` when the metrics could not be computed."""
    from .patterns.classify import classify_metrics
    from .patterns.metrics import trace_metrics
    out: dict = dict.fromkeys(TRACE_KEYS)
    if trace_xy is None:
        return out
    tr = np.asarray(trace_xy, dtype=float).reshape(-1, 2)
    if len(tr) >= 2:
        out["deposited_length_bar"] = float(np.linalg.norm(np.diff(tr, axis=0), axis=1).sum() / lgb)
    if len(tr) < MIN_TRACE_POINTS:
        return out
    try:
        m = trace_metrics(tr, lgb, steady_from=steady_from, with_details=True)
        c = classify_metrics(m)
    except Exception as exc:  # a degenerate trace: report it, never lose the run over a metric
        out["pattern_error"] = f"{type(exc).__name__}: {exc}"
        return out
    for k in TRACE_KEYS:
        if k in m:
            out[k] = m[k]
    out["pattern"] = c.label
    out["pattern_confidence"] = float(c.confidence)
    return out


def cantilever_analysis(scene, tip_deflection_m: float | None) -> dict:
    """Closed-form tip deflection of the cantilever scene's load and the relative error of the backend's."""
    from solvers.closed_forms import cantilever_tip_deflection
    from solvers.scales import bending_stiffness
    p = scene.params
    out = {"tip_deflection_theory_m": None, "tip_deflection_rel_error": None, "tip_error_over_length": None}
    if p["rod.kappa_n"] != 0:
        return out  # the closed forms are for straight rods
    L, r = p["rod.length"], p["rod.radius"]
    q = p["rod.density"] * math.pi * r ** 2 * p["run.gravity"]
    theory = cantilever_tip_deflection(load=p["cantilever.load"], length=L,
                                       EI=bending_stiffness(r, p["rod.young"]), weight_per_length=q,
                                       tip_force=p["cantilever.tip_force"], end_moment=p["cantilever.end_moment"])
    out["tip_deflection_theory_m"] = theory
    if tip_deflection_m is not None:
        out["tip_error_over_length"] = abs(tip_deflection_m - theory) / L
        if abs(theory) > 1e-3 * L:
            out["tip_deflection_rel_error"] = tip_deflection_m / theory - 1.0
    return out


HELIX_KEYS = ("envelope_l1", "envelope_l2", "envelope_linf", "buckle_offset_m", "theta_max_rad", "theta_max_theory_rad",
              "theta_max_error_rad", "lateral_max_error_m", "lateral_max_theory_m", "tension_theory_N",
              "torque_theory_Nm", "tension_rel_error", "torque_rel_error")


def helix_envelope(positions):
    """PyElastica's envelope of a centreline (examples/HelicalBucklingCase, ``envelope``).

    positions (n_nodes, 3) [m]. With the axis from the first to the last node and phi_j the angle of edge j's
    tangent to it: returns (s (n_edges,) [m], the arclength of each edge's midpoint from the first node,
    phi (n_edges,) [rad], envelope (n_edges,) [-] = (cos phi - cos phi_max) / (1 - cos phi_max), phi_max the
    largest phi: 0 at the buckle's centre, 1 far from it)."""
    x = np.asarray(positions, dtype=float)
    axis = (x[-1] - x[0]) / np.linalg.norm(x[-1] - x[0])
    e = np.diff(x, axis=0)
    le = np.linalg.norm(e, axis=1)
    cos_phi = np.clip((e @ axis) / le, -1.0, 1.0)
    phi = np.arccos(cos_phi)
    cmax = math.cos(float(phi.max()))
    env = (cos_phi - cmax) / (1.0 - cmax) if cmax < 1.0 else np.ones_like(cos_phi)
    return np.cumsum(le) - 0.5 * le, phi, env


def helix_analysis(positions, *, length: float, bending: float, twisting: float, slack: float, turns: float,
                   end_tension: float | None = None, end_torque: float | None = None) -> dict:
    """A clamped, twisted rod's equilibrium against the localized helix of the same L [m], B [N m^2], C [N m^2],
    slack D [m] and end rotation 2 pi turns [rad].

    positions (n_nodes, 3) [m], the centreline, its ends on the clamps' axis (None: only the closed form's values
    and the end loads' errors). The closed form's
    normalised envelope is 1 - (1 - cos theta(s - s0)) / (1 - cos theta(0)), evaluated on the edges' midpoints
    with s0 the buckle's centre (the vertex of the parabola through the three edges of largest phi);
    ``envelope_l1`` = sum |e| / n_edges, ``envelope_l2`` = |e|_2 / n_edges, ``envelope_linf`` = max |e| (PyElastica's
    norms, ``calculate_error_norm``). ``buckle_offset_m``: s0 less half the centreline's length.
    ``theta_max_rad``: the largest tangent angle (phi_max) against theta(0). ``lateral_max_error_m``: the largest
    difference of the nodes' distance to the axis from rho(s - s0). ``tension_rel_error``, ``torque_rel_error``: the
    backend's end tension [N] and torque [N m] over T and M, less 1 (None without them). A rod that did not buckle
    (phi_max < 1e-6 rad) leaves the centreline metrics None."""
    from solvers.closed_forms import LocalizedHelix
    out: dict = dict.fromkeys(HELIX_KEYS)
    cf = LocalizedHelix(length=length, bending=bending, twisting=twisting, slack=slack, rotation=2.0 * math.pi * turns)
    out.update(tension_theory_N=cf.tension, torque_theory_Nm=cf.moment,
               theta_max_theory_rad=float(cf.envelope(0.0)), lateral_max_theory_m=float(cf.lateral(0.0)))
    if end_tension is not None:
        out["tension_rel_error"] = end_tension / cf.tension - 1.0
    if end_torque is not None:
        out["torque_rel_error"] = end_torque / cf.moment - 1.0
    if positions is None:
        return out
    x = np.asarray(positions, dtype=float)
    s, phi, env = helix_envelope(x)
    if phi.max() < 1e-6 or len(s) < 3:
        return out
    k = int(np.clip(np.argmax(phi), 1, len(s) - 2))
    y = phi[k - 1:k + 2]
    curv = y[0] - 2.0 * y[1] + y[2]
    h = 0.5 * (s[k + 1] - s[k - 1])
    s0 = s[k] + (0.5 * h * (y[0] - y[2]) / curv if curv < 0 else 0.0)
    e = env - (1.0 - cf.one_minus_cos(s - s0) / cf.one_minus_cos(0.0))
    n = len(e)
    s_nodes = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    out.update(envelope_l1=float(np.sum(np.abs(e)) / n), envelope_l2=float(np.linalg.norm(e) / n),
               envelope_linf=float(np.max(np.abs(e))), buckle_offset_m=float(s0 - 0.5 * s_nodes[-1]),
               theta_max_rad=float(phi.max()))
    out["theta_max_error_rad"] = out["theta_max_rad"] - out["theta_max_theory_rad"]
    axis = (x[-1] - x[0]) / np.linalg.norm(x[-1] - x[0])
    r = x - x[0]
    rho = np.linalg.norm(r - np.outer(r @ axis, axis), axis=1)
    out["lateral_max_error_m"] = float(np.max(np.abs(rho - cf.lateral(s_nodes - s0))))
    return out


def analyse(scene, result) -> dict:
    """The metrics the runner adds to a backend's ``result.metrics`` (see the module docstring)."""
    if scene.kind == "belt":
        # a run without a trace (a backend that reports its own pattern metrics, or none) keeps its metrics
        return {} if result.trace is None else trace_analysis(result.trace, scene.derived()["Lgb_m"])
    if scene.kind == "cantilever":
        return cantilever_analysis(scene, result.metrics.get("tip_deflection_m"))
    if scene.kind == "helix":
        from .result import Status
        p = scene.params
        # a run that did not reach equilibrium is not compared (its state is the solver's start)
        return helix_analysis(result.positions if result.status is Status.OK else None, length=p["helix.length"], bending=p["helix.bending_stiffness"],
                              twisting=p["helix.twisting_stiffness"], slack=p["helix.slack"], turns=p["helix.turns"],
                              end_tension=result.metrics.get("end_tension_N"),
                              end_torque=result.metrics.get("end_torque_Nm"))
    return {}


def meander_regularity(trace_xy, lgb: float, *, steady_from: float = 0.3) -> dict:
    """Split the steady part of a trace (arclength fraction steady_from..1) into two halves and fit each.

    trace_xy: (n, 2) [m]; lgb [m]. Returns {"regular": bool, "reason": str, "halves": [metrics of each half:
    amplitude_bar, wavelength_bar, meander_r2, self_crossings]}.
    """
    from .patterns.metrics import trace_metrics
    tr = np.asarray(trace_xy, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))])
    bounds = [steady_from * s[-1], 0.5 * (1.0 + steady_from) * s[-1], s[-1]]
    halves = []
    for lo, hi in zip(bounds, bounds[1:]):
        part = tr[(s >= lo) & (s <= hi)]
        if len(part) < 10:
            return {"regular": False, "reason": "too few trace points in a half of the window", "halves": halves}
        m = trace_metrics(part, lgb, steady_from=0.0)
        halves.append({k: m.get(k) for k in ("amplitude_bar", "wavelength_bar", "meander_r2", "self_crossings")})
    for i, h in enumerate(halves):
        if h["self_crossings"]:
            return {"regular": False, "reason": f"half {i + 1} of the window crosses itself", "halves": halves}
        if h["meander_r2"] is None or h["meander_r2"] < REGULAR_R2:
            r2 = "none" if h["meander_r2"] is None else f"{h['meander_r2']:.2f}"
            return {"regular": False, "reason": f"half {i + 1}: sinusoid R^2 {r2} < {REGULAR_R2}", "halves": halves}
    (a1, l1), (a2, l2) = [(h["amplitude_bar"], h["wavelength_bar"]) for h in halves]
    dl, da = abs(l1 - l2) / (0.5 * (l1 + l2)), abs(a1 - a2) / (0.5 * (a1 + a2))
    if dl > REGULAR_DLAMBDA:
        return {"regular": False, "reason": f"halves' wavelengths {l1:.2f}, {l2:.2f} differ by {100 * dl:.0f} % "
                f"> {100 * REGULAR_DLAMBDA:.0f} %", "halves": halves}
    if da > REGULAR_DA:
        return {"regular": False, "reason": f"halves' amplitudes {a1:.2f}, {a2:.2f} differ by {100 * da:.0f} % "
                f"> {100 * REGULAR_DA:.0f} %", "halves": halves}
    return {"regular": True, "reason": "", "halves": halves}
