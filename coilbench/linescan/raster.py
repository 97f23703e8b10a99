"""Top-view frames of a rod on a moving belt, drawn with OpenCV, and frames to video.

Image convention: frames are (height, width) uint8 grayscale (or (h, w, 3) BGR from a video); the belt
moves along +x = image columns to the right; y = up = decreasing image row, with y = 0 at the middle
row. The camera looks down, so (image right, image up) is a right-handed frame seen from above, and a
belt-frame point (X, Y) [m] (X along the belt motion) is drawn at column
``column + (X - X_max - x_offset + vb t) * px_per_m`` and row ``h/2 - Y * px_per_m``: the material with
the largest X passes the scan column first (at frame 0), as on a real belt, where the material
deposited first has travelled furthest. The rod is drawn dark (``rod_level``) on a lighter belt (``belt_level``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..schema.base import check_positive

from coilbench.schema import ConfigError

CODECS = {"mp4v": ".mp4", "MJPG": ".avi", "FFV1": ".avi"}

__all__ = ["BeltView", "draw_polyline", "trace_frames", "state_frames", "belt_background", "write_video", "CODECS"]


_pos = check_positive  # shared with the schema's message shape


@dataclass(frozen=True, kw_only=True)
class BeltView:
    """Camera and belt appearance.

    width, height: frame size [px]. px_per_m: scale [px/m]. rod_width_px: drawn rod diameter [px].
    belt_level, rod_level: grey levels 0..255. texture: amplitude of a fixed random belt texture
    (grey levels, moving with the belt). lighting: relative amplitude of a smooth, fixed illumination
    gradient (0 = even). noise: standard deviation of per-frame sensor noise (grey levels). blur: Gaussian
    blur sigma [px] (0 = none). seed: random seed of texture and noise.
    """
    width: int = 320
    height: int = 240
    px_per_m: float = 1000.0
    rod_width_px: float = 3.0
    belt_level: float = 190.0
    rod_level: float = 40.0
    texture: float = 0.0
    lighting: float = 0.0
    noise: float = 0.0
    blur: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for k in ("width", "height"):
            v = getattr(self, k)
            if not isinstance(v, (int, np.integer)) or v < 8:
                raise ConfigError(f"{k}: must be an integer in [8, inf) [px], got {v!r}")
        _pos("px_per_m", self.px_per_m, "px/m")
        _pos("rod_width_px", self.rod_width_px, "px")


def draw_polyline(img: np.ndarray, pts_px: np.ndarray, *, width_px: float, level: float) -> None:
    """Draw an anti-aliased polyline (pts_px (n, 2) as (col, row) [px], float) into img in place."""
    import cv2
    shift = 4
    p = np.round(np.asarray(pts_px) * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [p], False, float(level), thickness=max(int(round(width_px)), 1),
                  lineType=cv2.LINE_AA, shift=shift)


def belt_background(view: BeltView, n_cols: int) -> np.ndarray:
    """A belt strip (height, n_cols) float32 with the fixed random texture (moves with the belt)."""
    import cv2
    rng = np.random.default_rng(view.seed)
    bg = np.full((view.height, n_cols), view.belt_level, np.float32)
    if view.texture > 0:
        tex = rng.normal(0, 1, (view.height, n_cols)).astype(np.float32)
        tex = cv2.GaussianBlur(tex, (0, 0), 1.5)
        tex *= view.texture / max(float(tex.std()), 1e-9)
        bg += tex
    return bg


def _camera(frame, light, view, rng) -> np.ndarray:
    """What the camera records of an ideal frame (float32): the lighting, the lens blur and the sensor noise of
    ``view``, quantised to uint8."""
    import cv2
    frame = frame * light
    if view.blur > 0:
        frame = cv2.GaussianBlur(frame, (0, 0), view.blur)
    if view.noise > 0:
        frame = frame + rng.normal(0, view.noise, frame.shape).astype(np.float32)
    return np.clip(frame, 0, 255).astype(np.uint8)


def trace_frames(trace_xy: np.ndarray, *, view: BeltView, belt_speed: float, fps: float,
                 column: int | None = None, x_offset: float = 0.0) -> Iterator[np.ndarray]:
    """Frames of a deposited trace carried by the belt past the camera.

    trace_xy: (n, 2) [m], the pattern in the belt frame (X along the belt motion). belt_speed vb [m/s],
    fps [1/s]. At frame 0 the pattern's largest X is at image column ``column`` (default: the middle
    column), or ``x_offset`` [m] to its left; the belt then carries it to the right by vb/fps per
    frame. Frames are yielded as (height, width) uint8 until the whole pattern has passed ``column``.
    """
    import cv2
    tr = np.asarray(trace_xy, float)
    if tr.ndim != 2 or tr.shape[1] != 2 or len(tr) < 2:
        raise ConfigError(f"trace_xy: must be an (n, 2) array with n >= 2 [m], got shape {tr.shape}")
    vb = _pos("belt_speed", belt_speed, "m/s")
    fps = _pos("fps", fps, "1/s")
    col = view.width // 2 if column is None else int(column)
    ppm = view.px_per_m
    X = tr[:, 0].max() - tr[:, 0]          # distance behind the leading material [m]
    span_px = (X.max() + abs(x_offset)) * ppm
    n_frames = int(np.ceil(span_px / (vb / fps * ppm))) + 2
    # the belt strip is drawn once (pattern + texture), then each frame is a window onto it
    margin = view.width + 4
    strip_w = int(np.ceil(span_px)) + 2 * margin
    strip = belt_background(view, strip_w)
    pts = np.column_stack([strip_w - margin - (X + x_offset) * ppm, view.height / 2 - tr[:, 1] * ppm])
    draw_polyline(strip, pts, width_px=view.rod_width_px, level=view.rod_level)
    rng = np.random.default_rng(view.seed + 1)
    yy, xx = np.mgrid[0:view.height, 0:view.width].astype(np.float32)
    light = 1.0 + view.lighting * (0.6 * np.cos(xx / view.width * 2.2 + 0.3) + 0.4 * (yy / view.height - 0.5))
    for k in range(n_frames):
        shift_px = k * vb / fps * ppm
        # strip column c appears at image column c - (strip_w - margin - col) + shift
        x0 = strip_w - margin - col - shift_px
        M = np.float32([[1, 0, x0], [0, 1, 0]])
        frame = cv2.warpAffine(strip, M, (view.width, view.height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=view.belt_level)
        yield _camera(frame, light, view, rng)


def state_frames(states, *, view: BeltView, belt_speed: float, fps: float, x_centre: float = 0.0,
                 y_centre: float = 0.0) -> Iterator[np.ndarray]:
    """Top-view frames of a rod from a solver's states, one frame per state.

    states: iterable of (n_nodes, 3) [m] node positions in the lab frame at times k / fps (z is
    ignored: a view from above). The camera is fixed, centred on (x_centre, y_centre) [m]; the belt's
    texture moves along +x at belt_speed [m/s]. Lab x maps to image column w/2 + (x - x_centre) px_per_m
    and y to row h/2 - (y - y_centre) px_per_m. Yields (height, width) uint8.
    """
    import cv2
    vb = _pos("belt_speed", belt_speed, "m/s") if belt_speed != 0 else 0.0
    fps = _pos("fps", fps, "1/s")
    ppm = view.px_per_m
    tex_w = view.width * 4
    strip = belt_background(view, tex_w)
    rng = np.random.default_rng(view.seed + 1)
    yy, xx = np.mgrid[0:view.height, 0:view.width].astype(np.float32)
    light = 1.0 + view.lighting * (0.6 * np.cos(xx / view.width * 2.2 + 0.3) + 0.4 * (yy / view.height - 0.5))
    for k, x in enumerate(states):
        x = np.asarray(x, float)
        if x.ndim != 2 or x.shape[1] != 3 or len(x) < 2:
            raise ConfigError(f"states: each state must be an (n_nodes, 3) array with n_nodes >= 2 [m], got shape {x.shape}")
        shift = (vb * k / fps * ppm) % (tex_w - view.width)
        M = np.float32([[1, 0, tex_w - view.width - shift], [0, 1, 0]])
        frame = cv2.warpAffine(strip, M, (view.width, view.height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REFLECT)
        pts = np.column_stack([view.width / 2 + (x[:, 0] - x_centre) * ppm, view.height / 2 - (x[:, 1] - y_centre) * ppm])
        draw_polyline(frame, pts, width_px=view.rod_width_px, level=view.rod_level)
        yield _camera(frame, light, view, rng)


def write_video(frames, path: Path, *, fps: float, codec: str = "FFV1") -> int:
    """Write grayscale or BGR frames to a video with a codec that works here (mp4v, MJPG, FFV1).

    The first frame decides: grayscale (h, w) frames make a grayscale video (OpenCV's isColor = False:
    FFV1 stores GRAY8, a third of the data of BGR, and decodes faster; mp4v and MJPG store their luma
    with neutral chroma), BGR (h, w, 3) frames a colour one. Later frames are converted to match.
    Returns the number of frames written. Raises ConfigError for an unknown codec.
    """
    import cv2
    if codec not in CODECS:
        raise ConfigError(f"codec: must be one of {', '.join(CODECS)} [-], got {codec!r}")
    path = Path(path)
    writer = None
    n = 0
    try:
        grey = None
        for f in frames:
            if grey is None:
                grey = f.ndim == 2
            if grey and f.ndim == 3:
                f = cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
            elif not grey and f.ndim == 2:
                f = cv2.cvtColor(f, cv2.COLOR_GRAY2BGR)
            if writer is None:
                h, w = f.shape[:2]
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), float(fps), (w, h), not grey)
                if not writer.isOpened():
                    raise ConfigError(f"path: OpenCV cannot write a {codec} video to {str(path)!r}")
            writer.write(f)
            n += 1
    finally:
        if writer is not None:
            writer.release()
    return n
