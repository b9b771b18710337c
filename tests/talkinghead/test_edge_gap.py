"""A paused controller resumes without a jump (issue 19 item 2).

``kill -STOP`` for 3 s and 5 s mid-utterance, then ``kill -CONT`` (a stalled machine: swap,
a debugger, a loaded laptop). The player used to hand the limiter the whole gap as one
frame's time, so the first goal after it jumped (the AX jaw 699 -> 513 in one frame, 30
allowed). Now a frame after a gap restarts the limiter from the measured positions.

End to end: the simulator runs in the test process on a real pty and records every Goal
Position its servos receive (device side, :class:`tests.talkinghead.serve_harness.GoalRecorder`);
``talkinghead say`` (and ``talkinghead serve``) runs in its own process, which is what gets
stopped. Asserted, at any machine speed: the first goal after the pause is within one
frame's velocity bound of the last goal before it, no goal ever moves more than the most a
frame may (``GAP_PERIODS`` periods of motion: frames skipped on a loaded machine), and the
report holds the gap, as an event and in ``frames.gaps``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from controller.config import HeadConfig, load_head
from controller.player import GAP_PERIODS
from tests.talkinghead.edge_harness import (
    AX_HEAD,
    finish,
    pause,
    say_process,
    swing_then_open,
    when_playing,
)
from tests.talkinghead.serve_harness import (
    GoalRecorder,
    get,
    post,
    recording_sim,
    serve,
    wait_report,
    wait_until,
)

pytestmark = pytest.mark.slow

HEADS = {"default": None, "ax": AX_HEAD}


def check_wire(head: HeadConfig, rec: GoalRecorder, paused_s: float, until: float = np.inf) -> None:
    """Every servo's goals (up to ``until``): the one after the pause within one frame's
    bound of the one before it; every step within the most any frame may move."""
    period = head.bus.period
    for servo in head.servos:
        times, goals = rec.series(servo.id)
        goals = goals[times <= until]
        times = times[times <= until]
        assert goals.size > 50, servo.name
        steps = np.abs(np.diff(goals))
        assert np.all(steps <= servo.velocity_limit * period * GAP_PERIODS + 1.0), servo.name
        pauses = np.flatnonzero(np.diff(times) > 0.8 * paused_s)
        assert pauses.size == 1, (servo.name, np.diff(times).max())
        j = int(pauses[0])
        bound = servo.velocity_limit * period
        assert steps[j] <= bound, (servo.name, goals[j], goals[j + 1], bound)


def check_report(report: dict, paused_s: float) -> None:
    gaps = report["frames"]["gaps"]
    assert len(gaps) == 1 and gaps[0]["seconds"] >= 0.8 * paused_s, gaps
    events = [e for e in report["faults"]["events"] if e["kind"] == "gap"]
    assert len(events) == 1 and "restarted from the measured positions" in events[0]["message"]


@pytest.mark.parametrize(("which", "paused_s"), [("default", 3.0), ("ax", 5.0)])
def test_say_stopped_and_continued_resumes_without_a_jump(
    tmp_path: Path, which: str, paused_s: float
) -> None:
    head_path = HEADS[which]
    head = load_head(head_path)
    head_args = [] if head_path is None else ["--head", str(head_path)]
    csv = swing_then_open(tmp_path / "swing.csv", paused_s + 4.0)
    report = tmp_path / "report.json"
    with recording_sim(head_path) as (server, rec):
        run = say_process(report, "--trajectory", str(csv), "--bus", server.path, *head_args)
        when_playing(run)
        time.sleep(1.0)
        pause(run.proc, paused_s)
        finish(run)
    assert run.rc == 0, run.log
    assert run.report is not None
    check_wire(head, rec, paused_s)
    check_report(run.report, paused_s)


def test_serve_stopped_and_continued_resumes_without_a_jump(tmp_path: Path) -> None:
    head = load_head()
    paused_s = 3.0
    csv = swing_then_open(tmp_path / "swing.csv", paused_s + 4.0).read_text(encoding="utf-8")
    with recording_sim() as (server, rec), serve("--bus", server.path, "--idle", "off") as svc:
        job = post(f"{svc.url}/say", {"trajectory": csv})[1]["id"]
        wait_until(lambda: get(f"{svc.url}/status")["current"] == job, 60, "speaking")
        time.sleep(1.0)
        pause(svc.proc, paused_s)
        report = wait_report(svc.url, job)
        done = time.monotonic()  # later goals are the exit's, after the service idled
    assert report["state"] == "done", report.get("error")
    check_wire(head, rec, paused_s, until=done)
    check_report(report, paused_s)
