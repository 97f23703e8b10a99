"""Line-scan extraction: one pixel column per frame, stacked into a space-time image, and the trace.

``stack_columns(source, column)`` reads a video file (anything OpenCV reads) or an iterable of frames and
returns the space-time image, shape (height, n_frames) float32 [grey level]: image column k is frame k.
A video is read with OpenCV's FFmpeg backend in the codec's own pixel format when that checks out on the
first frame (the luma plane of mp4v/MJPG, GRAY8 or BGR0 of FFV1: no full-frame colour conversion), into
one reused buffer, keeping one column per frame; decoding is then most of the cost
(tools/linescan_bench.py).

``extract_trace(spacetime, calibration)`` recovers the deposited centreline y(x) [m] in the belt frame:

* Belt-frame coordinates: x = -k * (belt speed / fps): the material seen at frame k is the belt length
  vb t_k behind the material seen at frame 0 (x = 0), as in a solver's trace.csv, x_belt = x - vb t
  (up to a translation). With the belt moving towards increasing image column (``belt_direction``
  = +1, default) y = (h/2 - row) / px_per_m (image up is +y, a right-handed frame seen from above);
  with ``belt_direction`` = -1 (the belt moves towards column 0) y = (row - h/2) / px_per_m, so that
  (x, y) stays right-handed and loops keep their sense.
* Background and lighting: the belt is estimated by a median filter of the space-time image much wider
  than the rod, divided out (uneven lighting) and subtracted; the rod's polarity (darker or brighter
  than the belt) is detected automatically. Noise and a fine belt texture are suppressed by a Gaussian
  blur of the order of the rod width (the lighting divisor is at least a quarter of the image's grey
  range, so that a dark belt's noise is not amplified), and the rod is segmented with a threshold at
  ``k_sigma`` robust standard deviations (MAD) of the background residual, and at least a quarter of
  the rod's contrast (which decides on a noise-free image, where the MAD is 0).
* If (almost) every column holds a single run of rod pixels, the trace is a graph y(x): each column
  gives one point, the intensity-weighted centroid of its run (meanders; sub-pixel accurate).
* Otherwise the curve folds back or crosses itself (loops), and it is followed as a ridge
  (:func:`track_ridge`): from the left-most rod pixel, in both directions, by steps of 1.5 px, each
  step re-centred on the strength-weighted centroid of the profile across the heading, with heading
  inertia so that the tracker goes straight through the crossings; strokes already followed are
  masked out, and a loop skipped at a shallow crossing is found as an unvisited stroke and spliced
  back in where it touches the curve. The result is ordered along the
  curve, starting at the end that passed the scan column first, which on a belt is the material
  deposited first: the trace comes out in deposition order.
* The scan column must see the pattern after it has settled on the belt (downstream of the contact
  point), as in the experiment.

Calibration: ``Calibration(px_per_m=..., belt_speed=..., fps=...)`` or ``Calibration(px_per_m=...,
belt_px_per_frame=...)``. The isotropic image must be at least ``MIN_ISO_COLUMNS`` wide and hold at most
``MAX_ISO_PIXELS`` (about 2 GB of working memory): :func:`isotropic_width` says so before any work.

Belt motion: ``stack_columns(path, column, motion=True)`` also returns a :class:`BeltMotion`, the belt's
displacement per frame measured by phase correlation of successive frame differences near the column
(what does not move cancels), from which ``coilbench trace`` takes or checks the belt's direction and
refuses a belt moving along the column.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coilbench.schema import ConfigError

__all__ = ["Calibration", "BeltMotion", "stack_columns", "segment", "extract_trace", "track_ridge", "TraceExtraction",
           "isotropic_width", "check_rod_width", "check_column", "video_size", "MAX_ISO_PIXELS", "MIN_ISO_COLUMNS"]

# Memory budget of the extraction: it holds about 30 bytes per pixel of the isotropic space-time image
# (measured peak resident memory 27-29 B/px), so at most 6.4e7 pixels keeps it under 2 GB.
MAX_ISO_PIXELS = 64_000_000
# The narrowest isotropic image the extractor works on [px] (its median background window is >= 7 px).
MIN_ISO_COLUMNS = 16


@dataclass(frozen=True, kw_only=True)
class Calibration:
    """px_per_m [px/m]; either belt_speed [m/s] and fps [1/s], or belt_px_per_frame [px/frame].

    belt_direction: +1 if the belt moves towards increasing image column, -1 if towards column 0.
    """
    px_per_m: float
    belt_speed: float | None = None
    fps: float | None = None
    belt_px_per_frame: float | None = None
    belt_direction: int = 1

    def __post_init__(self):
        _positive("px_per_m", self.px_per_m, "px/m")
        if self.belt_direction not in (1, -1):
            raise ConfigError(f"belt_direction: must be one of 1, -1 [-], got {self.belt_direction!r}")
        if self.belt_px_per_frame is not None:
            _positive("belt_px_per_frame", self.belt_px_per_frame, "px/frame")
        else:
            if self.belt_speed is None or self.fps is None:
                raise ConfigError("belt_speed: needs belt_speed [m/s] and fps [1/s], or belt_px_per_frame "
                                  "[px/frame], got neither")
            _positive("belt_speed", self.belt_speed, "m/s",
                      why="a line-scan needs a moving belt" if self.belt_speed == 0 else None)
            _positive("fps", self.fps, "1/s")

    @property
    def metres_per_frame(self) -> float:
        if self.belt_px_per_frame is not None:
            return self.belt_px_per_frame / self.px_per_m
        return self.belt_speed / self.fps

    @property
    def px_per_frame(self) -> float:
        """Belt pixels per frame [px/frame]."""
        return self.metres_per_frame * self.px_per_m


def _g(x: float) -> str:
    return f"{x:.6g}"


def isotropic_width(n_frames: int, height: int, calibration: Calibration) -> int:
    """Columns of the isotropic space-time image (one column = 1/px_per_m of belt) of ``n_frames`` frames
    ``height`` px high, or ConfigError before any work if it would be narrower than MIN_ISO_COLUMNS or
    hold more than MAX_ISO_PIXELS pixels. The message names the belt calibration, its unit, the range
    this video allows and the value received."""
    col_px = calibration.px_per_frame
    n = max(int(n_frames), 1)
    lo = MIN_ISO_COLUMNS / n
    hi = MAX_ISO_PIXELS / (max(int(height), 1) * n)
    n_iso = round(n * col_px) if math.isfinite(n * col_px) else math.inf
    if lo <= col_px <= hi and MIN_ISO_COLUMNS <= n_iso:
        return int(n_iso)
    why = (f"{n} frames {height} px high: the isotropic space-time image must be at least {MIN_ISO_COLUMNS} "
           f"columns wide and hold at most {MAX_ISO_PIXELS:.2g} pixels, about 2 GB of working memory")
    if calibration.belt_px_per_frame is not None:
        raise ConfigError(f"belt_px_per_frame: must be in [{_g(lo)}, {_g(hi)}] [px/frame] for this video ({why}), "
                          f"got {calibration.belt_px_per_frame!r}")
    c = calibration
    raise ConfigError(f"belt_speed * px_per_m / fps: must be in [{_g(lo)}, {_g(hi)}] [px/frame] for this video "
                      f"({why}), got {_g(col_px)} (belt_speed {c.belt_speed!r} m/s, px_per_m {c.px_per_m!r} px/m, "
                      f"fps {c.fps!r} 1/s)")


def check_rod_width(rod_width_px, height: int) -> float:
    """The rod width [px] as a float in [0.5, height/4], or ConfigError."""
    hi = max(int(height), 2) / 4
    try:
        w = float(rod_width_px)
    except (TypeError, ValueError):
        w = float("nan")
    if not (math.isfinite(w) and 0.5 <= w <= hi):
        raise ConfigError(f"rod_width_px: must be a finite number in [0.5, {_g(hi)}] [px] (at most a quarter of the "
                          f"{height} px image height), got {rod_width_px!r}")
    return w


def _positive(name, value, unit, why=None):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: must be a finite number in (0, inf) [{unit}], got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        extra = f" ({why})" if why else ""
        raise ConfigError(f"{name}: must be a finite number in (0, inf) [{unit}], got {value!r}{extra}")
    return v


_BGR = np.array([0.114, 0.587, 0.299], np.float32)   # the weights of cv2.COLOR_BGR2GRAY


def _open_capture(path: Path):
    import cv2
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"video: must be a readable video file, got {str(path)!r} (no such file)")
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read() if cap.isOpened() else (False, None)
    if not ok or frame is None:
        cap.release()
        raise ConfigError(f"video: must be a video file OpenCV can decode, got {str(path)!r} (no frame could be read)")
    return cap, frame


def video_size(path) -> tuple[int, int, int]:
    """(frame count as the container states it (a hint, >= 1), height [px], width [px]) of a video, from its
    header and first frame; ConfigError if it cannot be read."""
    import cv2
    cap, first = _open_capture(Path(path))
    n = max(int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), 1)
    cap.release()
    return n, int(first.shape[0]), int(first.shape[1])


def check_column(column, width: int) -> int:
    """The scan column as an int in [0, width - 1], or ConfigError."""
    if isinstance(column, bool) or not isinstance(column, (int, np.integer)):
        raise ConfigError(f"column: must be an integer pixel index [px], got {column!r}")
    if not (0 <= column < width):
        raise ConfigError(f"column: must be an integer in [0, {width - 1}] [px] (the frame is {width} px wide), got {column}")
    return int(column)


def _raw_capture(path: Path, ref_bgr: np.ndarray, backend: str):
    """A capture that returns frames in the codec's own pixel format (no colour conversion), and the
    affine map (a, b) that turns its grey estimate into the grey of the BGR frame: grey = a * raw + b.

    With FFmpeg and ``CAP_PROP_CONVERT_RGB = 0`` a planar YUV frame (mp4v, MJPG) comes back as its luma
    plane (h, w) and a packed one (FFV1 here: BGR0) as (h, w, 4). The map is fitted on the first frame
    against the normally decoded one (it absorbs the limited-range luma of mp4v, 16..235); the raw
    path is used only if it reproduces that frame's grey levels within 2.5 grey levels everywhere,
    else None (the caller decodes to BGR)."""
    import cv2
    if backend != "FFMPEG":
        return None
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)   # "BGR conversion turned OFF" warnings
    try:
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, [cv2.CAP_PROP_CONVERT_RGB, 0])
        ok, raw = cap.read() if cap.isOpened() else (False, None)
    finally:
        cv2.utils.logging.setLogLevel(level)
    h, w = ref_bgr.shape[:2]
    if not ok or raw is None or raw.dtype != np.uint8 or raw.shape[:2] != (h, w) or \
            not (raw.ndim == 2 or (raw.ndim == 3 and raw.shape[2] in (3, 4))):
        cap.release()
        return None
    g_raw = raw.astype(np.float32) if raw.ndim == 2 else raw[..., :3] @ _BGR
    g_ref = ref_bgr.astype(np.float32) if ref_bgr.ndim == 2 else ref_bgr @ _BGR
    A = np.column_stack([g_raw.ravel(), np.ones(g_raw.size, np.float32)])
    (a, b), *_ = np.linalg.lstsq(A, g_ref.ravel(), rcond=None)
    if not (a > 0.5) or float(np.abs(a * g_raw + b - g_ref).max()) > 2.5:
        cap.release()
        return None
    return cap, raw, float(a), float(b)


@dataclass(frozen=True, kw_only=True)
class BeltMotion:
    """The apparent motion of the moving content of the frames (the belt), measured by phase correlation.

    dx: along the image rows' direction, i.e. across the scan column (+ = towards increasing column)
    [px/frame]; dy: along the scan column (+ = towards increasing row) [px/frame]; pairs: the frame
    triples that gave a clear correlation peak (the medians are over them); sampled: the triples tried.
    """
    dx: float
    dy: float
    pairs: int
    sampled: int

    @property
    def seen(self) -> bool:
        """At least 3 clear measurements and a motion of at least 0.1 px/frame."""
        return self.pairs >= 3 and math.hypot(self.dx, self.dy) >= 0.1

    @property
    def along_column(self) -> bool:
        """The belt moves mostly along the scan column (a line-scan of it sees no pattern)."""
        return self.seen and abs(self.dy) > abs(self.dx)


class _MotionProbe:
    """Phase correlation of successive frame differences in a window (at most 256 x 256 px) around the
    scan column, on every ``stride``-th frame triple: the difference of two frames removes what does not
    move (lighting, the nozzle, the hanging rod), and the shift between two successive differences is
    the belt's displacement per frame."""

    def __init__(self, shape, column: int, stride: int, max_samples: int = 48):
        import cv2
        h, w = shape[:2]
        cw, ch = min(w, 256), min(h, 256)
        self.c0 = min(max(column - cw // 2, 0), w - cw)
        self.r0 = (h - ch) // 2
        self.cw, self.ch = cw, ch
        self.stride = max(int(stride), 3)
        self.max_samples = max_samples
        self.win = cv2.createHanningWindow((cw, ch), cv2.CV_32F) if cw >= 8 and ch >= 8 else None
        self.prev: list[np.ndarray] = []
        self.shifts: list[tuple[float, float]] = []
        self.sampled = 0

    def add(self, k: int, frame: np.ndarray) -> None:
        if self.win is None or self.sampled >= self.max_samples or k % self.stride > 2:
            return
        c = frame[self.r0:self.r0 + self.ch, self.c0:self.c0 + self.cw]
        g = c.astype(np.float32) if c.ndim == 2 else c[..., :3].astype(np.float32) @ _BGR
        if k % self.stride == 0:
            self.prev = [g]
            return
        if len(self.prev) != k % self.stride:
            return
        self.prev.append(g)
        if len(self.prev) < 3:
            return
        import cv2
        self.sampled += 1
        d1, d2 = self.prev[1] - self.prev[0], self.prev[2] - self.prev[1]
        self.prev = []
        if float(np.abs(d1).max()) < 1e-3 or float(np.abs(d2).max()) < 1e-3:
            return
        (dx, dy), resp = cv2.phaseCorrelate(d1, d2, self.win)
        if resp >= 0.05 and math.isfinite(dx) and math.isfinite(dy):
            self.shifts.append((float(dx), float(dy)))

    def result(self) -> BeltMotion:
        if not self.shifts:
            return BeltMotion(dx=0.0, dy=0.0, pairs=0, sampled=self.sampled)
        a = np.asarray(self.shifts)
        return BeltMotion(dx=float(np.median(a[:, 0])), dy=float(np.median(a[:, 1])), pairs=len(a),
                          sampled=self.sampled)


def stack_columns(source, column: int, *, max_frames: int | None = None, raw: bool = True,
                  motion: bool = False):
    """Space-time image (height, n_frames) float32 [grey level] from a video path or an iterable of frames.

    column: image column index [px], 0 <= column < frame width. Colour frames are converted to grey
    (the weights of cv2.COLOR_BGR2GRAY), on the kept column only.
    raw: for a video, read the frames in the codec's own pixel format (the luma plane of YUV video:
    no colour conversion of the whole frame) when OpenCV's FFmpeg backend allows it and the first frame
    checks out (see :func:`_raw_capture`); False always decodes to BGR. Decoded frames are read into
    one reused buffer, and only the column is copied.
    motion: also measure the belt's motion in the frames (:class:`BeltMotion`, on up to 48 frame
    triples spread over the video) and return ``(spacetime, motion)``.
    Raises ConfigError for an unreadable video, an empty source, or a column outside the frame.
    """
    if isinstance(column, bool) or not isinstance(column, (int, np.integer)):
        raise ConfigError(f"column: must be an integer pixel index [px], got {column!r}")
    column = int(column)

    def check(w):
        check_column(column, w)

    if max_frames is not None and max_frames < 1:
        raise ConfigError(f"max_frames: must be an integer in [1, inf) [frames], got {max_frames!r}")
    limit = max_frames if max_frames is not None else 1 << 62
    probe = None

    def done(st):
        return (st, probe.result() if probe is not None else BeltMotion(dx=0.0, dy=0.0, pairs=0, sampled=0)) \
            if motion else st

    if isinstance(source, (str, Path)):
        cap, first = _open_capture(Path(source))
        check(first.shape[1])
        h = first.shape[0]
        import cv2
        n_guess = max(int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), 0)   # a hint only
        rawcap = _raw_capture(Path(source), first, cap.getBackendName()) if raw else None
        if rawcap is not None:
            cap.release()
            cap, buf, a, b = rawcap
        else:
            buf, a, b = first, 1.0, 0.0
        if motion:
            probe = _MotionProbe(buf.shape, column, max(n_guess, 1) // 48)
            probe.add(0, buf)
        nch = 1 if buf.ndim == 2 else buf.shape[2]
        out = np.empty((max(n_guess, 16), h) if nch == 1 else (max(n_guess, 16), h, nch), np.uint8)
        out[0] = buf[:, column]
        n = 1
        level = cv2.utils.logging.getLogLevel()
        if rawcap is not None:   # OpenCV warns once that the raw frame format is "treated as 8UC1"
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            while n < limit:
                ok, buf = cap.read(buf)
                if not ok:
                    break
                if n == len(out):
                    out = np.concatenate([out, np.empty_like(out)])
                out[n] = buf[:, column]
                if probe is not None:
                    probe.add(n, buf)
                n += 1
        finally:
            cap.release()
            cv2.utils.logging.setLogLevel(level)
        cols = out[:n]
        g = cols.astype(np.float32) if nch == 1 else cols[..., :3] @ _BGR
        if a != 1.0 or b != 0.0:
            g = g * np.float32(a) + np.float32(b)
        return done(np.ascontiguousarray(g.T))

    cols: list[np.ndarray] = []
    for frame in source:
        frame = np.asarray(frame)
        if frame.ndim not in (2, 3) or frame.size == 0:
            raise ConfigError(f"frames: must be (h, w) or (h, w, 3) images, got shape {frame.shape}")
        check(frame.shape[1])
        if motion:
            if probe is None:
                probe = _MotionProbe(frame.shape, column, 3)
            probe.add(len(cols), frame)
        c = frame[:, column]
        cols.append(c.copy() if c.ndim == 1 else c[:, :3] @ _BGR)
        if len(cols) >= limit:
            break
    if not cols:
        raise ConfigError("frames: must contain at least one frame, got none")
    return done(np.stack(cols, axis=1).astype(np.float32, copy=False))


def segment(spacetime: np.ndarray, *, rod_width_px: float = 3.0, k_sigma: float = 5.0,
            polarity: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Rod mask and rod-strength image of a space-time image.

    Returns (mask (h, n) bool, strength (h, n) float32 >= 0). polarity: 'auto', 'dark' or 'bright'.
    """
    import cv2
    img = np.asarray(spacetime, np.float32)
    if img.ndim != 2 or img.size == 0 or min(img.shape) < 3:
        raise ConfigError(f"spacetime: must be a non-empty (height, n_frames) image with both sizes >= 3 [px], "
                          f"got shape {img.shape}")
    if polarity not in ("auto", "dark", "bright"):
        raise ConfigError(f"polarity: must be one of 'auto', 'dark', 'bright' [-], got {polarity!r}")
    rod_width_px = check_rod_width(rod_width_px, img.shape[0])
    k = int(max(7, round(6 * rod_width_px))) | 1
    # background: median over a window much wider than the rod (uint8 median allows large kernels)
    lo, hi = float(img.min()), float(img.max())
    if hi - lo < 1e-6:
        return np.zeros(img.shape, bool), np.zeros(img.shape, np.float32)
    u8 = np.clip((img - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
    bg = cv2.medianBlur(u8, min(k, 255)).astype(np.float32) * (hi - lo) / 255 + lo
    bg = cv2.GaussianBlur(bg, (0, 0), k / 3)
    # lighting divided out; on a dark belt (bright rod) the division would amplify the belt's noise and
    # the codec's ringing, so the divisor is at least a quarter of the image's grey range
    rel = (img - bg) / np.maximum(bg, 0.25 * (hi - lo))
    rel = cv2.GaussianBlur(rel, (0, 0), max(rod_width_px / 3, 0.7))
    if polarity == "auto":
        p_lo, p_hi = np.percentile(rel, [0.5, 99.5])
        polarity = "dark" if -p_lo > p_hi else "bright"
    s = -rel if polarity == "dark" else rel
    med = float(np.median(s))
    mad = float(np.median(np.abs(s - med))) * 1.4826
    # threshold: k_sigma robust standard deviations of the background, and at least a quarter of the
    # rod's contrast (the 90th percentile of the column maxima), which decides on a noise-free image
    contrast = float(np.percentile(s.max(axis=0), 90)) - med
    thr = med + max(k_sigma * mad, 0.25 * contrast, 1e-6)
    mask = s > thr
    strength = np.where(mask, s - med, 0.0).astype(np.float32)
    return mask, strength


def _column_runs(mask_col: np.ndarray, w_col: np.ndarray, min_len: int) -> list[tuple[float, float]]:
    """Centroid row and weight of each run of True in a column."""
    out = []
    idx = np.flatnonzero(mask_col)
    if idx.size == 0:
        return out
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [idx.size - 1]])
    for a, b in zip(starts, ends):
        rows = idx[a:b + 1]
        if rows.size < min_len:
            continue
        wts = w_col[rows]
        tot = float(wts.sum())
        if tot <= 0:
            continue
        out.append((float((rows * wts).sum() / tot), tot))
    return out


def _profile(img: np.ndarray, p: np.ndarray, n: np.ndarray, offs: np.ndarray) -> np.ndarray:
    from scipy.ndimage import map_coordinates
    pts = p[None, :] + offs[:, None] * n[None, :]          # (k, 2) as (col, row)
    return map_coordinates(img, [pts[:, 1], pts[:, 0]], order=1, mode="constant", cval=0.0, output=np.float32)


def _rot(t: np.ndarray, a: float) -> np.ndarray:
    c, s_ = math.cos(a), math.sin(a)
    return np.array([c * t[0] - s_ * t[1], s_ * t[0] + c * t[1]])


def track_ridge(strength: np.ndarray, start: np.ndarray, direction: np.ndarray, *, step: float = 1.5,
                half_width: float = 6.0, inertia: float = 0.7, level: float = 0.0, max_gap: int = 6,
                coast_width: float | None = None, visited: np.ndarray | None = None,
                stroke_px: float = 5.0, coast_visited: bool = True, max_steps: int = 200000) -> np.ndarray:
    """Follow the rod's ridge from ``start`` (col, row) [px] along ``direction``.

    Each step predicts the next point on a circular arc: p + step * t, with t turned by the recent
    turning rate (exponentially averaged). Across the predicted heading it samples the strength profile
    (+- half_width px) and re-centres on the centroid of the bump that contains the prediction (not of
    the whole profile, so a nearby stroke does not pull it); the heading then turns towards the new
    point with weight 1 - inertia. Where that bump is wider than ``coast_width`` px (another stroke
    crosses or runs alongside), it coasts on the predicted arc without re-centring.
    ``visited`` (uint8 image, updated in place) holds the strokes already followed, drawn ``stroke_px``
    wide a little behind the tracker: they are invisible to it, so it cannot take a traced stroke at a
    crossing or go round a loop twice; inside a visited stroke (the second pass of a crossing) it coasts.
    Coasted points are then replaced by the cubic Hermite curve joining the re-centred points on either
    side. It stops after ``max_gap`` steps with no strength above ``level`` (outside visited strokes)
    or at the image border, and the ends where the ridge strength falls below half its median are
    trimmed. Returns the points (m, 2) as (col, row) [px].
    """
    import cv2
    h, w = strength.shape
    if visited is None:
        visited = np.zeros((h, w), np.uint8)
    offs = np.arange(-half_width, half_width + 0.5, 0.5)
    i0 = int(np.argmin(np.abs(offs)))
    lag = int(math.ceil((half_width + stroke_px) / step)) + 1
    max_coast = int(math.ceil(8 * half_width / step))
    p = np.asarray(start, float)
    t = np.asarray(direction, float)
    t = t / np.hypot(*t)
    omega = 0.0
    out = [p.copy()]
    coasted = [False]
    power = [float(_profile(strength, p, np.array([-t[1], t[0]]), offs)[i0])]
    gap = n_coast = 0
    thick = max(int(round(stroke_px)), 1)
    for _ in range(max_steps):
        if len(out) > lag:   # mark the path a little behind the tracker as visited
            a_, b_ = out[-lag - 1], out[-lag]
            cv2.line(visited, (int(round(a_[0])), int(round(a_[1]))), (int(round(b_[0])), int(round(b_[1]))), 1, thick)
        tp = _rot(t, omega)
        q = p + step * tp
        if not (0 <= q[0] < w - 1 and 0 <= q[1] < h - 1):
            break
        nrm = np.array([-tp[1], tp[0]])
        raw = _profile(strength, q, nrm, offs)
        vis = _profile(visited, q, nrm, offs) > 0.5
        prof = np.where((raw > level) & ~vis, raw - level, 0.0)
        if float(prof.max()) <= 0:
            # nothing untraced ahead: coast across a traced stroke, else count a gap
            coast = coast_visited and vis[i0] and n_coast < max_coast
            if not coast:
                gap += 1
                if gap > max_gap:
                    break
                p, t = q, tp
                continue
        else:
            gap = 0
            # the bump (contiguous run above 30 % of the peak) nearest the prediction
            above = prof > 0.3 * prof.max()
            idx = np.flatnonzero(above)
            j = idx[np.argmin(np.abs(idx - i0))]
            lo = j
            while lo > 0 and above[lo - 1]:
                lo -= 1
            hi = j
            while hi < len(offs) - 1 and above[hi + 1]:
                hi += 1
            width = (hi - lo + 1) * (offs[1] - offs[0])
            # coast where the bump is wide (a crossing) or touches a traced stroke (masking would bias it)
            touches = bool(vis[max(lo - 3, 0):hi + 4].any()) or bool(vis[i0])
            coast = ((coast_width is not None and width > coast_width and n_coast < max_coast)
                     or (coast_visited and touches and n_coast < max_coast))
        if coast:
            n_coast += 1
            p, t = q, tp
            out.append(p.copy())
            coasted.append(True)
            power.append(float(raw[i0]))
            continue
        n_coast = 0
        seg = prof[lo:hi + 1]
        q = q + float((seg * offs[lo:hi + 1]).sum() / seg.sum()) * nrm
        d = q - p
        dn = np.hypot(*d)
        if dn > 0:
            tn = inertia * tp + (1 - inertia) * d / dn
            tn = tn / np.hypot(*tn)
            dth = math.atan2(t[0] * tn[1] - t[1] * tn[0], t[0] * tn[0] + t[1] * tn[1])
            omega = 0.8 * omega + 0.2 * dth
            t = tn
        p = q
        out.append(p.copy())
        coasted.append(False)
        power.append(float(_profile(strength, p, np.array([-t[1], t[0]]), offs)[i0]))
    # the recent path, not yet marked, is visited too (for a later tracking from the same start)
    for a_, b_ in zip(out[max(0, len(out) - lag - 1):-1], out[max(1, len(out) - lag):]):
        cv2.line(visited, (int(round(a_[0])), int(round(a_[1]))), (int(round(b_[0])), int(round(b_[1]))), 1, thick)
    pts = _bridge_coasted(np.asarray(out), np.asarray(coasted))
    # trim the ends where the ridge fades (the rod's end cap and blur): below half the median strength
    pw = np.asarray(power)
    good = np.flatnonzero(pw >= 0.5 * float(np.median(pw)))
    if len(good) >= 2:
        return pts[good[0]:good[-1] + 1]
    return pts


def _bridge_coasted(pts: np.ndarray, coasted: np.ndarray, k: int = 3) -> np.ndarray:
    """Replace each run of coasted points (a crossing) by the cubic Hermite curve between the re-centred
    points on either side, with their tangents (from ``k`` points further out) scaled by the chord."""
    pts = pts.copy()
    n = len(pts)
    i = 0
    while i < n:
        if not coasted[i]:
            i += 1
            continue
        j = i
        while j < n and coasted[j]:
            j += 1
        a, b = i - 1, j              # the good points around the run [i, j)
        if a - k >= 0 and b + k < n and not coasted[a - k:a].any() and not coasted[b + 1:b + k + 1].any():
            p0, p1 = pts[a], pts[b]
            t0 = pts[a] - pts[a - k]
            t1 = pts[b + k] - pts[b]
            chord = float(np.hypot(*(p1 - p0)))
            t0 = t0 / max(np.hypot(*t0), 1e-12) * chord
            t1 = t1 / max(np.hypot(*t1), 1e-12) * chord
            u = (np.arange(i, j) - a) / (b - a)
            h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
            h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
            pts[i:j] = (h00[:, None] * p0 + h10[:, None] * t0 + h01[:, None] * p1 + h11[:, None] * t1)
        i = j
    return pts


def _trace_by_ridge(mask: np.ndarray, strength: np.ndarray, rod_width_px: float) -> np.ndarray:
    """Order the whole curve: start at the left-most rod pixel (the centroid of its run in that column),
    follow the ridge both ways, join."""
    rows, cols = np.nonzero(mask)
    k = int(np.argmin(cols))
    c0 = int(cols[k])
    runs = _column_runs(mask[:, c0], strength[:, c0], 1)
    r0 = min(runs, key=lambda rw: abs(rw[0] - rows[k]))[0] if runs else float(rows[k])
    start = np.array([float(c0), r0])
    # initial direction: principal axis of the rod pixels near the start
    near = (np.abs(cols - cols[k]) <= 3 * rod_width_px) & (np.abs(rows - rows[k]) <= 3 * rod_width_px)
    pts = np.column_stack([cols[near], rows[near]]).astype(float)
    if len(pts) >= 3:
        c = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        d0 = vt[0]
    else:
        d0 = np.array([1.0, 0.0])
    if d0[0] < 0:
        d0 = -d0
    sm = strength / max(float(strength.max()), 1e-9)
    hw = max(2.0 * rod_width_px, 4.0)
    cw = 2.0 * rod_width_px + 2.0
    visited = np.zeros(sm.shape, np.uint8)
    stroke = rod_width_px + 2.0
    fwd = track_ridge(sm, start, d0, half_width=hw, coast_width=cw, visited=visited, stroke_px=stroke)
    bwd = track_ridge(sm, start, -d0, half_width=hw, coast_width=cw, visited=visited, stroke_px=stroke)
    curve = np.vstack([bwd[::-1], fwd[1:]]) if len(bwd) > 1 else fwd
    if curve[-1, 0] < curve[0, 0]:
        curve = curve[::-1]
    return _splice_skipped(curve, mask, sm, visited, rod_width_px, hw, cw, stroke)


def _splice_skipped(curve: np.ndarray, mask: np.ndarray, sm: np.ndarray, visited: np.ndarray,
                    rod_width_px: float, hw: float, cw: float, stroke: float, max_rounds: int = 20) -> np.ndarray:
    """Insert the strokes the tracker skipped (it took the wrong branch at a shallow crossing and so
    went past a loop): each unvisited rod component of some size is an arc whose two ends touch the
    traced curve at one crossing. It is followed from the end nearest the curve and inserted there, in
    the orientation whose ends continue the curve's heading best."""
    import cv2
    min_len = 6.0 * max(rod_width_px, 2.0)
    for _ in range(max_rounds):
        free = (mask & (visited == 0)).astype(np.uint8)
        n_lab, lab, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=8)
        if n_lab <= 1:
            break
        big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[big, cv2.CC_STAT_AREA] < min_len * rod_width_px:
            break
        rows, cols = np.nonzero(lab == big)
        pix = np.column_stack([cols, rows]).astype(float)
        from scipy.spatial import cKDTree
        tree = cKDTree(curve)
        dist, near = tree.query(pix)
        if float(dist.max()) < 3.0 * max(rod_width_px, 2.0):
            visited[lab == big] = 1     # a sliver along a traced stroke, not a skipped arc
            continue
        a = int(np.argmin(dist))
        c_pt = curve[near[a]]
        start = pix[a]
        d0 = start - c_pt
        if np.hypot(*d0) < 1e-9:
            d0 = np.array([1.0, 0.0])
        arc = track_ridge(sm, start, d0, half_width=hw, coast_width=cw, visited=visited, stroke_px=stroke,
                          coast_visited=False)
        if len(arc) < 3:
            visited[lab == big] = 1     # cannot follow it: ignore this component
            continue
        i = int(near[a])
        _, j_end = tree.query(arc[-1])
        k = int(round(0.5 * (i + int(j_end))))
        t_in = curve[k] - curve[max(k - 3, 0)]
        t_out = curve[min(k + 3, len(curve) - 1)] - curve[k]

        def ang(u, v):
            nu, nv = np.hypot(*u), np.hypot(*v)
            if nu < 1e-9 or nv < 1e-9:
                return 0.0
            return math.acos(max(-1.0, min(1.0, float(u @ v) / (nu * nv))))
        fw = ang(t_in, arc[min(3, len(arc) - 1)] - arc[0]) + ang(arc[-1] - arc[max(len(arc) - 4, 0)], t_out)
        rv = arc[::-1]
        bw = ang(t_in, rv[min(3, len(rv) - 1)] - rv[0]) + ang(rv[-1] - rv[max(len(rv) - 4, 0)], t_out)
        piece = arc if fw <= bw else rv
        curve = np.vstack([curve[:k + 1], piece, curve[k + 1:]])
    return curve


@dataclass(frozen=True, kw_only=True)
class TraceExtraction:
    """trace: (n, 2) [m] in the belt frame, in order along the curve. points_per_column: (n_iso,) int.
    spacetime: the stacked image (height, n_frames). isotropic: it resampled along the belt to square
    pixels (height, n_iso) [grey level]: one column is 1/px_per_m of belt, the belt that passed the scan
    column first on the left (for a belt moving towards increasing column, the view from above mirrored
    left-right). mask: the rod mask (height, n_iso). message: what was done."""
    trace: np.ndarray
    points_per_column: np.ndarray
    spacetime: np.ndarray
    isotropic: np.ndarray
    mask: np.ndarray
    message: str


def extract_trace(spacetime: np.ndarray, calibration: Calibration, *, rod_width_px: float = 3.0,
                  k_sigma: float = 5.0, polarity: str = "auto") -> TraceExtraction:
    """Recover the trace (n, 2) [m] from a space-time image (height, n_frames); see the module docstring."""
    import cv2
    if not isinstance(calibration, Calibration):
        raise ConfigError(f"calibration: must be a coilbench.linescan.extract.Calibration, got {type(calibration).__name__}")
    img = np.asarray(spacetime, np.float32)
    if img.ndim != 2 or img.size == 0:
        raise ConfigError(f"spacetime: must be a non-empty (height, n_frames) image [px], got shape {img.shape}")
    ppm = calibration.px_per_m
    rod_width_px = check_rod_width(rod_width_px, img.shape[0])
    # resample the time axis to isotropic pixels (one column = 1/px_per_m of belt)
    col_px = calibration.px_per_frame
    n_iso = isotropic_width(img.shape[1], img.shape[0], calibration)
    iso = cv2.resize(img, (n_iso, img.shape[0]), interpolation=cv2.INTER_AREA if col_px < 1 else cv2.INTER_LINEAR)
    mask, strength = segment(iso, rod_width_px=rod_width_px, k_sigma=k_sigma, polarity=polarity)
    # drop specks: connected components much smaller than a rod segment
    n_lab, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.zeros(n_lab, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= max(4.0, 3 * rod_width_px ** 2)
    mask = keep[lab]
    strength = np.where(mask, strength, 0)
    cols = [[r for r, _ in _column_runs(mask[:, k], strength[:, k], 1)] for k in range(n_iso)]
    counts = np.array([len(c) for c in cols])
    if counts.sum() == 0:
        raise ConfigError("spacetime: no rod found in the image (nothing differs from the belt by more than "
                          f"{k_sigma} robust standard deviations)")
    multi = int((counts > 1).sum())
    if multi <= max(2, 0.002 * n_iso):
        # a graph y(x): one point per column (the strongest run where noise left a second one)
        ks, rs = [], []
        for k in range(n_iso):
            runs = _column_runs(mask[:, k], strength[:, k], 1)
            if runs:
                r, _ = max(runs, key=lambda rw: rw[1])
                ks.append(k)
                rs.append(r)
        curve = np.column_stack([np.asarray(ks, float), np.asarray(rs)])
        method = "column centroids (a graph y(x))"
    else:
        curve = _trace_by_ridge(mask, strength, rod_width_px)
        method = "ridge tracking (the curve folds back or crosses itself)"
    h = img.shape[0]
    x = -curve[:, 0] / ppm
    y = calibration.belt_direction * (h / 2.0 - curve[:, 1]) / ppm
    tr = np.column_stack([x, y])
    msg = (f"{img.shape[1]} frames, {n_iso} isotropic columns ({col_px:.3g} belt px/frame), "
           f"{multi} columns with several crossings of the scan line; {method}, {len(curve)} points")
    return TraceExtraction(trace=tr, points_per_column=counts, spacetime=img, isotropic=iso, mask=mask, message=msg)
