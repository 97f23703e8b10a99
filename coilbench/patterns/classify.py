"""Explainable classification of a deposited trace into the coiling patterns of Jawed et al. (2014).

``classify_trace(trace_xy, lgb)`` returns a :class:`Classification` whose ``label`` is one of
:data:`LABELS`, with a ``confidence`` in [0, 1] and the ``features`` that decided it (a subset of the
metrics of :func:`coilbench.patterns.metrics.trace_metrics`, plus ``rule``: the rule that fired).

The rules, applied in this order to the steady part of the trace (lengths in L_gb; see metrics.py for
the definition of every feature):

1. **static coiling** -- the trace coils (``turns`` >= 1.5 full turns of the tangent in coiling runs)
   but barely drifts: ``drift_ratio`` < 0.15 (net displacement over arclength; -> 1 - epsilon = 0 for
   v_b -> 0), and regularly: ``curvature_regularity`` >= 0.9 (most of the trace has a curvature close
   to the median one, as on a circle). Coiling-direction reversals (``inversions``) are allowed
   (naturally curved rods).
2. **meandering** -- no self-crossing, no coiling run, and a sinusoid explains the lateral coordinate
   (fit R^2 ``meander_r2`` >= 0.5 over at least 1.5 wavelengths) with a semi-amplitude
   ``amplitude_bar`` >= ``straight_tol`` (default 0.02 L_gb, about a third of a rod radius for the
   paper's rods). A meander that folds back (runs backwards) but does not cross itself still counts.
3. **straight** -- otherwise, with no self-crossing and no coiling run, if the lateral excursion about the
   drift line ``excursion_bar`` (half its peak-to-peak range) is below ``straight_exc`` (default
   0.1 L_gb): pixel noise and sub-threshold wiggles are tolerated.
4. With at least three loops (sub-curves closed by a self-crossing):

   a. **stretched coiling** -- the loops are separated by long straight catenary stretches: the median
      straight stretch between successive loops ``straight_gap_bar`` >= ``gap_min`` (default 1.0 L_gb)
      and at least ``gap_ratio`` (default 0.5) of the median loop length ``loop_length_bar``; if the
      loops also pass the alternating test (b), the stretch must be at least a whole loop length
      (alternating loops have straight-ish connecting stretches too).
   Otherwise the loops must be regular, ``loop_length_cv`` <= 0.4, and then:

   b. **alternating loops** -- successive loops turn in opposite senses (fall on opposite sides of the
      centreline): ``loop_alternation`` (fraction of successive loop pairs with opposite sense) >= 0.75,
      each loop crosses only itself: ``crossings_per_loop`` <= 1.5, and the loops lie on the side they
      turn to: ``side_consistency`` >= 0.75.
   c. **translated coiling** -- the loops all turn the same way (coiling to one side):
      ``loop_alternation`` <= 0.25, and either lie on the side they turn to (``side_consistency``
      >= 0.75) or have a steady curvature (``curvature_regularity`` >= 0.5).
5. Anything else -- **other** (mixed senses, a single loop, no periodic structure, ...).

Confidence: each rule compares its deciding features with their thresholds; the confidence is the
smallest margin mapped through a logistic, ``1/(1 + exp(-margin/scale))``, so a trace right at a
threshold gets 0.5 and one far from every threshold gets close to 1. "other" has confidence 0.5 unless
it is far from every rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .metrics import trace_metrics

LABELS = ("straight", "meandering", "stretched coiling", "alternating loops", "translated coiling",
          "static coiling", "other")

__all__ = ["LABELS", "Classification", "classify_trace", "classify_metrics"]


@dataclass(frozen=True, kw_only=True)
class Classification:
    """label: one of LABELS. confidence: in [0, 1]. features: the metrics that decided it, plus 'rule'."""
    label: str
    confidence: float
    features: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"label": self.label, "confidence": self.confidence, "features": dict(self.features)}


def _sig(margin: float, scale: float) -> float:
    return 1.0 / (1.0 + math.exp(-max(min(margin / scale, 50.0), -50.0)))


def classify_metrics(m: dict, *, straight_tol: float = 0.02, straight_exc: float = 0.1, gap_min: float = 1.0,
                     gap_ratio: float = 0.5) -> Classification:
    """Apply the rules of the module docstring to a metrics dict from ``trace_metrics``."""
    f = {k: m.get(k) for k in ("self_crossings", "loop_count", "loops_left", "loops_right", "loop_alternation",
                               "turns", "coiling_runs", "curvature_regularity", "inversions", "drift_ratio", "straight_gap_bar",
                               "amplitude_bar", "wavelength_bar", "meander_r2", "loop_radius_bar",
                               "coil_radius_bar", "loop_length_bar", "loop_length_cv", "crossings_per_loop", "side_consistency")}
    turns = m.get("turns") or 0.0
    drift = m.get("drift_ratio") or 0.0
    nx = m.get("self_crossings") or 0
    nl = m.get("loop_count") or 0
    ncoil = m.get("coiling_runs") or 0

    # 1. static coiling
    reg = m.get("curvature_regularity") or 0.0
    if turns >= 1.5 and drift < 0.15 and reg >= 0.9:
        conf = min(_sig(turns - 1.5, 0.5), _sig(0.15 - drift, 0.03), _sig(reg - 0.9, 0.02))
        return Classification(label="static coiling", confidence=conf, features={**f, "rule": "1 static coiling"})

    if nx == 0 and ncoil == 0:
        exc = m.get("excursion_bar") or 0.0
        amp = m.get("amplitude_bar")
        r2 = m.get("meander_r2")
        f["excursion_bar"] = exc
        if r2 is not None and r2 >= 0.5 and amp is not None and amp >= straight_tol:
            conf = min(_sig(amp - straight_tol, 0.2 * straight_tol), _sig(r2 - 0.5, 0.1))
            return Classification(label="meandering", confidence=conf, features={**f, "rule": "2 meandering"})
        if exc < straight_exc:
            conf = _sig(straight_exc - exc, 0.2 * straight_exc)
            if r2 is not None and amp is not None and r2 >= 0.5:
                conf = min(conf, _sig(straight_tol - amp, 0.2 * straight_tol))
            return Classification(label="straight", confidence=conf, features={**f, "rule": "3 straight"})
        return Classification(label="other", confidence=0.5, features={**f, "rule": "5 other (no loops, not periodic)"})

    if nl >= 3:
        gap = m.get("straight_gap_bar") or 0.0
        alt = m.get("loop_alternation") or 0.0
        cpl = m.get("crossings_per_loop") or 0.0
        cv = m.get("loop_length_cv") or 0.0
        loop_len = m.get("loop_length_bar") or 0.0
        need = max(gap_min, gap_ratio * loop_len)
        side = m.get("side_consistency") or 0.0
        alternating = alt >= 0.75 and cpl <= 1.5 and side >= 0.75 and cv <= 0.4
        # alternating loops have connecting stretches too; only much longer ones make them stretched
        need_s = max(need, loop_len) if alternating else need
        if gap >= need_s:
            conf = _sig(gap - need_s, 0.2 * need_s)
            return Classification(label="stretched coiling", confidence=conf,
                                  features={**f, "rule": "4a stretched coiling"})
        if cv <= 0.4:
            if alternating:
                # the stretched test this trace passed compared the gap with need_s (a loop length)
                conf = min(_sig(alt - 0.75, 0.05), _sig(need_s - gap, 0.2 * need_s), _sig(1.5 - cpl, 0.1),
                           _sig(0.4 - cv, 0.05), _sig(side - 0.75, 0.05))
                return Classification(label="alternating loops", confidence=conf,
                                      features={**f, "rule": "4b alternating loops"})
            if alt <= 0.25 and (reg >= 0.5 or side >= 0.75):
                conf = min(_sig(0.25 - alt, 0.05), _sig(need - gap, 0.2 * need),
                           max(_sig(reg - 0.5, 0.05), _sig(side - 0.75, 0.05)), _sig(0.4 - cv, 0.05))
                return Classification(label="translated coiling", confidence=conf,
                                      features={**f, "rule": "4c translated coiling"})
        return Classification(label="other", confidence=0.5,
                              features={**f, "rule": "5 other (loops neither alternating nor one-sided, or irregular)"})
    return Classification(label="other", confidence=0.5, features={**f, "rule": "5 other (fewer than three loops)"})


def classify_trace(trace_xy, lgb: float, *, steady_from: float = 0.3, straight_tol: float = 0.02,
                   straight_exc: float = 0.1, gap_min: float = 1.0, gap_ratio: float = 0.5) -> Classification:
    """Classify a deposited trace.

    trace_xy: (n, 2) [m], centreline in the belt frame in deposition order. lgb: L_gb [m].
    steady_from: fraction of the arclength discarded at the start [-]. straight_tol: smallest meander
    semi-amplitude [L_gb]. straight_exc: largest lateral excursion of a straight trace [L_gb]. gap_min, gap_ratio: straight-stretch thresholds of stretched
    coiling ([L_gb] and [-], see the module docstring).
    """
    m = trace_metrics(trace_xy, lgb, steady_from=steady_from, with_details=True)
    return classify_metrics(m, straight_tol=straight_tol, straight_exc=straight_exc, gap_min=gap_min,
                            gap_ratio=gap_ratio)
