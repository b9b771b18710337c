"""Bounded rejoins (issue 19 item 7), end to end: a flapping servo stays lost past
``[bus] max_rejoins_per_minute``.

A servo silent 0.3 s of every second (a loose connector) was lost 11 times and rejoined
10 times in 11 s, with no bound. Over the simulator's pty with the real SDK: the test drives
the simulated jaw's silent window itself, one 0.3 s window a second (the sim's ``silent_at``
/ ``silent_for``, moved on every second), while ``say`` plays an 8 s trajectory on the
default head with ``max_rejoins_per_minute = 2``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from talkinghead.stages.say import SayOptions, say
from tests.harness.edge import flapping
from tests.harness.sim import server_for_head


@pytest.mark.slow
def test_a_flapping_servo_stays_lost_after_its_rejoins(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path]
) -> None:
    head = head_file(
        replace={
            "lost_after = 3": "lost_after = 2\nrejoin_interval_s = 0.1\nmax_rejoins_per_minute = 2"
        }
    )
    server = server_for_head(head, seed=3)
    path = server.start()
    try:
        with flapping(server, 1):  # the jaw silent 0.3 s of every second, from 1 s on
            result = say(SayOptions(trajectory=jaw_csv(8.0), head=head, bus=path))
    finally:
        server.stop()
    events = [e for e in result.report["faults"]["events"] if e["servo"] == "jaw"]
    kinds = [e["kind"] for e in events]
    # Lost and back twice, lost a third time: it stays lost (the windows kept coming).
    assert kinds.count("servo_rejoined") == 2, kinds
    assert kinds.count("servo_lost") == 3, kinds
    gave_up = [e for e in events if e["kind"] == "recovery_gave_up"]
    assert len(gave_up) == 1 and "max_rejoins_per_minute = 2" in gave_up[0]["message"]
    last_lost = len(kinds) - 1 - kinds[::-1].index("servo_lost")
    assert last_lost < kinds.index("recovery_gave_up")
    recovery = result.report["faults"]["recovery"]
    assert recovery["rejoined"] == {"jaw": 2} and recovery["waiting"]["jaw"]["due"] is None
    assert result.report["faults"]["lost_servos"] == ["jaw"]
    # the rest of the head played on to the end
    assert result.report["exit"]["ended"] == "finished"
