"""Ctrl-C at any instant of a sentence ends with every servo at neutral (issue 19 item 1).

End to end, as a user runs it: ``talkinghead say`` in its own process with its in-process
simulator (real dynamixel-sdk on the simulator's pty), SIGINT sent from outside at 8
instants after playback started, on the default X-series head and on the AX head. The
planner's ramp to neutral used to run away (its fallback braked the wrong way) and left the
jaw at its range end. What is asserted holds at any machine speed: exit status 130, the
exit action ``neutral`` (reached: no "not reached in time"), and each servo's final Present
Position in the simulator's own statistics within 25 ticks of its neutral, torque on.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from controller.config import load_head
from tests.talkinghead.edge_harness import (
    AX_HEAD,
    LONG_TEXT,
    finish,
    say_process,
    signal_after,
    when_playing,
)

pytestmark = pytest.mark.slow

INSTANTS_S = (0.0, 0.3, 0.7, 1.2, 1.8, 2.5, 3.3, 4.2)
"""Seconds after ``playback started`` (the plan's lead-in, then speech)."""

TOLERANCE = 25  # ticks from neutral (the acceptance)


@pytest.mark.parametrize("which", ["default", "ax"])
def test_ctrl_c_at_eight_instants_ends_at_neutral(tmp_path: Path, which: str) -> None:
    head_args = [] if which == "default" else ["--head", str(AX_HEAD)]
    head = load_head(None if which == "default" else AX_HEAD)
    failures = []
    for i, delay in enumerate(INSTANTS_S):
        run = say_process(tmp_path / f"report{i}.json", LONG_TEXT, *head_args)
        when_playing(run)
        signal_after(run, signal.SIGINT, delay)
        finish(run)
        report = run.report
        assert report is not None, run.log
        if delay >= 0.3:  # it was moving when interrupted (at 0 s, perhaps not yet)
            assert report["frames"]["sent"] > 0, (delay, report["frames"])
        servos = report["sim"]["servos"]
        off = {
            s.name: servos[str(s.id)]["present_position"]
            for s in head.servos
            if abs(servos[str(s.id)]["present_position"] - s.neutral) > TOLERANCE
            or not servos[str(s.id)]["torque_enable"]
        }
        row = (delay, run.rc, report["exit"], off)
        if run.rc != 130 or report["exit"] != {"ended": "interrupted", "action": "neutral"} or off:
            failures.append(row)
    assert not failures, failures
