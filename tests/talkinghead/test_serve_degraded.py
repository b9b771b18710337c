"""The service shows a degraded loop (issue 19 item 8a): ``GET /status`` and ``WS /live``
say so while a third of the servos' replies are lost, and stop saying so once the bus
recovers.

The unit test drives :class:`LoopHealth` on made-up counts and its own clock. The end to end
test runs the real ``talkinghead serve`` in a subprocess against the simulator in this
process on a real pty, whose servos start and stop dropping 30 % of their replies; it waits
on states, never on how fast the machine is.
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from websockets.sync.client import connect

from talkinghead.serve.telemetry import MIN_REPLIES, LoopHealth
from tests.talkinghead.serve_harness import get, recording_sim, serve, wait_until


def _totals(answered: int, no_reply: int, corrupt: int = 0) -> dict[str, int]:
    return {"answered": answered, "no_reply": no_reply, "corrupt": corrupt}


def test_loop_health_over_its_window() -> None:
    health = LoopHealth(window_s=2.0)
    assert health.snapshot(0.0)["degraded"] is False  # nothing played yet
    # The first call sets where the counts start (setup's replies are not the loop's).
    health.frame(0.0, _totals(40, 3), 0, 0, 0)
    # 50 frames a second, 6 replies a frame, none lost: healthy.
    answered, lost = 40, 3
    t = 0.0
    for _ in range(100):
        t += 0.02
        answered += 6
        health.frame(t, _totals(answered, lost), 1, 0, 0)
    healthy = health.snapshot(t)
    assert not healthy["degraded"] and healthy["read_failure_rate"] == 0.0
    assert healthy["frames_sent"] == 100 and healthy["replies_expected"] == 600
    # Then one reply in three lost (and three reads a frame deferred, cumulative as the
    # bus counts them): degraded, at the rate of the window's counts.
    deferred = 0
    for _ in range(100):
        t += 0.02
        answered += 4
        lost += 2
        deferred += 3
        health.frame(t, _totals(answered, lost), 1, 0, deferred)
    bad = health.snapshot(t)
    assert bad["degraded"] and bad["read_failure_rate"] == pytest.approx(1 / 3, abs=0.01)
    assert bad["reads_deferred"] == 3 * 100 and bad["degraded_since"] is not None
    # The bus recovers: degraded until the lossy frames have left the window, then clear.
    for _ in range(50):
        t += 0.02
        answered += 6
        health.frame(t, _totals(answered, lost), 1, 0, deferred)
    assert health.snapshot(t)["degraded"]
    for _ in range(60):
        t += 0.02
        answered += 6
        health.frame(t, _totals(answered, lost), 1, 0, deferred)
    cleared = health.snapshot(t)
    assert not cleared["degraded"] and cleared["degraded_since"] is None
    assert cleared["replies_failed"] == 0


def test_skipped_frames_degrade_and_too_few_replies_do_not() -> None:
    health = LoopHealth(window_s=1.0, skip_rate=0.05)
    for k in range(20):  # one frame in five skipped: 20 %
        health.frame(0.05 * k, _totals(6 * k, 0), 1, 1 if k % 4 == 0 else 0, 0)
    assert health.snapshot(0.95)["degraded"]
    assert health.snapshot(0.95)["frames_skipped"] == 5
    few = LoopHealth()  # a poll that lost 2 of 3 replies is not yet a failure rate
    few.frame(0.0, _totals(0, 0), 0, 0, 0)
    few.frame(0.1, _totals(1, 2), 0, 0, 0)
    assert few.snapshot(0.1)["replies_expected"] < MIN_REPLIES
    assert not few.snapshot(0.1)["degraded"]
    # Nothing at all for longer than the window: the old counts are gone.
    assert LoopHealth(window_s=1.0).snapshot(100.0)["degraded"] is False
    health.frame(1.0, _totals(200, 0), 1, 0, 0)
    assert health.snapshot(5.0)["frames_sent"] == 0


def _set_drop(server: object, drop: float) -> None:
    for servo in server.servos.values():  # type: ignore[attr-defined]
        with servo.lock:
            servo.set_faults(dataclasses.replace(servo.faults, drop=drop))


@pytest.mark.slow
def test_status_and_live_show_a_degraded_loop_while_it_lasts() -> None:
    with recording_sim() as (server, _recorder), serve("--bus", server.path, "--idle", "on") as svc:
        status = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["state"] == "idle" and s, 30, "idle"
        )
        # A clean bus while the head idles: once a window of frames has read back (a read
        # the warming machine was too slow for has left it), nothing is degraded.
        clean = wait_until(
            lambda: (
                (s := get(f"{svc.url}/status"))["loop"]["frames_sent"] > 20
                and not s["loop"]["degraded"]
                and s
            ),
            30,
            "a clean window",
        )
        assert clean["bus"]["degraded"] is False and clean["loop"]["replies_expected"] > 0
        assert status["bus"]["connected"] is True
        _set_drop(server, 0.3)
        # Degraded as soon as the window's failures pass 5 %; the rate climbs toward the
        # 30 % dropped as the window fills with lossy frames.
        degraded = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["loop"]["read_failure_rate"] > 0.15 and s,
            30,
            "a lossy window",
        )
        loop = degraded["loop"]
        assert loop["degraded"] is True and loop["degraded_since"] is not None
        assert degraded["bus"]["degraded"] is True and degraded["bus"]["connected"] is True
        assert degraded["state"] == "idle" and loop["replies_failed"] > 0
        # /live frames carry it too, as the browser twin shows it.
        ws_url = svc.url.replace("http://", "ws://") + "/live"
        with connect(ws_url, open_timeout=10) as ws:
            ws.recv(timeout=10)  # hello
            frame = wait_until(
                lambda: (m := json.loads(ws.recv(timeout=10)))["type"] == "frame" and m,
                30,
                "a frame",
                poll=0.0,
            )
            assert frame["loop"]["degraded"] is True
        # The bus recovers: the window empties of losses and the flag clears.
        _set_drop(server, 0.0)
        healthy = wait_until(
            lambda: not (s := get(f"{svc.url}/status"))["loop"]["degraded"] and s, 30, "clear"
        )
        assert healthy["bus"]["degraded"] is False
        assert healthy["loop"]["degraded_since"] is None
