"""MuJoCo top-view rendering (headless EGL) into the line-scan extractor."""
from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
mujoco = pytest.importorskip("mujoco")

from coilbench.linescan.extract import Calibration, extract_trace, stack_columns  # noqa: E402
from coilbench.linescan.render_mujoco import camera_px_per_m, mujoco_frames, pattern_mjcf  # noqa: E402
from coilbench.patterns.metrics import trace_metrics  # noqa: E402
from coilbench.patterns.synthetic import trochoid_trace  # noqa: E402

LGB = 0.033


def _can_render() -> str | None:
    try:
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom type='plane' size='1 1 .1'/></worldbody></mujoco>")
        r = mujoco.Renderer(m, height=8, width=8)
        r.close()
        return None
    except Exception as exc:  # no GL context on this machine
        return f"MuJoCo cannot render here ({type(exc).__name__}: {exc})"


@pytest.mark.skipif(_can_render() is not None, reason=str(_can_render()))
def test_mujoco_rendered_loops_recovered():
    # physical deposition order runs along -x (see test_linescan_extract.py): the clockwise trochoid
    # reversed has counter-clockwise (left) loops
    tr = trochoid_trace(drift=0.6, radius=1.2, loops=3, sense=-1, lgb=LGB)[::-1]
    tr = tr - [tr[:, 0].min(), tr[:, 1].mean()]
    distance, height = 0.25, 240
    ppm = camera_px_per_m(height=height, distance=distance)       # 1159 px/m: rod 3.7 px wide
    vb, fps = 0.02, 0.02 * ppm / 3.0                              # 3 belt px per frame
    frames = mujoco_frames(pattern_mjcf(tr, rod_radius=1.6e-3), x_start=0.0, x_end=float(tr[:, 0].max()),
                           belt_speed=vb, fps=fps, distance=distance, width=16, height=height)
    st = stack_columns(frames, 8)
    ex = extract_trace(st, Calibration(px_per_m=ppm, belt_speed=vb, fps=fps), rod_width_px=3.7)
    m = trace_metrics(ex.trace, LGB, steady_from=0.0)
    m0 = trace_metrics(tr, LGB, steady_from=0.0)
    assert m["loop_count"] == 3 and (m["loops_left"], m["loops_right"]) == (3, 0)
    assert (m0["loops_left"], m0["loops_right"]) == (3, 0)
    assert m["coil_spacing_bar"] == pytest.approx(m0["coil_spacing_bar"], rel=0.02)
    assert m["loop_radius_bar"] == pytest.approx(m0["loop_radius_bar"], rel=0.05)
    # shape up to a translation: the extractor's origin is a convention (x = 0 at frame 0, y = 0 at the
    # middle row, which is half a pixel off MuJoCo's optical axis, as is the kept column 8 of 16)
    from trace_alignment import align
    ext, d = align(ex.trace, tr)
    assert np.median(d) < 0.5 / ppm and d.max() < 3.0 / ppm
    assert np.hypot(*(ext[0] - tr[0])) < 3.0 / ppm  # the same end comes first (deposition order)
