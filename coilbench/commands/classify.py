"""``coilbench classify PATH [--lgb M]``: the pattern of a trace.csv (x_m,y_m), a run folder (its
trace.csv and summary.json give the trace and L_gb), or an image of a pattern (PNG/JPG: a space-time
image or top view, with --px-per-m). Prints the label, confidence and the deciding features; --json
prints them as JSON."""
from __future__ import annotations

from pathlib import Path


def _load(path: Path, args):
    import json

    import numpy as np

    from coilbench.schema import ConfigError
    lgb = args.lgb
    if path.is_dir():
        if lgb is None and (path / "summary.json").is_file():
            lgb = json.loads((path / "summary.json").read_text()).get("derived", {}).get("Lgb_m")
        path = path / "trace.csv"
    if not path.is_file():
        raise ConfigError(f"path: must be a trace.csv, a run folder or an image, got {str(path)!r} (no such file)")
    if path.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        import cv2

        from coilbench.linescan.extract import Calibration, extract_trace
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None or img.size == 0:
            raise ConfigError(f"path: must be an image OpenCV can read, got {str(path)!r}")
        ppm = args.px_per_m or 1.0
        tr = extract_trace(img.astype(np.float32), Calibration(px_per_m=ppm, belt_px_per_frame=1.0),
                           rod_width_px=args.rod_width_px).trace
        if lgb is None and args.px_per_m is None:
            raise ConfigError("px_per_m: an image needs --px-per-m [px/m] and --lgb [m], got neither")
        return tr, lgb
    try:
        tr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ConfigError(f"path: must be a CSV with a header line and columns x_m,y_m [m], got {str(path)!r} ({exc})") from None
    if lgb is None:
        raise ConfigError(f"lgb: must be given with --lgb [m] (no summary.json beside {str(path)!r}), got None")
    return tr[:, :2] if tr.ndim == 2 and tr.shape[1] >= 2 else tr, lgb


def _handler(args) -> int:
    import json

    from coilbench.patterns.classify import classify_trace
    from coilbench.result import _jsonable
    tr, lgb = _load(Path(args.path), args)
    c = classify_trace(tr, lgb, steady_from=args.steady_from)
    if args.json:
        print(json.dumps(_jsonable(c.as_dict()), indent=2))
        return 0
    print(f"{c.label}  (confidence {c.confidence:.2f})")
    print(f"  rule: {c.features['rule']}")
    for k, v in c.features.items():
        if k != "rule" and v is not None:
            print(f"  {k} = {v:.4g}" if isinstance(v, float) else f"  {k} = {v}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("classify", help="classify a deposited pattern (trace.csv, run folder or image)")
    p.add_argument("path", help="trace.csv (x_m,y_m), a run output folder, or a PNG/JPG image of the pattern")
    p.add_argument("--lgb", type=float, default=None, help="L_gb [m] (default: from the run's summary.json)")
    p.add_argument("--px-per-m", type=float, default=None, help="image scale [px/m] (images only)")
    p.add_argument("--rod-width-px", type=float, default=3.0, help="rod width in the image [px]")
    p.add_argument("--steady-from", type=float, default=0.3, help="fraction of the trace skipped as transient")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_handler)
