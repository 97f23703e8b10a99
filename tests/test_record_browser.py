"""Playback in a real browser: a short DER belt run is recorded, served with ``coilbench replay --web`` and
opened in headless Chromium (Debian's ``chromium``, driven by the ``playwright`` package). The screenshot must
show the web viewer with the recording's default layout: the rod, drawn in ``ROD_COLOR``, inside the large 3-D
view on the left, and nowhere else (the plots and the top view of the trace hold no rod).

Marked ``browser``; it skips (with the reason) when Chromium or playwright is missing, so that CI does not fail
for want of them. ``COILBENCH_BROWSER_SHOT=PATH`` keeps the screenshot.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("COILBENCH_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run"]
VIEWPORT = (1024, 640)
LOAD_WAIT_S = 20.0   # the wasm viewer loads, connects and draws in swiftshader in about this time [s]
MAX_WAIT_S = 150.0   # on a loaded machine it may take longer: look again until then [s]
LOOK_EVERY_S = 10.0  # a capture stalls the software rasterizer, so look seldom [s]
MIN_ROD_PIXELS = 150
ROOT = Path(__file__).resolve().parent.parent


def _requirements() -> str | None:
    """Why the test cannot run here, or None."""
    if not (Path(CHROMIUM).is_file() or shutil.which(CHROMIUM)):
        return f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        return f"the playwright package is missing (pip install playwright): {exc}"
    try:
        import rerun  # noqa: F401
    except ImportError as exc:
        return f"rerun-sdk is missing: {exc}"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rod_pixels(img: np.ndarray, color, tol: float = 45.0) -> np.ndarray:
    """Boolean mask of the pixels within ``tol`` (RGB distance) of ``color``."""
    d = img[..., :3].astype(float) - np.asarray(color, dtype=float)
    return np.sqrt((d ** 2).sum(axis=-1)) < tol


@pytest.fixture(scope="module")
def belt_recording(tmp_path_factory):
    why = _requirements()
    if why:
        pytest.skip(why)
    out = tmp_path_factory.mktemp("belt")
    cmd = [sys.executable, "-m", "coilbench", "run", "belt-meander", "--set", "run.duration=0.5",
           "--set", "deploy.height=0.1", "--record", "--record-options", "stride=5", "--out", str(out), "-q"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return out / "recording.rrd"


def _screenshot(page) -> np.ndarray:
    """The page as an (h, w, 3) uint8 array (a CDP capture: it does not wait for the page to go idle, which a
    viewer that redraws does not do under a software rasterizer)."""
    import base64
    import io

    import matplotlib.image as mpimg
    cdp = page.context.new_cdp_session(page)
    try:
        png = base64.b64decode(cdp.send("Page.captureScreenshot", {"format": "png"})["data"])
    finally:
        cdp.detach()
    return (mpimg.imread(io.BytesIO(png), format="png")[..., :3] * 255).round().astype(np.uint8), png


def _regions(rod: np.ndarray):
    """(rod pixels in the large 3-D view, rod pixels right of it): the default layout puts the 3-D view in the
    left 3/5 of the viewport, between the top bar and the (collapsed) time panel."""
    h, w = rod.shape
    return rod[int(0.06 * h):int(0.92 * h), :int(0.56 * w)], rod[int(0.06 * h):, int(0.62 * w):]


def test_web_viewer_shows_the_rod(belt_recording, tmp_path):
    from playwright.sync_api import sync_playwright

    from coilbench.rerun_sink import ROD_COLOR
    web, grpc = _free_port(), _free_port()
    server = subprocess.Popen([sys.executable, "-m", "coilbench", "replay", str(belt_recording), "--web",
                               "--web-port", str(web), "--grpc-port", str(grpc), "--timeout", "300"],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    shot = Path(os.environ.get("COILBENCH_BROWSER_SHOT") or tmp_path / "replay.png")
    left = right = None
    try:
        url = None
        deadline = time.time() + 40
        while time.time() < deadline and url is None:
            line = server.stdout.readline()
            if line.startswith("web viewer: "):
                url = line.split(": ", 1)[1].strip()
            elif not line and server.poll() is not None:
                break
        assert url, f"replay --web printed no URL: {server.stderr.read() if server.poll() is not None else ''}"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]})
                page.goto(url, wait_until="load", timeout=60_000)
                assert page.locator("canvas").count() >= 1, "the rerun viewer drew no canvas"
                t_load = time.time()
                page.wait_for_timeout(LOAD_WAIT_S * 1000)
                while True:  # a loaded machine draws later: look again until the rod shows or time is up
                    img, png = _screenshot(page)
                    left, right = (int(r.sum()) for r in _regions(_rod_pixels(img, ROD_COLOR)))
                    if left >= MIN_ROD_PIXELS or time.time() - t_load > MAX_WAIT_S:
                        break
                    page.wait_for_timeout(LOOK_EVERY_S * 1000)
                shot.write_bytes(png)
            finally:
                browser.close()
    finally:
        server.terminate()
        server.wait(timeout=20)
    assert img.std() > 5, f"a blank page: the viewer did not load (screenshot {shot})"
    assert left >= MIN_ROD_PIXELS, (f"the 3-D view shows no rod: {left} pixels of the rod's colour {ROD_COLOR} in "
                                    f"it after {MAX_WAIT_S:g} s (screenshot {shot})")
    assert right <= 0.05 * left, (f"rod-coloured pixels outside the 3-D view ({right} vs {left}): the colour test "
                                  f"is not specific (screenshot {shot})")
