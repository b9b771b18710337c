"""A signal during bus setup leaves no servo worse off (issue 19 item 4).

Setup switches an X-series servo's torque off to write its position limits (EEPROM). A
SIGTERM 0, 5, 10 ms after ``say`` locked the port used to leave 1, 3 or 5 of 6 servos limp
that had torque before the run (and, with 20 ms reply jitter, a SIGTERM 1.5 s in left three).
Now whatever way setup ends, each servo it switched off gets its torque back, confirmed.

End to end: a fresh simulator of the default head for each run (its EEPROM at factory
values, so setup really writes the limits), in the test process on a real pty; the head's
torque switched on as ``talkinghead torque on`` does it (its own code path, in process);
``talkinghead say`` in its own process, SIGTERM sent 0, 5, ..., 100 ms (and up to 1 s) after
it holds the port's lock (read from ``/proc/locks``), with and without ``jitter=20ms``.
Asserted from the simulator's own registers: every servo has torque after the run.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from controller.config import load_head
from tests.harness.edge import sigterm_after_lock

pytestmark = pytest.mark.slow

HEAD = load_head()
DELAYS_MS = (*range(0, 101, 5), 200, 400, 700, 1000)
"""After the port lock: the acceptance's 0, 5, ..., 100 ms, and later ones that find a slow
setup (20 ms jitter) past its first torque-off on any machine."""


@pytest.mark.parametrize("faults", [[], ["jitter=20ms"]], ids=["plain", "jitter-20ms"])
def test_sigterm_during_setup_leaves_every_servo_its_torque(
    tmp_path: Path, jaw_csv: Callable[[float], Path], faults: list[str]
) -> None:
    csv = jaw_csv(2.0)
    failures, switched_off = [], 0
    for delay in DELAYS_MS:
        done = sigterm_after_lock(tmp_path / f"report{delay}.json", csv, delay / 1000, faults)
        rc, report, after, writes = done.run.rc, done.run.report, done.torque_after, done.writes
        limp = sorted(HEAD.servos[sid - 1].name for sid, on in after.items() if not on)
        # the runs where the signal found setup with some servo switched off: the ones
        # this is about (the later a signal, the more setup has done)
        switched_off += any(value == 0 for _, value in writes)
        confirmed = (
            report is not None and report["torque"] is not None and report["torque"]["confirmed"]
        )
        if limp or rc != 130 or not confirmed:
            failures.append((delay, rc, limp, None if report is None else report["exit"]))
    assert not failures, failures
    assert switched_off >= 1, switched_off  # setup was caught with a servo switched off


def test_a_setup_cut_short_under_connected_gives_torque_back(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # `talkinghead calibrate` brings the bus up through session.connected, with no exit
    # policy. Setup is interrupted (a KeyboardInterrupt, as Ctrl-C raises) right after it
    # switched upper_lip off, jaw and lower_lip already set up (and switched off) before it.
    from controller import servo_setup
    from talkinghead.stages.bus import connected
    from talkinghead.stages.simulator import SIM_LATENCY_MS, server_for_head

    real = servo_setup.write_position_limits

    def interrupted(bus: Any, name: str, *args: Any, **kw: Any) -> bool:
        if name == "upper_lip":
            progress = kw.get("progress") or args[-1]
            progress.switched_off = True
            bus.write_register(name, "torque_enable", 0)
            raise KeyboardInterrupt
        return bool(real(bus, name, *args, **kw))

    monkeypatch.setattr(servo_setup, "write_position_limits", interrupted)
    server = server_for_head(HEAD, client_in_process=False)
    path = server.start()
    try:
        for servo in server.servos.values():
            servo.write_field("torque_enable", 1)  # as `talkinghead torque on` leaves them
        head = HEAD.with_bus(port=path, latency_timer_ms=SIM_LATENCY_MS)
        with pytest.raises(KeyboardInterrupt), connected(head, path):
            pass
        torque = {s.name: s.torque_enabled for s in server.servos.values()}
    finally:
        server.stop()
    assert torque == dict.fromkeys(HEAD.names, True)
