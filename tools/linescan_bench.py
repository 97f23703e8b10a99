"""Benchmarks of issue 7: column stacking fps (320x240 video), classification time per trace, and MuJoCo
rendering fps at 320x240 with fast settings (shadows, reflections, skybox off). Run with `nice`:

    MUJOCO_GL=egl nice python tools/linescan_bench.py
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")



def bench_stacking(n_frames: int = 1000) -> dict:
    from coilbench.linescan.extract import stack_columns
    from coilbench.linescan.raster import CODECS, BeltView, trace_frames, write_video
    from coilbench.patterns.synthetic import sine_trace
    view = BeltView(px_per_m=1000.0, noise=4.0, texture=8.0)
    frames = list(trace_frames(sine_trace(amplitude=1.0, wavelength=10, periods=8), view=view,
                               belt_speed=0.03, fps=10))[:n_frames]
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for codec, ext in CODECS.items():
            p = Path(d) / f"v{ext}"
            write_video(frames, p, fps=30, codec=codec)
            best = float("inf")
            for _ in range(3):  # best of 3: the machine is shared
                t0 = time.perf_counter()
                st = stack_columns(p, 160)
                best = min(best, time.perf_counter() - t0)
            out[codec] = st.shape[1] / best
    return out


def bench_classify(n: int = 70) -> dict:
    """ms per trace (mean over the set, best of 3 passes) and the slowest single trace (best of 3)."""
    from coilbench.patterns.classify import classify_trace
    from coilbench.patterns.synthetic import make_dataset
    ds = make_dataset(n // 7, seed=3)
    per = np.full(len(ds), np.inf)
    for _ in range(3):
        for i, (_, tr, _) in enumerate(ds):
            t0 = time.perf_counter()
            classify_trace(tr, 0.033)
            per[i] = min(per[i], time.perf_counter() - t0)
    return {"mean_ms": float(per.mean() * 1e3), "max_ms": float(per.max() * 1e3),
            "mean_points": float(np.mean([len(t) for _, t, _ in ds]))}


def bench_mujoco(n_frames: int = 100) -> dict:
    """Render fps of the pattern model (a sine of 4 wavelengths as 5 mm capsules on a plane)."""
    from coilbench.linescan.render_mujoco import mujoco_frames, pattern_mjcf
    from coilbench.patterns.synthetic import sine_trace
    tr = sine_trace(amplitude=1.0, wavelength=10.0, periods=4)
    xml = pattern_mjcf(tr, rod_radius=1.6e-3)
    out = {"capsules": xml.count('type="capsule"')}
    for w in (320, 16):
        best = 0.0
        for _ in range(2):
            t0 = time.perf_counter()
            k = sum(1 for _ in mujoco_frames(xml, x_start=0.0, x_end=n_frames * 1e-3, belt_speed=1e-3, fps=1.0,
                                             width=w, height=240))
            best = max(best, k / (time.perf_counter() - t0))
        out[f"fps_{w}x240"] = best
    return out


if __name__ == "__main__":
    print("column stacking, 320x240 video, frames/s:", {k: round(v) for k, v in bench_stacking().items()})
    print("classification per trace:", bench_classify())
    try:
        print("MuJoCo render (shadows/reflection/skybox off, no MSAA, coarse capsules):", bench_mujoco())
    except Exception as exc:  # report, do not hide
        print("MuJoCo render failed:", type(exc).__name__, exc)
