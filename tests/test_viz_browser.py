"""Browser test: the viewer serves a short bag, headless Chromium loads the
page, connects, renders the robot; we look at the screenshot."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from centroidal_lpg.viz.browser import HeadlessPage, chromium_path
from viz_fixtures import write_test_bag

CHROMIUM = chromium_path()


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _wait_for(path: Path, key: str, timeout_s: float, process: subprocess.Popen) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, f"viewer exited with {process.returncode}"
        if path.is_file():
            status = json.loads(path.read_text())
            if status.get(key):
                return status
        time.sleep(0.2)
    raise AssertionError(f"viewer status has no '{key}' after {timeout_s} s")


def _status(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def _render_with_viewer(bag: Path, tmp_path: Path) -> tuple[np.ndarray, dict]:
    """Start the viewer on ``bag``, screenshot the page once it rendered;
    returns (RGB image, final status)."""
    from PIL import Image

    port = _free_port()
    status_file = tmp_path / "status.json"
    viewer = subprocess.Popen([sys.executable, "-m", "centroidal_lpg.view", str(bag), "--port", str(port),
                               "--status-file", str(status_file), "--paused", "--duration", "150"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _wait_for(status_file, "ready", 60.0, viewer)
        with HeadlessPage(800, 600) as page:
            # The page reports its camera once the scene is up.
            page.open(f"http://127.0.0.1:{port}", lambda: _status(status_file).get("camera_updates", 0) >= 1,
                      timeout_s=90.0, settle_s=3.0)
            screenshot = page.screenshot(tmp_path / "page.png")
        return np.asarray(Image.open(screenshot).convert("RGB")), _status(status_file)
    finally:
        viewer.terminate()
        try:
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            viewer.kill()


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (make browser-deps installs it as root)")
def test_viewer_page_connects_and_draws_the_robot(tmp_path):
    bag, _, _, _ = write_test_bag(tmp_path / "run", "flat_walk", 1.0)
    image, status = _render_with_viewer(bag, tmp_path)
    assert status["clients"] >= 1 and status["camera_updates"] >= 1
    assert status["mesh_source"] == "markers/robot" and status["meshes"] >= 40
    assert image.shape == (600, 800, 3)
    assert image.std() > 10.0, "uniform screenshot: nothing rendered"
    # TALOS is black and grey on a white page. Text and grid lines are thin:
    # erosion by a 5x5 square removes them and keeps the robot's solid
    # regions (seen: > 3000 pixels with the robot, 0 for the same page
    # served from a bag without robot meshes).
    from scipy import ndimage

    solid_dark = ndimage.binary_erosion(image.max(axis=2) < 150, structure=np.ones((5, 5)))
    assert solid_dark.sum() > 500, f"{solid_dark.sum()} solid dark pixels: no robot on the page"
