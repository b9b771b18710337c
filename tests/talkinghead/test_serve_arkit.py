"""ARKit out of the live service: ``WS /live?arkit=1`` frames carry the commanded face's 52
ARKit weights, the same as ``trajectory --arkit`` gives for the same parameter values, and
only to the clients that asked; the ``/arkit`` page drives the head exported with its ARKit
morph targets (``/arkit.glb``) from those weights alone, in a real headless Chromium: a
spoken sentence reaches the meshes' morph influences, and a sustained "a" changes the pixels
of the mouth and not the top of the view."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.sync.client import connect

from face.arkit import ARKIT_NAMES, default_arkit_map
from synthesis.types import Trajectory
from talkinghead.commands.trajectory import arkit_trajectory
from talkinghead.serve.live import NAMES, ArkitFrames, LiveHub
from tests.harness.serve import get, http, post, serve, wait_until
from tests.talkinghead.test_serve_browser import H, W, browser, region, sustained_a

pytestmark = pytest.mark.slow
__all__ = ["browser"]  # the fixture, imported for this module's tests


def test_live_weights_are_trajectory_arkits_for_the_same_values() -> None:
    rng = np.random.default_rng(7)
    values = rng.uniform(-0.3, 1.0, (20, len(NAMES)))
    values[3] = 0.0
    traj = Trajectory(np.linspace(0.0, 0.38, 20), values, NAMES)
    expected = arkit_trajectory(traj)
    assert expected.names == ARKIT_NAMES
    frames = ArkitFrames()
    got = np.array([frames.weights(row) for row in values])
    np.testing.assert_allclose(got, expected.values, atol=1e-12)
    assert np.all((got >= 0.0) & (got <= 1.0))
    assert np.all(got[3] == 0.0)  # at rest: no blendshape
    lost = values[5].copy()
    lost[NAMES.index("jaw_rotation")] = np.nan  # NaN counts as rest, as in the map
    zero = values[5].copy()
    zero[NAMES.index("jaw_rotation")] = 0.0
    np.testing.assert_array_equal(frames.weights(lost), frames.weights(zero))
    # A hand case: jaw_rotation alone at 0.5 gives half the map's jaw row (below 1, no clip).
    arkit = default_arkit_map()
    row = np.zeros(len(NAMES))
    row[NAMES.index("jaw_rotation")] = 0.5
    jaw = arkit.positive[arkit.parameters.index("jaw_rotation")]
    np.testing.assert_allclose(frames.weights(row), 0.5 * jaw, atol=1e-12)
    assert frames.weights(row)[ARKIT_NAMES.index("jawOpen")] > 0.1
    msg = frames.rounded(row)
    assert list(msg) == list(ARKIT_NAMES)
    assert msg["jawOpen"] == round(0.5 * jaw[ARKIT_NAMES.index("jawOpen")], 4)
    with pytest.raises(ValueError, match="parameter values"):
        frames.weights(np.zeros(3))


def test_the_hub_sends_the_arkit_fields_only_to_who_asked() -> None:
    async def run() -> tuple[str, str, int, int]:
        hub = LiveHub()
        plain, q1 = hub.subscribe()
        wants, q2 = hub.subscribe(arkit=True)
        counted = hub.arkit_clients
        hub.publish({"type": "frame", "t": 1.0}, {"arkit": {"jawOpen": 0.5}})
        a, b = await asyncio.wait_for(q1.get(), 5), await asyncio.wait_for(q2.get(), 5)
        hub.unsubscribe(wants)
        hub.unsubscribe(wants)  # twice: counted once
        hub.unsubscribe(plain)
        return a, b, counted, hub.arkit_clients

    a, b, counted, after = asyncio.run(run())
    assert json.loads(a) == {"type": "frame", "t": 1.0}
    assert json.loads(b) == {"type": "frame", "t": 1.0, "arkit": {"jawOpen": 0.5}}
    assert (counted, after) == (1, 0)


def test_live_frames_carry_the_commanded_faces_arkit_weights() -> None:
    frames = ArkitFrames()
    with serve("--idle", "off") as svc:
        ws_url = svc.url.replace("http://", "ws://") + "/live"
        with connect(ws_url + "?arkit=1") as wants, connect(ws_url) as plain:
            assert json.loads(wants.recv(timeout=30))["type"] == "hello"
            assert json.loads(plain.recv(timeout=30))["type"] == "hello"
            status, answer = post(f"{svc.url}/say", {"text": "Máma mele maso."})
            assert status == 202, answer
            seen: list[dict[str, Any]] = []
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not any(
                f["state"] == "speaking" and f["arkit"]["jawOpen"] > 0.1 for f in seen
            ):
                msg = json.loads(wants.recv(timeout=30))
                if msg["type"] == "frame":
                    seen.append(msg)
            others = [json.loads(plain.recv(timeout=30)) for _ in range(20)]
        with connect(ws_url + "?arkit=yes") as bad:
            msg = json.loads(bad.recv(timeout=30))
            assert msg["type"] == "error" and "use 1 or 0" in msg["error"]
    assert any(f["state"] == "speaking" and f["arkit"]["jawOpen"] > 0.1 for f in seen)
    for f in seen:
        assert list(f["arkit"]) == list(ARKIT_NAMES)
        assert all(0.0 <= v <= 1.0 for v in f["arkit"].values())
        # From the frame's own (rounded) commanded values, within the rounding's reach.
        cmd = np.array([np.nan if f["commanded"][n] is None else f["commanded"][n] for n in NAMES])
        np.testing.assert_allclose(
            [f["arkit"][n] for n in ARKIT_NAMES], frames.weights(cmd), atol=2e-3
        )
    assert all("arkit" not in m for m in others if m["type"] == "frame")


def test_the_arkit_page_drives_the_exported_head(browser: Any, tmp_path: Path) -> None:
    from PIL import Image

    with serve("--idle", "off") as svc:
        status, _, headers = http(f"{svc.url}/arkit")
        assert status == 200 and headers["content-type"].startswith("text/html")
        page = browser(f"{svc.url}/arkit")
        wait_until(lambda: page.js("window.arkit && window.arkit.ready"), 120, "the head to load")
        assert page.js("window.arkit.error") is None
        time.sleep(1.5)  # idle off: no frames yet, every weight at its rest of 0
        assert page.js("window.arkit.peak") == 0
        rest = page.screenshot()
        mouth = page.js("window.arkit.mouthRect()")
        assert mouth is not None and mouth["width"] > 10
        # A sentence: its ARKit frames reach the meshes' morph target influences.
        job = post(f"{svc.url}/say", {"text": "Máma mele maso."})[1]["id"]
        wait_until(lambda: page.js("window.arkit.peak") > 0.1, 60, "jawOpen applied")
        wait_until(lambda: get(f"{svc.url}/utterances/{job}")["state"] == "done", 60, "done")
        # One evaluation reads both counts: a frame may land between two separate reads.
        counts = page.js("[window.arkit.arkitFrames, window.arkit.frames]")
        assert counts[0] == counts[1] > 0, counts
        # A sustained "a": the mouth region's pixels change, the top of the view does not.
        post(f"{svc.url}/say", {"trajectory": sustained_a()})
        wait_until(lambda: page.js("window.arkit.applied.jawOpen") > 0.2, 30, "the jaw open")
        time.sleep(1.0)
        during = page.screenshot()
        applied = page.js("window.arkit.applied")
        assert set(applied) == set(ARKIT_NAMES) - {"tongueOut"}  # tongueOut is the tongue's
        for name, image in (("rest", rest), ("during_a", during)):
            Image.fromarray(image.astype(np.uint8)).save(tmp_path / f"arkit_{name}.png")
        assert rest.shape == during.shape == (H, W, 3)
        diff = np.abs(region(during, mouth) - region(rest, mouth)).mean()
        # Measured 4.7 (grey levels, mean over the padded region): the Face Units open the
        # lips about 60 % of the project's own shapes (face/arkit.py's residual) and the
        # teeth's hinge stays at rest, so less than the twin page's 8; the top's bound is 1.
        assert diff > 2.5, diff
        top = np.abs(during[: H // 10, : W - 300] - rest[: H // 10, : W - 300]).mean()
        assert top < 1.0, top
