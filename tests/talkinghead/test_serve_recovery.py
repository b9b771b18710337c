"""The live service benefits from recovery: its bring-up is the same ``HeadSession``, so a
servo silenced for 2 s while the head idles is lost, pinged again and rejoins, and
``GET /status`` shows each step (the real ``talkinghead serve`` in a subprocess, the
simulator in this process on a real pty)."""

from __future__ import annotations

import dataclasses

import pytest

from tests.talkinghead.serve_harness import get, recording_sim, serve, wait_until

pytestmark = pytest.mark.slow


def test_a_silenced_servo_rejoins_and_status_shows_it() -> None:
    with recording_sim() as (server, _recorder), serve("--bus", server.path, "--idle", "on") as svc:
        wait_until(lambda: get(f"{svc.url}/status")["state"] == "idle", 30, "idle")
        jaw = server.servos[1]
        with jaw.lock:  # silent from half a second from now, for 2 s
            start = jaw.clock.now() - jaw.epoch + 0.5
            jaw.set_faults(dataclasses.replace(jaw.faults, silent_at=start, silent_for=2.0))
        lost = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["lost_servos"] == ["jaw"] and s, 10, "lost"
        )
        assert lost["servos"]["jaw"]["lost"] is True
        assert lost["faults"]["recovery"]["waiting"]["jaw"]["kind"] == "silent"
        back = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["faults"]["counts"].get("servo_rejoined") and s,
            10,
            "rejoined",
        )
        assert back["lost_servos"] == [] and back["faults"]["recovery"]["waiting"] == {}
        assert back["faults"]["recovery"]["rejoined"] == {"jaw": 1}
        kinds = [e["kind"] for e in back["faults"]["events"] if e["servo"] == "jaw"]
        assert kinds.index("servo_lost") < kinds.index("servo_rejoined")
        assert all(e["t"] is not None for e in back["faults"]["events"])
        # It answers again: its telemetry comes back (position and load from the read-back).
        fresh = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["servos"]["jaw"]["answering"] and s, 5, "jaw"
        )
        assert fresh["servos"]["jaw"]["position"] is not None
        assert server.bus.stats()["servos"]["1"]["faults"]["silenced"] > 0
