"""``coilbench trace VIDEO --column C --px-per-m P (--belt-speed VB --fps F | --belt-px-per-frame B) --out DIR``

Writes DIR/spacetime.png (the stacked columns), DIR/trace.csv (x_m,y_m in the belt frame) and
DIR/metrics.json (trace metrics over L_gb if --lgb is given, else over 1 m, plus the classification).
"""
from __future__ import annotations

from pathlib import Path


def _handler(args) -> int:
    import json

    import cv2
    import numpy as np

    from coilbench.linescan.extract import Calibration, extract_trace, stack_columns
    from coilbench.patterns.classify import classify_metrics
    from coilbench.patterns.metrics import trace_metrics
    from coilbench.result import _jsonable
    from coilbench.schema import ConfigError

    if args.fps is None and args.belt_px_per_frame is None:
        raise ConfigError("fps: needs --fps F [1/s] with --belt-speed, or --belt-px-per-frame, got neither")
    cal = Calibration(px_per_m=args.px_per_m, belt_speed=args.belt_speed, fps=args.fps,
                      belt_px_per_frame=args.belt_px_per_frame) if args.belt_px_per_frame is None else \
        Calibration(px_per_m=args.px_per_m, belt_px_per_frame=args.belt_px_per_frame)
    lgb = 1.0 if args.lgb is None else args.lgb
    if not lgb > 0:
        raise ConfigError(f"lgb: must be a finite number in (0, inf) [m], got {args.lgb!r}")
    st = stack_columns(Path(args.video), args.column)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lo, hi = float(st.min()), float(st.max())
    cv2.imwrite(str(out / "spacetime.png"), np.clip((st - lo) / max(hi - lo, 1e-9) * 255, 0, 255).astype(np.uint8))
    ex = extract_trace(st, cal, rod_width_px=args.rod_width_px)
    np.savetxt(out / "trace.csv", ex.trace, delimiter=",", header="x_m,y_m", comments="", fmt="%.9e")
    m = trace_metrics(ex.trace, lgb, steady_from=args.steady_from, with_details=True)
    c = classify_metrics(m)
    m = {k: v for k, v in m.items() if not k.startswith("_")}
    summary = {"video": str(args.video), "column": args.column, "lgb_m": lgb, "extraction": ex.message,
               "metrics": m, "classification": c.as_dict()}
    (out / "metrics.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    print(ex.message)
    print(f"pattern: {c.label} (confidence {c.confidence:.2f}, rule {c.features['rule']})")
    for k in ("amplitude_bar", "wavelength_bar", "loop_count", "inversions"):
        print(f"  {k} = {m[k]}")
    print(f"outputs: {out / 'spacetime.png'}, {out / 'trace.csv'}, {out / 'metrics.json'}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("trace", help="line-scan a video: space-time PNG, trace.csv and metrics")
    p.add_argument("video", help="any video file OpenCV can read")
    p.add_argument("--column", type=int, required=True, help="pixel column kept from each frame [px]")
    p.add_argument("--px-per-m", type=float, required=True, help="image scale [px/m]")
    p.add_argument("--belt-speed", type=float, default=None, help="belt speed [m/s] (with --fps)")
    p.add_argument("--fps", type=float, default=None, help="frame rate [1/s]")
    p.add_argument("--belt-px-per-frame", type=float, default=None, help="belt speed [px/frame], instead")
    p.add_argument("--lgb", type=float, default=None, help="L_gb [m] for dimensionless metrics (default 1 m)")
    p.add_argument("--rod-width-px", type=float, default=3.0, help="rod width in the image [px]")
    p.add_argument("--steady-from", type=float, default=0.0, help="fraction of the trace skipped as transient")
    p.add_argument("--out", "-o", required=True, help="output folder")
    p.set_defaults(func=_handler)
