"""The live service benefits from recovery: its bring-up is the same ``BusSession``, so a
servo silenced for 2 s while the head idles is lost, pinged again and rejoins, and
``GET /status`` shows each step (the real ``talkinghead serve`` in a subprocess, the
simulator in this process on a real pty)."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from controller.bus import ServoState
from talkinghead.serve.telemetry import Telemetry
from tests.harness.serve import get, recording_sim, serve, wait_until


class _Bus:
    """Stands in for the bus in a unit test of the telemetry: records the reads asked."""

    active = ("a",)

    def __init__(self) -> None:
        self.reads: list[str] = []

    def read_register(self, name: str, register: str, **_: Any) -> int:
        self.reads.append(register)
        return 70

    def read_hardware_error(self, name: str) -> list[str]:
        self.reads.append("hardware_error")
        return []


def test_telemetry_takes_the_temperature_from_a_fast_read() -> None:
    telemetry = Telemetry(["a"])
    telemetry.frame(None, {"a": ServoState(2048.0, 0.0, 0.25, temperature=33.0)}, ())
    bus = _Bus()
    for _ in range(4):
        telemetry.poll(bus)  # type: ignore[arg-type]
    entry = telemetry.snapshot()["a"]
    assert entry["temperature"] == 33.0 and entry["load"] == 0.25
    assert bus.reads == ["hardware_error"] * 4  # no register read for what the frame brings
    plain = Telemetry(["a"])  # a plain sync read brings none: polled round robin
    plain.frame(None, {"a": ServoState(2048.0, 0.0, 0.25)}, ())
    other = _Bus()
    for _ in range(4):
        plain.poll(other)  # type: ignore[arg-type]
    assert other.reads.count("present_temperature") == 2
    assert plain.snapshot()["a"]["temperature"] == 70


@pytest.mark.slow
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
        # /status shows the last 20 events; on a loaded machine late replies to the other
        # servos can push the loss out of the later window, so each event is read from the
        # snapshot that first saw it, and their times are compared.
        lost_t = [
            e["t"]
            for e in lost["faults"]["events"]
            if e["servo"] == "jaw" and e["kind"] == "servo_lost"
        ]
        back_t = [
            e["t"]
            for e in back["faults"]["events"]
            if e["servo"] == "jaw" and e["kind"] == "servo_rejoined"
        ]
        assert lost_t and back_t and lost_t[-1] < back_t[-1], (lost_t, back_t)
        assert all(e["t"] is not None for e in back["faults"]["events"])
        # It answers again: its telemetry comes back (position and load from the read-back).
        fresh = wait_until(
            lambda: (s := get(f"{svc.url}/status"))["servos"]["jaw"]["answering"] and s, 5, "jaw"
        )
        assert fresh["servos"]["jaw"]["position"] is not None
        assert server.bus.stats()["servos"]["1"]["faults"]["silenced"] > 0
