"""``coilbench trace VIDEO --column C --px-per-m P (--belt-speed VB --fps F | --belt-px-per-frame B) --out DIR``

The belt must move across the scan column (along the image rows). Its direction is measured from the
video (phase correlation of successive frame differences) or given with --belt-direction, and checked:
a belt that moves along the column, or against the direction given, is an error.

Writes, together and only once everything has been computed (each file atomically):

* DIR/spacetime.png: the isotropic space-time image, grey levels stretched to 0..255: the pattern with
  square pixels at --px-per-m, in scan order (one column = 1/px_per_m of belt, the belt that passed the
  column first on the left; for a belt moving towards increasing column this is the view from above
  mirrored left-right). It is written as for such a belt (turned upside down when the belt moved the
  other way), which is how ``coilbench classify DIR/spacetime.png --px-per-m P`` reads an image: it
  gets the trace of trace.csv, loop senses included;
* DIR/trace.csv: x_m,y_m in the belt frame [m], in deposition order;
* DIR/metrics.json: the trace metrics and the classification. With --lgb the metrics are over L_gb
  (lengths in L_gb) with the classifier's windows, and the trace is classified. Without it no length
  scale of the physics is known: the metrics are in metres, with every window set by the image (the
  resampling step 1 px, the smoothing max(2 rod widths, 5 px), the curvature window 5 and the shortest
  loop 2.5 smoothing lengths: ``metric_windows_m``, the arguments of trace_metrics), and the trace is
  not classified (``coilbench classify DIR --lgb L``).
"""
from __future__ import annotations

import math
from pathlib import Path

DIRECTIONS = {"right": 1, "left": -1}


def _calibration(args):
    from coilbench.linescan.extract import Calibration
    from coilbench.schema import ConfigError
    speed_given = args.belt_speed is not None or args.fps is not None
    if args.belt_px_per_frame is None:
        if args.belt_speed is None or args.fps is None:
            raise ConfigError("belt_speed: needs --belt-speed VB [m/s] and --fps F [1/s], or --belt-px-per-frame B "
                              f"[px/frame], got belt_speed {args.belt_speed!r}, fps {args.fps!r}")
        return dict(px_per_m=args.px_per_m, belt_speed=args.belt_speed, fps=args.fps)
    cal = Calibration(px_per_m=args.px_per_m, belt_px_per_frame=args.belt_px_per_frame)
    if speed_given:
        if args.belt_speed is None or args.fps is None:
            raise ConfigError("belt_speed: needs both --belt-speed [m/s] and --fps [1/s] (or neither, with "
                              f"--belt-px-per-frame), got belt_speed {args.belt_speed!r}, fps {args.fps!r}")
        other = Calibration(px_per_m=args.px_per_m, belt_speed=args.belt_speed, fps=args.fps)
        if not math.isclose(other.px_per_frame, cal.px_per_frame, rel_tol=1e-3):
            raise ConfigError(f"belt_px_per_frame: must agree within 0.1 % with --belt-speed * --px-per-m / --fps "
                              f"= {other.px_per_frame:.6g} [px/frame] when both are given, got "
                              f"{args.belt_px_per_frame!r}")
    return dict(px_per_m=args.px_per_m, belt_px_per_frame=args.belt_px_per_frame)


def _windows(ppm: float, rod_width_px: float) -> dict:
    """trace_metrics windows without L_gb: lengths in metres set by the image."""
    smooth = max(2.0 * rod_width_px, 5.0) / ppm
    return {"ds_bar": 1.0 / ppm, "smooth_bar": smooth, "kappa_smooth_bar": 5.0 * smooth,
            "min_loop_bar": 2.5 * smooth, "straight_kappa_bar": 0.04 / smooth}


def _handler(args) -> int:
    import json
    import sys

    import cv2
    import numpy as np

    from coilbench.linescan.extract import (Calibration, check_column, check_rod_width, extract_trace,
                                            isotropic_width, stack_columns, video_size)
    from coilbench.paths import check_out_dir, write_text
    from coilbench.patterns.classify import classify_metrics
    from coilbench.patterns.metrics import trace_metrics
    from coilbench.result import _jsonable
    from coilbench.schema import ConfigError
    from coilbench.schema.base import check_positive

    # every option, the output folder and the video's size are checked before any work
    cal_kw = _calibration(args)
    cal = Calibration(**cal_kw)
    if args.lgb is not None:
        check_positive("lgb", args.lgb, "m")
    if not (0.0 <= args.steady_from < 1.0):
        raise ConfigError(f"steady_from: must be a finite number in [0, 1) [-], got {args.steady_from!r}")
    out = check_out_dir(args.out, "--out")
    n_hint, h, w = video_size(args.video)
    check_column(args.column, w)
    rod_width = check_rod_width(args.rod_width_px, h)
    isotropic_width(n_hint, h, cal)

    st, motion = stack_columns(Path(args.video), args.column, motion=True)
    warnings = []
    where = (f"measured {motion.dx:+.3g} px/frame across the column and {motion.dy:+.3g} along it, "
             f"from {motion.pairs} frame triples")
    if motion.along_column:
        raise ConfigError(f"video: the belt must move across the scan column (along the image rows), got a belt "
                          f"moving along it ({where}); rotate the video by 90 degrees")
    if args.belt_direction == "auto":
        if motion.seen:
            direction = 1 if motion.dx > 0 else -1
        else:
            direction = 1
            warnings.append(f"the belt's motion could not be measured in the video ({where}); assuming it moves "
                            f"towards increasing column (--belt-direction right)")
    else:
        direction = DIRECTIONS[args.belt_direction]
        if motion.seen and (motion.dx > 0) != (direction > 0):
            raise ConfigError(f"belt_direction: must be the way the belt moves in the video, "
                              f"{'right' if motion.dx > 0 else 'left'} ({where}), got {args.belt_direction!r}")
    if motion.seen and not math.isclose(abs(motion.dx), cal.px_per_frame, rel_tol=0.2):
        warnings.append(f"the belt moves {abs(motion.dx):.3g} px/frame in the video, the calibration says "
                        f"{cal.px_per_frame:.3g} px/frame (check --px-per-m and the belt speed)")
    cal = Calibration(**cal_kw, belt_direction=direction)
    isotropic_width(st.shape[1], h, cal)
    ex = extract_trace(st, cal, rod_width_px=rod_width)
    if args.lgb is not None:
        lgb, windows, unit = args.lgb, {}, "L_gb"
    else:
        lgb, windows, unit = 1.0, _windows(cal.px_per_m, rod_width), "m"
    m = trace_metrics(ex.trace, lgb, steady_from=args.steady_from, with_details=True, **windows)
    c = classify_metrics(m) if args.lgb is not None else None
    m = {k: v for k, v in m.items() if not k.startswith("_")}

    iso = ex.isotropic if direction > 0 else ex.isotropic[::-1]   # as for a belt moving to the right
    lo, hi = float(iso.min()), float(iso.max())
    ok, png = cv2.imencode(".png", np.clip((iso - lo) / max(hi - lo, 1e-9) * 255, 0, 255).astype(np.uint8))
    if not ok:
        raise ConfigError(f"--out: cannot encode the {iso.shape[1]} x {iso.shape[0]} px space-time image as PNG")
    import io
    buf = io.StringIO()
    np.savetxt(buf, ex.trace, delimiter=",", header="x_m,y_m", comments="", fmt="%.9e")
    summary = {"video": str(args.video), "column": args.column, "lgb_m": args.lgb, "length_unit": unit,
               "metric_windows_m": windows or None,
               "belt_direction": direction, "belt_motion_px_per_frame": [motion.dx, motion.dy],
               "spacetime_png": f"isotropic top view, {cal.px_per_m:g} px/m, one column = 1/px_per_m of belt",
               "extraction": ex.message, "metrics": m,
               "classification": c.as_dict() if c is not None else None}
    from coilbench.paths import atomic_write
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "spacetime.png", "wb") as fh:
        fh.write(png.tobytes())
    write_text(out / "trace.csv", buf.getvalue())
    write_text(out / "metrics.json", json.dumps(_jsonable(summary), indent=2) + "\n")

    for wmsg in warnings:
        print(f"coilbench: warning: {wmsg}", file=sys.stderr)
    lines = [ex.message]
    if c is not None:
        lines.append(f"pattern: {c.label} (confidence {c.confidence:.2f}, rule {c.features['rule']})")
    else:
        lines.append(f"pattern: not classified (its rules are in units of L_gb: give --lgb, or run "
                     f"coilbench classify {out} --lgb L_GB); metrics in metres")
    for k in ("amplitude_bar", "wavelength_bar", "loop_count", "inversions"):
        lines.append(f"  {k} = {m[k]}" + (f" [{unit}]" if k.endswith("_bar") and m[k] is not None else ""))
    lines.append(f"outputs: {out / 'spacetime.png'}, {out / 'trace.csv'}, {out / 'metrics.json'}")
    print("\n".join(lines))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("trace", help="line-scan a video: space-time PNG, trace.csv and metrics")
    p.add_argument("video", help="any video file OpenCV can read; the belt moves across the scan column")
    p.add_argument("--column", type=int, required=True, help="pixel column kept from each frame [px]")
    p.add_argument("--px-per-m", type=float, required=True, help="image scale [px/m]")
    p.add_argument("--belt-speed", type=float, default=None, help="belt speed [m/s] (with --fps)")
    p.add_argument("--fps", type=float, default=None, help="frame rate [1/s] (with --belt-speed)")
    p.add_argument("--belt-px-per-frame", type=float, default=None,
                   help="belt speed [px/frame], instead of --belt-speed and --fps (if all three are given they "
                        "must agree)")
    p.add_argument("--belt-direction", choices=["auto", "right", "left"], default="auto",
                   help="the way the belt moves in the image: towards increasing column (right) or column 0 "
                        "(left); auto measures it from the video (default: %(default)s)")
    p.add_argument("--lgb", type=float, default=None,
                   help="L_gb [m]: metrics over L_gb and the pattern's classification (default: none; "
                        "metrics in metres, not classified)")
    p.add_argument("--rod-width-px", type=float, default=3.0, help="rod width in the image [px] (default: %(default)s)")
    p.add_argument("--steady-from", type=float, default=0.0,
                   help="fraction of the trace skipped as transient [-] (default: %(default)s)")
    p.add_argument("--out", "-o", required=True, help="output folder")
    p.set_defaults(func=_handler)
