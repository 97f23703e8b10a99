"""The line-scan of a simulated run recovers the solver's own trace.

A DER belt run (the translated-coiling preset, 60 s: two loops, one crossing at a shallow angle) is drawn
into frames with the OpenCV rasteriser, stacked, extracted, and compared with the solver's trace.
Tolerance: up to a translation, median distance < 0.5 px (measured 0.12 and 0.36 px on the 60 s
translated and alternating runs) and max < 3.5 px (measured 1.7 and 2.4 px, at the self-crossings,
where the tracker bridges the two strokes; 1 px = 1 mm here, L_gb = 33 px), and the same loop count
and loop senses as the solver's trace.
"""
from __future__ import annotations

import numpy as np
import pytest

from coilbench.linescan.extract import Calibration, extract_trace, stack_columns
from coilbench.linescan.raster import BeltView, trace_frames
from coilbench.patterns.metrics import trace_metrics


@pytest.mark.slow
def test_linescan_of_a_der_run_recovers_its_trace(tmp_path):
    from coilbench.backends import load_backend
    from coilbench.scene import load_scene
    scene = load_scene("belt-translated")
    mod = load_backend("der", scene.kind)  # raises if unavailable: the DER is a core dependency
    res = mod.run(scene, tmp_path)
    assert res.status.value == "ok", res.message
    tr = np.asarray(res.trace, float)
    lgb = scene.derived()["Lgb_m"]
    ppm, vb, fps = 1000.0, scene.params["belt.speed"], scene.params["belt.speed"] * 1000.0 / 2.0  # 2 px/frame
    view = BeltView(px_per_m=ppm, height=240, rod_width_px=2 * scene.params["rod.radius"] * ppm,
                    noise=6.0, texture=12.0, lighting=0.4, blur=0.8, seed=3)
    centred = tr - [0.0, 0.5 * (tr[:, 1].max() + tr[:, 1].min())]
    st = stack_columns(trace_frames(centred, view=view, belt_speed=vb, fps=fps), view.width // 2)
    ex = extract_trace(st, Calibration(px_per_m=ppm, belt_speed=vb, fps=fps), rod_width_px=view.rod_width_px)
    from trace_alignment import align
    # distances to the solver's polyline (nodes dl = 2.5 mm apart), resampled every 0.1 mm
    ext, d = align(ex.trace, centred)
    assert np.median(d) < 0.5 / ppm and d.max() < 3.5 / ppm
    m, m0 = trace_metrics(ext, lgb, steady_from=0.0), trace_metrics(centred, lgb, steady_from=0.0)
    assert m0["loop_count"] >= 2
    assert (m["loop_count"], m["loops_left"], m["loops_right"]) == (m0["loop_count"], m0["loops_left"], m0["loops_right"])
