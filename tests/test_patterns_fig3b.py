"""Fig. 3B on simulated runs: the paper's example points, run fresh with the DER, are classified
as their paper labels -- for the two points where the DER reproduces the label at every seed tried.

The classifier's thresholds were tuned on synthetic traces and on DER runs of these presets at
``run.seed = 0``; here every point runs with ``run.seed = 3``, used neither for the tuning nor in the
study of tools/classify_fig3b.py (seeds 1, 2), so each label is a prediction.

Reduced size (stated): the presets (H = 50 cm, H_bar = 15.2, the paper's v and vb) with
``numerics.dl = 1 cm`` (L_gb/3.3; the tool's runs use the same dl and the preset's dt = 10 ms), run long
enough to lay DEPOSITED L_gb besides the initial vertical rod (about 15 L_gb, laid first); the trace
after its first SKIP L_gb is classified. The loop rules need three whole loops: stretched-coiling
loops come every ~24 L_gb and alternating loops every ~16 L_gb (tool, seeds 1, 2), so these lengths
leave half a period of margin or more (with SKIP = 5, the labels of seeds 1 and 2 settled at 65-67 and
61-62 L_gb of trace; these runs lay about 79 and 75 L_gb).
Not faster: dt = 50 ms turns point II into a meander (tool, seed 1), so dt stays at 10 ms.

Not asserted, because the DER does not give the paper's label at every seed (the initial perturbation
picks the state; one seed would test the seed, not the classifier; numbers in the tool's report):

* I (meandering, eps = 0.13): seed 1 meanders from the start (A = 1.16, lambda = 9.35 L_gb, 'meandering'
  0.99); seed 2 stays straight for 124 L_gb with two isolated loops ('other'); seed 3 is still in the
  start-up (a straight stretch, then an overshoot fold) after 44 L_gb ('other', meander R^2 0.42).
* IV (translated coiling, eps = 0.7): seed 2 lays translated coiling (one-sided loops, 0.99); seed 1
  loops whose sense alternates at every loop, each connecting stroke crossing the neighbouring loop
  (two crossings per loop: 'other').
"""
from __future__ import annotations

import numpy as np
import pytest

SEED = 3
SKIP = 5.0         # L_gb of trace discarded before classifying
DEPOSITED = {"stretched": 65.0, "alternating": 60.0}   # L_gb besides the initial rod
PAPER = {"stretched": "stretched coiling", "alternating": "alternating loops"}


def _run(point: str):
    from coilbench.backends.der import run_belt
    from coilbench.scene import load_scene
    over = {"numerics.dl": 0.01, "run.seed": SEED}
    sc = load_scene(f"belt-{point}", over)
    lgb = sc.derived()["Lgb_m"]
    sc = sc.with_overrides({**over, "run.duration": (DEPOSITED[point] * lgb + sc["deploy.height"]) / sc["deploy.speed"]})
    res = run_belt(sc)
    assert res.status.value == "ok", res.message
    return np.asarray(res.trace, float), lgb


@pytest.mark.slow
@pytest.mark.parametrize("point", list(PAPER))
def test_fig3b_point_is_classified_as_its_paper_label(point):
    from coilbench.patterns.classify import classify_trace
    tr, lgb = _run(point)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tr, axis=0).T))]) / lgb
    assert s[-1] >= DEPOSITED[point] + 10.0, s[-1]    # the run laid what it should (no stalled deposition)
    c = classify_trace(tr[s >= SKIP], lgb, steady_from=0.0)
    assert c.label == PAPER[point], c.as_dict()
    assert c.confidence > 0.5, c.as_dict()
