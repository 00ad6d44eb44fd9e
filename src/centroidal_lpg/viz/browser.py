"""Headless Chromium driven over the DevTools protocol: load a page, wait
for a condition, take screenshots. Used by the PNG renderer and the
browser test (real time, so the viewer's websocket stays connected).
"""

from __future__ import annotations

import base64
import itertools
import json
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Callable

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu",
                  # No GPU here: WebGL runs on SwiftShader, which Chromium only enables when asked.
                  "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                  "--no-first-run", "--no-default-browser-check", "--disable-extensions")


def chromium_path() -> str | None:
    """Path of Debian's ``chromium`` (or ``chromium-browser``), or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


class HeadlessPage:
    """One page of a headless Chromium.

    Args:
        width: Viewport width [px].
        height: Viewport height [px].
        timeout_s: Longest wait for the browser to start [s].

    Raises:
        FileNotFoundError: Chromium is not installed.
        RuntimeError: Chromium did not start.

    Use as a context manager; the browser and its profile go away on exit.
    """

    def __init__(self, width: int = 1024, height: int = 768, timeout_s: float = 60.0) -> None:
        from websockets.sync.client import connect

        binary = chromium_path()
        if binary is None:
            raise FileNotFoundError("chromium is not installed (apt-get install chromium, or make browser-deps)")
        self._profile = tempfile.TemporaryDirectory(prefix="lpg-chromium-", ignore_cleanup_errors=True)
        self._process = subprocess.Popen(
            [binary, *CHROMIUM_FLAGS, f"--window-size={width},{height}", "--remote-debugging-port=0",
             "--remote-debugging-address=127.0.0.1", f"--user-data-dir={self._profile.name}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port = self._devtools_port(timeout_s)
        deadline = time.monotonic() + timeout_s
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as response:
                pages = [t for t in json.load(response) if t.get("type") == "page"]
            if pages or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        if not pages:
            self.close()
            raise RuntimeError("chromium started without a page")
        self._socket = connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout_s)
        self._ids = itertools.count(1)
        self.command("Page.enable")
        # --window-size counts the (invisible) window frame; fix the viewport itself.
        self.command("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                     mobile=False)

    def _devtools_port(self, timeout_s: float) -> int:
        # Chromium keeps logging to stderr (GL warnings); drain it for the
        # whole run or it blocks on a full pipe.
        found: list[int] = []
        seen: list[str] = []
        event = threading.Event()

        def drain() -> None:
            for line in self._process.stderr:
                if not found:
                    seen.append(line)
                    match = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
                    if match:
                        found.append(int(match.group(1)))
                        event.set()
            event.set()

        threading.Thread(target=drain, daemon=True).start()
        event.wait(timeout_s)
        if not found:
            self.close()
            raise RuntimeError("chromium did not start: " + "".join(seen[-5:]))
        return found[0]

    def command(self, method: str, **params) -> dict:
        """Send one DevTools command and return its result (events are skipped)."""
        message_id = next(self._ids)
        self._socket.send(json.dumps({"id": message_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self._socket.recv())
            if reply.get("id") == message_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def open(self, url: str, ready: Callable[[], bool], timeout_s: float = 60.0, settle_s: float = 2.0) -> None:
        """Navigate to ``url`` and wait until ``ready()`` holds, then ``settle_s`` more.

        Raises:
            TimeoutError: ``ready()`` still false after ``timeout_s``.
        """
        self.command("Page.navigate", url=url)
        deadline = time.monotonic() + timeout_s
        while not ready():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} not ready after {timeout_s} s")
            time.sleep(0.1)
        time.sleep(settle_s)

    def add_style(self, css: str) -> None:
        """Add a style sheet to the loaded page (e.g. to hide overlays in a render)."""
        self.command("Runtime.evaluate", expression=(
            "const style = document.createElement('style');"
            f"style.textContent = {json.dumps(css)}; document.head.appendChild(style);"))

    def screenshot(self, path: Path, stable_s: float = 60.0, tolerance: float = 0.02, repeats: int = 3,
                   interval_s: float = 1.0) -> Path:
        """Save the viewport as a PNG once it stopped changing.

        The viewer fades its scene in after loading and software WebGL draws
        slowly (a shot can take seconds while it works), so shots are taken
        every ``interval_s`` until ``repeats`` in a row differ by less than
        ``tolerance`` (mean absolute difference, 0-255 scale), for at most
        ``stable_s`` [s]; the last shot is saved either way.
        """
        import io

        import numpy as np
        from PIL import Image

        deadline = time.monotonic() + stable_s
        previous, same = None, 1
        while True:
            data = base64.b64decode(self.command("Page.captureScreenshot", format="png")["data"])
            pixels = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=float)
            unchanged = previous is not None and previous.shape == pixels.shape \
                and np.abs(pixels - previous).mean() < tolerance
            same = same + 1 if unchanged else 1
            if same >= repeats or time.monotonic() > deadline:
                break
            previous = pixels
            time.sleep(interval_s)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return path

    def close(self) -> None:
        """Stop the browser and remove its profile."""
        socket = getattr(self, "_socket", None)
        if socket is not None:
            socket.close()
        if self._process.poll() is None:
            self._process.terminate()
            try:
                self._process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._profile.cleanup()

    def __enter__(self) -> "HeadlessPage":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
