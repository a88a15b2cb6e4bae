"""Real-browser helpers for the tests: Debian's Chromium through Playwright, and the Rerun web
viewer served on loopback."""

from __future__ import annotations

import functools
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np

from pipeline import recording as R

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
#: WebGL (the Rerun viewer) needs software rendering instead of --disable-gpu.
WEBGL_ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
              "--ignore-gpu-blocklist", *ARGS[2:]]


def launch(pw, webgl: bool = False):
    """A headless Chromium; fails (never skips) when Debian's chromium is missing."""
    assert Path(CHROMIUM).exists(), f"{CHROMIUM} is required (CI installs Debian's chromium)"
    return pw.chromium.launch(executable_path=CHROMIUM, args=WEBGL_ARGS if webgl else ARGS)


def screenshot_dir(tmp_path: Path) -> Path:
    out = Path(os.environ.get("PIPELINE_SCREENSHOT_DIR") or tmp_path)
    out.mkdir(parents=True, exist_ok=True)
    return out


def wait_for_port(port: int, proc: subprocess.Popen, timeout: float) -> None:
    """Until a server ``proc`` (a viewer's, a dask scheduler's) accepts on loopback ``port``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"the server exited (code {proc.returncode})"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


@functools.cache
def _shade_table(color: tuple[int, int, int]) -> np.ndarray:
    """A lookup table over all RGB values: True within 10 per channel of any of ``color``'s
    shades (a method's series in any of its cases)."""
    table = np.zeros((256, 256, 256), bool)
    for s in np.linspace(*R.SHADE_RANGE, 13):
        lo = np.clip(np.array(R.shade(color, s)) - 10, 0, 255)
        hi = np.clip(np.array(R.shade(color, s)) + 10, 0, 255) + 1
        table[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
    return table


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB"))


def _mask(rgb: np.ndarray, method: str) -> np.ndarray:
    return _shade_table(R.METHOD_COLORS[method])[rgb[..., 0], rgb[..., 1], rgb[..., 2]]


def color_pixels(png: Path) -> dict[str, int]:
    """Pixels of each method's series colour, in any of its cases' shades (within 10 per
    channel), in a screenshot."""
    rgb = _pixels(png)
    return {method: int(_mask(rgb, method).sum()) for method in R.METHOD_COLORS}


def drawn(methods, at_least: int = 500):
    """A screenshot check: whether every method in ``methods`` is plotted (>= ``at_least``
    pixels of its colour), and the pixel counts."""
    def check(png: Path):
        counts = color_pixels(png)
        return min(counts[m] for m in methods) >= at_least, counts
    return check


def bands(mask: np.ndarray, axis: int, gap: int = 10) -> list[tuple[int, int]]:
    """The runs ``[start, stop)`` along ``axis`` (0: rows, 1: columns) where ``mask`` has a pixel,
    runs less than ``gap`` pixels apart merged: the plots a colour is drawn in, side by side."""
    idx = np.flatnonzero(mask.any(axis=1 - axis))
    if not idx.size:
        return []
    cuts = np.flatnonzero(np.diff(idx) > gap)
    return [(int(a), int(b) + 1) for a, b in zip(idx[np.r_[0, cuts + 1]], idx[np.r_[cuts, -1]],
                                                 strict=True)]


def method_mask(png: Path, method: str) -> np.ndarray:
    """The pixels of ``method``'s colour in any of its shades (as :func:`color_pixels`)."""
    return _mask(_pixels(png), method)


def legend_dots(png: Path, colors) -> list[list[tuple[float, float]]]:
    """Per colour, the centres (y, x) of the solid dots (4..14 px) drawn in it exactly (a
    legend's entries)."""
    from PIL import Image
    from scipy import ndimage

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(np.int16)
    out = []
    for color in colors:
        labels, _ = ndimage.label(np.abs(rgb - np.array(color)).max(axis=2) <= 2)
        dots = []
        for k, (ys, xs) in enumerate(ndimage.find_objects(labels)):
            h, w = ys.stop - ys.start, xs.stop - xs.start
            filled = (labels[ys, xs] == k + 1).sum()
            if 4 <= h <= 14 and 4 <= w <= 14 and filled >= 0.5 * h * w:
                dots.append(((ys.start + ys.stop) / 2, (xs.start + xs.stop) / 2))
        out.append(dots)
    return out


def viewer_screenshots(files, stages, budget: float = 150.0) -> list:
    """Serve ``files`` with the Rerun web viewer, open it in headless Chromium and, stage by
    stage, take screenshots until the stage's check passes in two in a row (1 s apart: a
    render still drawing is not taken) or the stage's budget (seconds, each stage its own)
    runs out.

    A stage is ``(send, screenshot, check)``.  ``send`` None keeps what is shown; a list of
    files is sent to the viewer (:func:`pipeline.recording.send_to_viewer`, as ``view --web``
    sends a run's): their recording is the one shown, with their blueprint; a blueprint is
    sent to the last files' recording (over the viewer's gRPC proxy, as a user's script would)
    and made active.  ``check(png)`` returns ``(passed, value)``: whether the screenshot shows
    what the stage waits for, and what the test asserts on; it must fail on what the stage
    before showed.  Returns each stage's last value.  One server and one page for all stages:
    a WebGL page costs ~15 s and ~30 CPU-seconds to load, a recording or a blueprint sent to
    it 4-15 s and 5-23."""
    import rerun as rr
    from playwright.sync_api import sync_playwright

    web_port, grpc_port = R.free_ports(2)
    proc = R.open_viewer(files, web=True, web_viewer_port=web_port, grpc_port=grpc_port)
    url = R.grpc_url(grpc_port)
    results: list = []
    shown, streams = files, {}  # the blueprints' streams, one per recording
    try:
        wait_for_port(web_port, proc, 30)  # its gRPC port listens: open_viewer sent the files
        with sync_playwright() as pw:
            browser = launch(pw, webgl=True)
            try:
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.goto(R.web_viewer_url(web_port, grpc_port), timeout=60_000)
                for send, screenshot, check in stages:
                    deadline = time.monotonic() + budget
                    if isinstance(send, list):
                        R.send_to_viewer(send, url, server=proc)
                        shown = send
                    elif send is not None:
                        ((app_id, recording_id),) = R.recording_ids(
                            [f for f in shown if Path(f).suffix == ".rrd"])
                        if recording_id not in streams:
                            streams[recording_id] = rr.RecordingStream(app_id,
                                                                       recording_id=recording_id)
                            streams[recording_id].connect_grpc(url)
                        streams[recording_id].send_blueprint(send, make_active=True)
                        streams[recording_id].flush()
                    value, seen = None, 0  # consecutive screenshots that pass: the render settled
                    while time.monotonic() < deadline and seen < 2:
                        time.sleep(1 if seen else 2)
                        page.screenshot(path=str(screenshot))
                        passed, value = check(screenshot)
                        seen = seen + 1 if passed else 0
                    results.append(value)
                assert page.locator("canvas").count() >= 1
            finally:
                browser.close()
    finally:
        for rec in streams.values():
            rec.disconnect()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(15)
    return results
