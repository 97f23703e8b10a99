"""``coilbench classify PATH [--lgb M]``: the pattern of a trace.csv (header ``x_m,y_m``, two columns [m]), a
folder (a run's: its trace.csv, and L_gb from its summary.json; a ``coilbench trace`` output's: its trace.csv,
and L_gb from its metrics.json when the trace was made with --lgb), or an image of a pattern (PNG/JPG: a
top view with square pixels, such as the spacetime.png of ``coilbench trace``, with --px-per-m). Prints the
label, confidence and the deciding features; --json prints them as JSON."""
from __future__ import annotations

from pathlib import Path

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
CSV_HEADER = ("x_m", "y_m")


def _positive_or_none(name: str, value, unit: str):
    from coilbench.schema.base import check_positive
    return None if value is None else check_positive(name, value, unit)


def folder_lgb(folder: Path):
    """L_gb [m] recorded in a folder: a run's summary.json (derived.Lgb_m) or a ``coilbench trace``
    output's metrics.json (lgb_m, None when the trace was made without --lgb). Returns (lgb or None,
    the file it came from or None)."""
    import json
    for name, get in (("summary.json", lambda d: d.get("derived", {}).get("Lgb_m")),
                      ("metrics.json", lambda d: d.get("lgb_m"))):
        f = folder / name
        if f.is_file():
            try:
                return get(json.loads(f.read_text())), f
            except (ValueError, AttributeError):
                return None, f
    return None, None


def read_trace_csv(path: Path):
    """The (n, 2) trace [m] of a CSV with the header line ``x_m,y_m`` and two numeric columns; ConfigError
    naming the file and what is wrong with it otherwise."""
    import numpy as np

    from coilbench.schema import ConfigError
    what = f"path: must be a CSV with the header line x_m,y_m and two columns [m], got {str(path)!r}"
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError) as exc:
        raise ConfigError(f"{what} (cannot read it as text: {type(exc).__name__})") from None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise ConfigError(f"{what} (an empty file)")
    header = tuple(c.strip() for c in lines[0].split(","))
    if header != CSV_HEADER:
        raise ConfigError(f"{what} (header line {lines[0][:60]!r})")
    rows = lines[1:]
    if not rows:
        raise ConfigError(f"{what} (no data rows)")
    data = []
    for i, ln in enumerate(rows, start=2):
        cells = ln.split(",")
        if len(cells) != 2:
            raise ConfigError(f"{what} (line {i} has {len(cells)} columns)")
        try:
            data.append((float(cells[0]), float(cells[1])))
        except ValueError:
            raise ConfigError(f"{what} (line {i} is not two numbers: {ln[:60]!r})") from None
    return np.asarray(data, dtype=float)


def _load(path: Path, args):
    from coilbench.schema import ConfigError
    lgb = _positive_or_none("lgb", args.lgb, "m")
    ppm = _positive_or_none("px_per_m", args.px_per_m, "px/m")
    import numpy as np  # after the argument checks: a bad option is refused without loading numpy
    source = None
    if path.is_dir():
        if lgb is None:
            lgb, source = folder_lgb(path)
        path = path / "trace.csv"
    if not path.is_file():
        raise ConfigError(f"path: must be a trace.csv, a run folder or an image, got {str(path)!r} (no such file)")

    def need_lgb():
        if lgb is not None:
            return
        if source is not None:
            raise ConfigError(f"lgb: must be given with --lgb [m] ({str(source)!r} holds no L_gb: "
                              f"the trace was made without --lgb), got None")
        raise ConfigError(f"lgb: must be given with --lgb [m] (no summary.json or metrics.json beside "
                          f"{str(path)!r}), got None")

    if path.suffix.lower() in IMAGE_SUFFIXES:
        import cv2

        from coilbench.linescan.extract import MAX_ISO_PIXELS, MIN_ISO_COLUMNS, Calibration, extract_trace
        if ppm is None:
            raise ConfigError("px_per_m: an image needs its scale --px-per-m, a finite number in (0, inf) "
                              "[px/m], got None")
        need_lgb()
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None or img.size == 0:
            raise ConfigError(f"path: must be an image OpenCV can read, got {str(path)!r}")
        if img.shape[1] < MIN_ISO_COLUMNS or img.size > MAX_ISO_PIXELS:
            raise ConfigError(f"path: must be an image at least {MIN_ISO_COLUMNS} px wide and of at most "
                              f"{MAX_ISO_PIXELS:.2g} pixels (about 2 GB of working memory), got {str(path)!r} "
                              f"({img.shape[1]} x {img.shape[0]} px)")
        # a top view with square pixels: one image column is 1/px_per_m of belt
        tr = extract_trace(img.astype(np.float32), Calibration(px_per_m=ppm, belt_px_per_frame=1.0),
                           rod_width_px=args.rod_width_px).trace
        return tr, lgb
    if ppm is not None:
        raise ConfigError(f"px_per_m: only for an image ({', '.join(IMAGE_SUFFIXES)}), got {ppm!r} "
                          f"for {str(path)!r}")
    tr = read_trace_csv(path)
    need_lgb()
    return tr, lgb


def _handler(args) -> int:
    import json

    from coilbench.schema import ConfigError
    sf = args.steady_from
    if not (isinstance(sf, float) and 0.0 <= sf < 1.0):
        raise ConfigError(f"steady_from: must be a finite number in [0, 1) [-], got {sf!r}")
    tr, lgb = _load(Path(args.path), args)
    from coilbench.patterns.classify import classify_trace
    from coilbench.result import _jsonable
    c = classify_trace(tr, lgb, steady_from=sf)
    if args.json:
        print(json.dumps(_jsonable(c.as_dict()), indent=2))
        return 0
    lines = [f"{c.label}  (confidence {c.confidence:.2f})", f"  rule: {c.features['rule']}"]
    for k, v in c.features.items():
        if k != "rule" and v is not None:
            lines.append(f"  {k} = {v:.4g}" if isinstance(v, float) else f"  {k} = {v}")
    print("\n".join(lines))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("classify", help="classify a deposited pattern (trace.csv, run folder or image)")
    p.add_argument("path", help="trace.csv (header x_m,y_m, two columns [m]), a run or trace output folder, "
                                "or a PNG/JPG top view with square pixels (as trace's spacetime.png)")
    p.add_argument("--lgb", type=float, default=None,
                   help="L_gb [m] (default: from the folder's summary.json or metrics.json)")
    p.add_argument("--px-per-m", type=float, default=None, help="image scale [px/m] (images only; required for one)")
    p.add_argument("--rod-width-px", type=float, default=3.0, help="rod width in the image [px] (default: %(default)s)")
    p.add_argument("--steady-from", type=float, default=0.3,
                   help="fraction of the trace skipped as transient [-] (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_handler)
