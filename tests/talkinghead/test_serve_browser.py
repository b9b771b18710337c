"""The browser twin in a real headless Chromium (Debian's package, WebGL on SwiftShader),
driven over the Chrome DevTools Protocol: the page draws the head from ``/head.glb`` and
``WS /live``; a screenshot at rest differs from one during a sustained "a" in the mouth
region (and not at the top of the view); a real mouse click on the stop button stops the
utterance through ``POST /stop``."""

from __future__ import annotations

import base64
import contextlib
import io
import json
import shutil
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.sync.client import connect

from synthesis.models import load_model
from synthesis.types import Phone, Trajectory, Utterance
from tests.harness.serve import get, post, serve, wait_report, wait_until

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    pytest.skip(
        "Debian's chromium is not installed (tools/system_deps.sh)", allow_module_level=True
    )

W, H = 1000, 600


class Page:
    """One Chromium tab over CDP: evaluate JavaScript, screenshot, click."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.n = 0

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=60))
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return dict(msg["result"])

    def js(self, expression: str) -> Any:
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result["result"].get("value")

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64)

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[Any]:
    def open_page(url: str) -> Page:
        profile = tmp_path / "profile"
        proc = subprocess.Popen(
            [
                str(CHROMIUM),
                "--headless",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                f"--window-size={W},{H}",
                "--remote-debugging-port=0",
                url,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        procs.append(proc)
        port_file = profile / "DevToolsActivePort"
        wait_until(lambda: port_file.exists() and port_file.read_text().strip(), 60, "chromium")
        port = port_file.read_text().split()[0]

        def page_target() -> str | None:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                tabs = json.load(r)
            return next((t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page"), None)

        ws = stack.enter_context(
            connect(wait_until(page_target, 30, "a page"), max_size=None, open_timeout=20)
        )
        page = Page(ws)
        page.call(
            "Emulation.setDeviceMetricsOverride",
            width=W,
            height=H,
            deviceScaleFactor=1,
            mobile=False,
        )
        return page

    procs: list[subprocess.Popen[bytes]] = []
    stack = contextlib.ExitStack()
    yield open_page
    stack.close()
    for proc in procs:
        proc.terminate()
        proc.wait(20)


def sustained_a(seconds: float = 30.0) -> str:
    """The default model's /a/ (its articulation at the centre of a long /a/), ramped in over
    0.3 s and held, as CSV."""
    phones = (Phone("sil", 0.0, 0.3), Phone("a", 0.3, 2.7), Phone("sil", 2.7, 3.0))
    model = load_model(None).trajectory(Utterance("a", "cs", phones), fps=100.0)
    target = model.at(1.5)
    assert target[0] > 0.5  # lip_opening: an open vowel
    times = np.array([0.0, 0.3, seconds - 0.3, seconds])
    values = np.outer([0.0, 1.0, 1.0, 0.0], target)
    return Trajectory(times, values, model.names).to_csv()


def region(image: np.ndarray, rect: dict[str, float], pad: float = 0.25) -> np.ndarray:
    x0 = int(rect["x"] - pad * rect["width"])
    x1 = int(rect["x"] + (1 + pad) * rect["width"])
    y0 = int(rect["y"] - pad * rect["height"])
    y1 = int(rect["y"] + (1 + pad) * rect["height"] + 0.5 * rect["width"])  # the chin drops
    return image[max(y0, 0) : y1, max(x0, 0) : x1]


def test_page_draws_the_twins_and_its_stop_button_stops(browser: Any, tmp_path: Path) -> None:
    with serve("--idle", "off") as svc:
        page = browser(f"{svc.url}/?view=both")
        wait_until(lambda: page.js("window.twin && window.twin.ready"), 120, "the head to load")
        assert page.js("window.twin.error") is None
        time.sleep(1.5)
        rest = page.screenshot()
        assert rest.shape == (H, W, 3)
        mouths = {m: page.js(f"window.twin.mouthRect('{m}')") for m in ("commanded", "measured")}
        job = post(f"{svc.url}/say", {"trajectory": sustained_a()})[1]["id"]
        wait_until(
            lambda: (
                (page.js("window.twin.last && window.twin.last.measured.jaw_rotation") or 0) > 0.3
            ),
            30,
            "the measured jaw to open",
        )
        time.sleep(1.0)
        during = page.screenshot()
        assert page.js("window.twin.state") == "speaking"
        for name, image in (("rest", rest), ("during_a", during)):
            from PIL import Image

            Image.fromarray(image.astype(np.uint8)).save(tmp_path / f"twin_{name}.png")
        for which, rect in mouths.items():
            assert rect is not None and rect["width"] > 10
            diff = np.abs(region(during, rect) - region(rest, rect)).mean()
            assert diff > 8.0, (which, diff)  # the mouth opened, on both twins
        top = np.abs(during[: H // 10, : W - 300] - rest[: H // 10, : W - 300]).mean()
        assert top < 1.0, top  # the top of the view did not change
        # the stop button: a real click at its centre
        box = page.js("JSON.stringify(document.getElementById('stop').getBoundingClientRect())")
        rect = json.loads(box)
        page.click(rect["x"] + rect["width"] / 2, rect["y"] + rect["height"] / 2)
        wait_until(lambda: page.js("window.twin.stop && window.twin.stop.status"), 10, "stop")
        assert page.js("window.twin.stop.body.stopped") == job
        assert wait_report(svc.url, job)["state"] == "stopped"
        wait_until(lambda: get(f"{svc.url}/status")["state"] == "idle", 10, "idle")
