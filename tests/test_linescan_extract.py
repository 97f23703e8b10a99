"""Line-scan extractor: synthetic line-scans of known curves through every codec, with noise,
blur, uneven lighting and a textured belt; and clear errors for bad input."""
from __future__ import annotations

import numpy as np
import pytest

from coilbench.linescan.extract import Calibration, extract_trace, stack_columns
from coilbench.linescan.raster import CODECS, BeltView, state_frames, trace_frames, write_video
from coilbench.patterns.metrics import trace_metrics
from coilbench.patterns.synthetic import alternating_trace, sine_trace, trochoid_trace
from coilbench.schema import ConfigError

LGB = 0.033            # m
PPM = 1000.0           # px/m: L_gb = 33 px
VB, FPS = 0.02, 10.0   # 2 belt px per frame
A, LAM = 0.9, 9.0      # semi-amplitude and wavelength [L_gb]


def _dense(xy, step=1e-4):
    """The polyline resampled every ``step`` [m], so that point-to-curve distances are not vertex-biased."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    si = np.arange(0.0, s[-1], step)
    return np.column_stack([np.interp(si, s, xy[:, 0]), np.interp(si, s, xy[:, 1])])


@pytest.fixture(scope="module")
def frames():
    view = BeltView(px_per_m=PPM, rod_width_px=3.0, texture=12.0, lighting=0.4, noise=6.0, blur=0.8, seed=5)
    tr = sine_trace(amplitude=A, wavelength=LAM, periods=4.5, lgb=LGB)
    return list(trace_frames(tr, view=view, belt_speed=VB, fps=FPS))


def _check(st):
    ex = extract_trace(st, Calibration(px_per_m=PPM, belt_speed=VB, fps=FPS))
    m = trace_metrics(ex.trace, LGB, steady_from=0.0)
    assert m["amplitude_bar"] == pytest.approx(A, rel=0.02)
    assert m["wavelength_bar"] == pytest.approx(LAM, rel=0.02)
    assert m["loop_count"] == 0
    return m


def test_frames_stream_straight_into_extractor(frames):
    st = stack_columns(iter(frames), 160)
    assert st.shape == (240, len(frames))
    _check(st)


@pytest.mark.parametrize("codec", list(CODECS))
def test_sine_through_every_codec(frames, codec, tmp_path):
    path = tmp_path / f"scan{CODECS[codec]}"
    assert write_video(frames, path, fps=FPS, codec=codec) == len(frames)
    st = stack_columns(path, 160)
    assert abs(st.shape[1] - len(frames)) <= 1
    _check(st)


# Physical traces: in deposition order the material moves along -x of the belt frame (it is carried
# along +x by the belt while the contact point stays put), so the generators' curves, laid along +x,
# are reversed. Reversal flips the sense of every loop: a trochoid drawn counter-clockwise along +x
# gives clockwise (right) loops.
LOOPY = {
    # name: (physical trace [m], loop count, (left, right), inversions)
    "translated": (trochoid_trace(drift=0.6, radius=1.2, loops=5, sense=1, lgb=LGB)[::-1], 5, (0, 5), 0),
    "alternating": (alternating_trace(a=1.0, b=1.0, c=2.5, periods=3, lgb=LGB)[::-1], 6, (3, 3), 5),
}


@pytest.fixture(scope="module")
def loopy_frames():
    view = BeltView(px_per_m=PPM, rod_width_px=3.0, texture=12.0, lighting=0.4, noise=6.0, blur=0.8, seed=9)
    return {k: list(trace_frames(v[0], view=view, belt_speed=VB, fps=FPS)) for k, v in LOOPY.items()}


def _align(ext, truth):
    """Translate ext onto truth (the extractor's origin is a convention): bounding-box centres, then the
    median offset to the nearest true points, 3 passes."""
    from scipy.spatial import cKDTree
    tree = cKDTree(truth)
    ext = ext + (truth.max(0) + truth.min(0)) / 2 - (ext.max(0) + ext.min(0)) / 2  # bounding boxes first
    for _ in range(3):
        _, i = tree.query(ext)
        ext -= np.median(ext - truth[i], axis=0)
    return ext


@pytest.mark.parametrize("codec", list(CODECS))
@pytest.mark.parametrize("name", list(LOOPY))
def test_loops_through_every_codec(loopy_frames, name, codec, tmp_path):
    from scipy.spatial import cKDTree
    truth, n_loops, sides, n_inv = LOOPY[name]
    path = tmp_path / f"scan{CODECS[codec]}"
    write_video(loopy_frames[name], path, fps=FPS, codec=codec)
    ex = extract_trace(stack_columns(path, 160), Calibration(px_per_m=PPM, belt_speed=VB, fps=FPS))
    m = trace_metrics(ex.trace, LGB, steady_from=0.0)
    assert m["loop_count"] == n_loops
    assert (m["loops_left"], m["loops_right"]) == sides
    assert m["inversions"] == n_inv
    # coil spacing and loop size as measured on the true curve (closed forms: test_patterns_metrics.py)
    m0 = trace_metrics(truth, LGB, steady_from=0.0)
    assert (m0["loops_left"], m0["loops_right"]) == sides
    assert m["coil_spacing_bar"] == pytest.approx(m0["coil_spacing_bar"], rel=0.02)
    assert m["loop_radius_bar"] == pytest.approx(m0["loop_radius_bar"], rel=0.05)
    # up to a translation, the extracted curve lies on the true one, covers it, and runs the same way
    # (deposition order): median distance < 0.3 px (measured 0.12-0.13), < 2 px everywhere (measured
    # 0.7-1.1 px from the extracted points, 1.0-1.5 px to cover the true curve; the worst at the
    # self-crossings, which the tracker bridges, and at the ends)
    ext = _align(ex.trace, _dense(truth))
    d1, _ = cKDTree(_dense(truth)).query(ext)
    d2, _ = cKDTree(ext).query(truth)
    assert np.median(d1) < 0.3 / PPM
    assert d1.max() < 2.0 / PPM and d2.max() < 2.0 / PPM
    assert np.hypot(*(ext[0] - truth[0])) < 3.0 / PPM and np.hypot(*(ext[-1] - truth[-1])) < 3.0 / PPM


def test_belt_px_per_frame_calibration_is_equivalent(frames):
    st = stack_columns(iter(frames), 160)
    a = extract_trace(st, Calibration(px_per_m=PPM, belt_speed=VB, fps=FPS)).trace
    b = extract_trace(st, Calibration(px_per_m=PPM, belt_px_per_frame=VB / FPS * PPM)).trace
    np.testing.assert_allclose(a, b)


def test_unreadable_video(tmp_path):
    bad = tmp_path / "not_a_video.mp4"
    bad.write_bytes(b"this is not a video")
    with pytest.raises(ConfigError, match=r"video: must be a video file OpenCV can decode, got .*not_a_video.mp4"):
        stack_columns(bad, 10)
    with pytest.raises(ConfigError, match=r"video: must be a readable video file, got .*missing.avi.* \(no such file\)"):
        stack_columns(tmp_path / "missing.avi", 10)


def test_column_outside_the_frame(frames):
    with pytest.raises(ConfigError, match=r"column: must be an integer in \[0, 319\] \[px\] \(the frame is 320 px wide\), got 320"):
        stack_columns(iter(frames[:3]), 320)
    with pytest.raises(ConfigError, match=r"column: must be an integer in \[0, 319\] \[px\].*got -1"):
        stack_columns(iter(frames[:3]), -1)


def test_zero_belt_speed():
    with pytest.raises(ConfigError, match=r"belt_speed: must be a finite number in \(0, inf\) \[m/s\], got 0.0 "
                                          r"\(a line-scan needs a moving belt\)"):
        Calibration(px_per_m=PPM, belt_speed=0.0, fps=FPS)
    with pytest.raises(ConfigError, match=r"belt_px_per_frame: must be a finite number in \(0, inf\) \[px/frame\], got 0"):
        Calibration(px_per_m=PPM, belt_px_per_frame=0)


def test_empty_image():
    cal = Calibration(px_per_m=PPM, belt_speed=VB, fps=FPS)
    with pytest.raises(ConfigError, match=r"spacetime: must be a non-empty \(height, n_frames\) image \[px\], got shape \(0, 0\)"):
        extract_trace(np.zeros((0, 0)), cal)
    with pytest.raises(ConfigError, match=r"spacetime: no rod found in the image"):
        extract_trace(np.full((240, 50), 128.0), cal)
    with pytest.raises(ConfigError, match=r"frames: must contain at least one frame, got none"):
        stack_columns(iter([]), 0)


def test_state_frames_of_a_rod_laid_on_a_moving_belt():
    # the deposited rod is a sine in the belt frame; in the lab, at frame k its nodes are at
    # x = X + vb t_k; the camera column at x = 0 sees the pattern pass
    X = np.linspace(-0.6, 0.0, 1500)
    Y = A * LGB * np.sin(2 * np.pi * X / (LAM * LGB))
    z = np.zeros_like(X)
    n = int(0.6 / (VB / FPS)) - 2
    states = (np.column_stack([X + VB * k / FPS, Y, z]) for k in range(n))
    view = BeltView(px_per_m=PPM, noise=4.0, texture=8.0, seed=2)
    st = stack_columns(state_frames(states, view=view, belt_speed=VB, fps=FPS), view.width // 2)
    ex = extract_trace(st, Calibration(px_per_m=PPM, belt_speed=VB, fps=FPS))
    m = trace_metrics(ex.trace, LGB, steady_from=0.0)
    assert m["amplitude_bar"] == pytest.approx(A, rel=0.02)
    assert m["wavelength_bar"] == pytest.approx(LAM, rel=0.02)


@pytest.mark.parametrize("codec", list(CODECS))
@pytest.mark.parametrize("colour", [False, True])
def test_raw_pixel_format_read_equals_bgr_decode(frames, codec, colour, tmp_path):
    # the fast path (codec's own pixel format, luma plane of YUV) gives the grey levels of the BGR decode:
    # within 1 grey level (measured 0.54 for mp4v, whose luma is limited-range 16..235 and is rescaled;
    # 0 for MJPG and FFV1), for videos written from grey and from colour frames
    import cv2
    path = tmp_path / f"scan{CODECS[codec]}"
    src = [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in frames[:60]] if colour else frames[:60]
    write_video(iter(src), path, fps=FPS, codec=codec)
    fast, slow = stack_columns(path, 160), stack_columns(path, 160, raw=False)
    assert fast.shape == slow.shape == (240, 60)
    assert np.abs(fast - slow).max() <= 1.0
    assert stack_columns(path, 160, max_frames=7).shape == (240, 7)
    with pytest.raises(ConfigError, match=r"max_frames: must be an integer in \[1, inf\) \[frames\], got 0"):
        stack_columns(path, 160, max_frames=0)


# A meander stays a graph y(x) on the belt until it folds back (heading 90 degrees), so the steepest a rod
# can lay is a slope that grows without bound. A sine of semi-amplitude 40 px and wavelength 80 px has a
# largest slope of 2 pi 40 / 80 = pi (72 degrees); 260 px: 0.97 (44 degrees). At 4000 px/m, 0.02 m/s and
# 30 fps (2.67 belt px per frame), white on black (no belt texture, no lighting: a noise-free
# background) and the usual dark rod on a light belt, without and with sensor noise, lossy and lossless.
STEEP_PPM, STEEP_VB, STEEP_FPS = 4000.0, 0.02, 30.0


@pytest.mark.parametrize("codec", ["MJPG", "FFV1"])
@pytest.mark.parametrize("noise", [0.0, 5.0])
@pytest.mark.parametrize("levels", [(0.0, 255.0), (190.0, 40.0)], ids=["white-on-black", "dark-on-light"])
@pytest.mark.parametrize("lam_px", [80, 100, 120, 260])
def test_steep_sine_clean_and_noisy(lam_px, levels, noise, codec, tmp_path):
    from scipy.spatial import cKDTree
    view = BeltView(px_per_m=STEEP_PPM, belt_level=levels[0], rod_level=levels[1], noise=noise, seed=1)
    X = np.linspace(0.0, 7 * lam_px, 7 * 400 + 1)
    truth = np.column_stack([X, 40.0 * np.sin(2 * np.pi * X / lam_px)])       # [px]
    path = tmp_path / "steep.avi"
    write_video(trace_frames(truth / STEEP_PPM, view=view, belt_speed=STEEP_VB, fps=STEEP_FPS), path,
                fps=STEEP_FPS, codec=codec)
    ex = extract_trace(stack_columns(path, 160), Calibration(px_per_m=STEEP_PPM, belt_speed=STEEP_VB, fps=STEEP_FPS))
    xy = ex.trace * STEEP_PPM
    xy[:, 0] += 7 * lam_px              # frame 0 sees the largest X (raster convention)
    core = (xy[:, 0] > 0.5 * lam_px) & (xy[:, 0] < 6.5 * lam_px)   # the ends are cut by the frame edges
    # peak-to-peak within 1 px of 80 px (measured 79.75-80.07); every point within 2 px of the true
    # curve (measured 1.0-1.4 px: the frame step is 2.67 px, which sets the x registration)
    assert np.ptp(xy[core, 1]) == pytest.approx(80.0, abs=1.0)
    d, _ = cKDTree(_dense(truth, step=0.05)).query(xy[core])
    assert d.max() < 2.0


@pytest.mark.parametrize("codec", ["MJPG", "FFV1"])
@pytest.mark.parametrize("theta_deg", [69, 83, 97])
def test_meander_up_to_folding_white_on_black(theta_deg, codec, tmp_path):
    # the sine-generated curve theta(s) = Theta sin(2 pi s / 200 px), noise-free, white on black: up to
    # and past the heading at which the meander folds back (90 degrees; past it the curve is no graph and
    # is tracked as a ridge). Peak-to-peak within 1.5 px (measured 0.26-0.46 px off), every extracted point
    # within 3 px of the curve (measured 1.4-2.2 px)
    from scipy.spatial import cKDTree
    s = np.linspace(0.0, 1200.0, 6001)
    theta = np.radians(theta_deg) * np.sin(2 * np.pi * s / 200.0)
    xy = np.column_stack([np.cumsum(np.cos(theta)), np.cumsum(np.sin(theta))]) * (s[1] - s[0])
    xy[:, 1] -= xy[:, 1].mean()
    view = BeltView(px_per_m=STEEP_PPM, belt_level=0.0, rod_level=255.0)
    path = tmp_path / "fold.avi"
    write_video(trace_frames(xy / STEEP_PPM, view=view, belt_speed=STEEP_VB, fps=STEEP_FPS), path, fps=STEEP_FPS,
                codec=codec)
    ex = extract_trace(stack_columns(path, 160), Calibration(px_per_m=STEEP_PPM, belt_speed=STEEP_VB, fps=STEEP_FPS))
    e = ex.trace * STEEP_PPM
    e[:, 0] += xy[:, 0].max()
    core = (e[:, 0] > 50.0) & (e[:, 0] < xy[:, 0].max() - 50.0)    # the ends are cut by the frame edges
    assert np.ptp(e[core, 1]) == pytest.approx(np.ptp(xy[:, 1]), abs=1.5)
    d, _ = cKDTree(xy).query(e[core])
    assert d.max() < 3.0
