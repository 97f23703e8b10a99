"""Line-scan benchmarks: column stacking fps (320x240 video, per codec, and a frame stream), the share
of it that is decoding, classification time per trace, and MuJoCo rendering fps at 320x240 with fast
settings (shadows, reflections, skybox off). Run with `nice`, alone on the machine if possible:

    MUJOCO_GL=egl nice python tools/linescan_bench.py [--frames 1000] [--repeat 3] [--skip-mujoco]

Timings are process CPU time (see _best), so that they mean something on a shared machine.

Stacking, measured side by side in one run on the same 1000-frame video (best of --repeat passes):

* ``decode only``: ``cap.grab()`` over the whole file (FFmpeg decodes in grab; no colour conversion,
  no copy to Python) -- the floor for any reader built on OpenCV's VideoCapture;
* ``stack (raw)``: ``stack_columns(path, c)``, which reads frames in the codec's own pixel format
  (luma plane of YUV; CAP_PROP_CONVERT_RGB = 0) into one reused buffer and copies one column;
* ``stack (BGR)``: ``stack_columns(path, c, raw=False)``: decoded to BGR (full-frame colour
  conversion), one reused buffer;
* ``stack+motion``: ``stack_columns(path, c, motion=True)``, what ``coilbench trace`` runs: the same read
  plus the belt-motion probe (phase correlation of frame differences on up to 48 frame triples);
* ``before``: the loop of the first version (``cap.read()`` allocating a BGR frame per frame, the
  column converted to grey per frame, a Python list of columns);
* decode share = decode-only time / stack (raw) time.

Videos: mp4v, MJPG and FFV1 written from BGR frames (as a colour camera file would be), and FFV1 written
from the grey frames (GRAY8, what write_video now does with grey frames). Frame stream: the same frames
as a list of (h, w) uint8 arrays (no decode).
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _frames(n_frames: int) -> list[np.ndarray]:
    from coilbench.linescan.raster import BeltView, trace_frames
    from coilbench.patterns.synthetic import sine_trace
    view = BeltView(px_per_m=1000.0, noise=4.0, texture=8.0)
    tr = sine_trace(amplitude=1.0, wavelength=10, periods=12)
    frames = list(trace_frames(tr, view=view, belt_speed=0.03, fps=10))[:n_frames]
    assert len(frames) == n_frames, len(frames)
    return frames


def _before(path: Path, column: int) -> np.ndarray:
    """The first version's loop, for a side-by-side ratio."""
    import cv2
    bgr = np.array([0.114, 0.587, 0.299], np.float32)
    cap = cv2.VideoCapture(str(path))
    cols = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        cols.append(frame[:, column] @ bgr)
    cap.release()
    return np.stack(cols, axis=1)


def _decode_only(path: Path) -> int:
    import cv2
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.grab():
        n += 1
    cap.release()
    return n


def _best(fn, repeat: int) -> tuple[float, object]:
    """Best of ``repeat`` runs of the process CPU time (all threads) [s], and fn's result. CPU time, not
    wall time: on a shared machine the wall time measures the other users; on an idle machine a
    single-threaded reader's wall time equals it (FFmpeg may decode FFV1 on 2 threads: wall <= CPU)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def bench_stacking(n_frames: int = 1000, repeat: int = 3) -> dict:
    import cv2

    from coilbench.linescan.extract import stack_columns
    from coilbench.linescan.raster import write_video
    frames = _frames(n_frames)
    col = 160
    out: dict = {}
    with tempfile.TemporaryDirectory() as d:
        videos = {}
        for codec, ext in (("mp4v", ".mp4"), ("MJPG", ".avi"), ("FFV1", ".avi")):
            p = Path(d) / f"{codec}{ext}"
            write_video((cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in frames), p, fps=30, codec=codec)
            videos[f"{codec} (BGR)"] = p
        p = Path(d) / "FFV1-grey.avi"
        write_video(iter(frames), p, fps=30, codec="FFV1")
        videos["FFV1 (GRAY8)"] = p
        for name, p in videos.items():
            t_dec, n = _best(lambda: _decode_only(p), repeat)
            t_raw, st = _best(lambda: stack_columns(p, col), repeat)
            t_bgr, st2 = _best(lambda: stack_columns(p, col, raw=False), repeat)
            t_mot, (st4, motion) = _best(lambda: stack_columns(p, col, motion=True), repeat)
            assert np.array_equal(st, st4)
            t_old, st3 = _best(lambda: _before(p, col), repeat)
            assert st.shape[1] == st2.shape[1] == st3.shape[1] == n, (st.shape, st2.shape, st3.shape, n)
            out[name] = {"frames": n, "decode_only_fps": n / t_dec, "stack_raw_fps": n / t_raw,
                         "stack_bgr_fps": n / t_bgr, "stack_motion_fps": n / t_mot,
                         "motion_dx_px_per_frame": motion.dx, "before_fps": n / t_old, "decode_share": t_dec / t_raw,
                         "raw_vs_bgr_max_diff_grey": float(np.abs(st - st2).max()),
                         "size_kB": p.stat().st_size / 1024}
        t_s, st = _best(lambda: stack_columns(iter(frames), col), repeat)
        bgr_frames = [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in frames]
        t_c, _ = _best(lambda: stack_columns(iter(bgr_frames), col), repeat)
        out["frame stream (grey)"] = {"frames": len(frames), "stack_raw_fps": len(frames) / t_s}
        out["frame stream (BGR)"] = {"frames": len(frames), "stack_raw_fps": len(frames) / t_c}
    return out


def bench_classify(n: int = 70) -> dict:
    """CPU ms per trace (mean over the set, best of 3 passes) and the slowest single trace (best of 3)."""
    from coilbench.patterns.classify import classify_trace
    from coilbench.patterns.synthetic import make_dataset
    ds = make_dataset(n // 7, seed=3)
    per = np.full(len(ds), np.inf)
    for _ in range(3):
        for i, (_, tr, _) in enumerate(ds):
            t0 = time.process_time()
            classify_trace(tr, 0.033)
            per[i] = min(per[i], time.process_time() - t0)
    s = [float(np.hypot(*np.diff(t, axis=0).T).sum() / 0.033) for _, t, _ in ds]
    return {"mean_ms": float(per.mean() * 1e3), "max_ms": float(per.max() * 1e3),
            "mean_points": float(np.mean([len(t) for _, t, _ in ds])),
            "mean_length_Lgb": float(np.mean(s)), "max_length_Lgb": float(np.max(s))}


def bench_mujoco(n_frames: int = 100) -> dict:
    """Render fps of the pattern model (a sine of 4 wavelengths as 5 mm capsules on a plane)."""
    from coilbench.linescan.render_mujoco import mujoco_frames, pattern_mjcf
    from coilbench.patterns.synthetic import sine_trace
    tr = sine_trace(amplitude=1.0, wavelength=10.0, periods=4)
    xml = pattern_mjcf(tr, rod_radius=1.6e-3)
    out = {"capsules": xml.count('type="capsule"'), "MUJOCO_GL": os.environ.get("MUJOCO_GL")}
    for w in (320, 16):
        best = 0.0
        for _ in range(2):
            t0, c0 = time.perf_counter(), time.process_time()
            k = sum(1 for _ in mujoco_frames(xml, x_start=0.0, x_end=n_frames * 1e-3, belt_speed=1e-3, fps=1.0,
                                             width=w, height=240))
            best = max(best, k / (time.perf_counter() - t0))
            out[f"fps_per_cpu_s_{w}x240"] = max(out.get(f"fps_per_cpu_s_{w}x240", 0.0), k / (time.process_time() - c0))
        out[f"fps_{w}x240"] = best
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-mujoco", action="store_true")
    args = ap.parse_args()
    print(f"column stacking, 320x240, {args.frames} frames, frames per CPU second (best of {args.repeat}):")
    print(f"  {'source':22s} {'decode only':>11s} {'stack raw':>10s} {'stack BGR':>10s} {'before':>8s} "
          f"{'decode share':>12s} {'raw-BGR diff':>12s} {'kB':>7s} {'stack+motion':>12s} {'dx px/frame':>11s}")
    for name, r in bench_stacking(args.frames, args.repeat).items():
        if "decode_only_fps" in r:
            print(f"  {name:22s} {r['decode_only_fps']:11.0f} {r['stack_raw_fps']:10.0f} {r['stack_bgr_fps']:10.0f} "
                  f"{r['before_fps']:8.0f} {r['decode_share']:12.0%} {r['raw_vs_bgr_max_diff_grey']:12.2f} {r['size_kB']:7.0f} "
                  f"{r['stack_motion_fps']:12.0f} {r['motion_dx_px_per_frame']:11.3f}")
        else:
            print(f"  {name:22s} {'-':>11s} {r['stack_raw_fps']:10.0f}")
    print("classification per trace:", {k: round(v, 1) for k, v in bench_classify().items()})
    if not args.skip_mujoco:
        try:
            print("MuJoCo render (shadows/reflection/skybox off, no MSAA, coarse capsules):", bench_mujoco())
        except Exception as exc:  # report, do not hide
            print("MuJoCo render failed:", type(exc).__name__, exc)


if __name__ == "__main__":
    main()
