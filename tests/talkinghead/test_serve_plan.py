"""Planned goals through the live service: the real ``talkinghead serve --plan off`` in a
subprocess over a simulated bus on a pty (real dynamixel-sdk, real espeak-ng), one request
planned (``"plan": true``) and one not, the same text. The simulator records every Goal
Position on the device side. Faked: only the audio device (none here; the WAV sink)."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from controller.config import load_head
from tests.talkinghead.serve_harness import frames_spanned, post, recording_sim, serve, wait_report
from tests.talkinghead.test_serve_motion import frames, wobble_csv

pytestmark = pytest.mark.slow

HEAD = load_head()
PERIOD = HEAD.bus.period
TEXT = "Pepa má rád bábovku, maminka mu ji peče každou neděli po obědě v malém bytě."
"""15 Czech words, 14 bilabials (the text of tests/talkinghead/test_plan_sim.py)."""


def frames_expected(report: dict) -> int:
    """Frames the player sends from its first frame (the plan's lead-in before t = 0, or
    t = 0 without one) to the last, less the ones it skipped."""
    lead = report["plan"].get("lead_in_s", 0.0)
    last = report["timelines"]["servo_s"]
    return round((last + lead) / PERIOD) + 1 - report["frames"]["skipped"]


def assert_within_rate(times: np.ndarray, goals: np.ndarray) -> None:
    """Every goal (n, m) in range, and each step within the rate limit over the frames it
    spans on the wire (a frame the player skipped lets the next one move two frames' worth,
    as the limiter allows; harness.frames_spanned)."""
    vmax = np.array([s.velocity_limit for s in HEAD.servos])
    spans = frames_spanned(times, PERIOD)
    steps = np.abs(np.diff(goals, axis=0))
    assert np.all(steps <= vmax * PERIOD * spans + 1.0), (steps / spans).max(axis=0)
    low = np.array([s.min for s in HEAD.servos])
    high = np.array([s.max for s in HEAD.servos])
    assert np.all((goals >= low) & (goals <= high))


def test_planned_utterance_is_not_clamped_where_the_unplanned_one_is() -> None:
    with (
        recording_sim() as (server, rec),
        serve("--bus", server.path, "--idle", "off", "--plan", "off") as svc,
    ):
        t_begin = time.monotonic()
        # the service's --plan off is the default of a request; "plan": true overrides it
        off = wait_report(svc.url, post(f"{svc.url}/say", {"text": TEXT})[1]["id"], 90)
        on = wait_report(svc.url, post(f"{svc.url}/say", {"text": TEXT, "plan": True})[1]["id"], 90)
        # two planned ones queued back to back: speech hands over to speech
        ids = [
            post(f"{svc.url}/say", {"text": t, "plan": True})[1]["id"] for t in ("Máma.", "Pápá.")
        ]
        pair = [wait_report(svc.url, i, 60) for i in ids]
        # a trajectory that starts with the mouth open: the plan needs a lead-in to get there
        body = {"trajectory": wobble_csv(1.0), "plan": True}
        opened = wait_report(svc.url, post(f"{svc.url}/say", body)[1]["id"], 60)
        time.sleep(0.3)
    assert off["state"] == on["state"] == "done"
    assert off["plan"] == {"mode": "off"}
    assert on["plan"]["mode"] == "on" and on["plan"]["converged"] and on["plan"]["windows"] >= 1
    # unplanned, the limiter clamps this text's fast jaw; planned, it has nothing to clamp
    # (a stalled player skips frames: the limiter then sees two frames' motion at once, and
    # only then may it touch the acceleration)
    assert off["goals_clamped"]["rate"] > 0
    assert on["goals_clamped"]["rate"] == 0
    if on["frames"]["skipped"] == 0:
        assert on["goals_clamped"]["total"] == 0
    # the same fidelity block as say --report, from the service's own recording
    closures_on = on["fidelity"]["targets_reached"]["bilabial_closure"]
    closures_off = off["fidelity"]["targets_reached"]["bilabial_closure"]
    assert closures_on["phones"] == closures_off["phones"] == 14
    # At least as many: the servos' own profile (velocity and acceleration limits, written
    # at setup) makes their lag about the unplanned lead time, so that run reaches most too.
    assert closures_on["reached"] >= closures_off["reached"]
    assert closures_on["fraction"] >= 0.9
    assert on["fidelity"]["parameters"]["jaw_rotation"]["r"] > 0.9
    # the lead-in is honoured: the servos started lead_in_s before t = 0 (the audio's start,
    # which the frame at t = 0 triggers): frames from -lead_in_s to the end went out
    assert 0.0 <= on["plan"]["lead_in_s"] <= 0.3
    assert on["frames"]["sent"] == frames_expected(on)
    assert off["frames"]["sent"] == frames_expected(off)
    assert opened["state"] == "done" and 0.1 <= opened["plan"]["lead_in_s"] <= 0.3
    assert opened["frames"]["sent"] == frames_expected(opened)
    assert opened["frames"]["skipped"] < 0.5 * opened["plan"]["lead_in_s"] / PERIOD  # sent
    assert opened["goals_clamped"]["rate"] == 0
    # its twin follows the open start from t = 0 on (the lead-in reached the first pose)
    assert opened["fidelity"]["parameters"]["jaw_rotation"]["r"] > 0.9
    for report in pair:
        assert report["state"] == "done" and report["plan"]["mode"] == "on"
        assert report["goals_clamped"]["rate"] == 0
    # on the wire: every goal of the run inside the range and the rate limit, hand-overs too
    times, goals = frames(rec, t_begin)
    assert len(times) > (off["frames"]["sent"] + on["frames"]["sent"]) * 0.9
    assert_within_rate(times, goals)


def test_planned_speech_takes_over_from_idle_and_back_within_the_limits() -> None:
    # The plan starts from the limiter's goals and velocity mid-breath: the limiter, which
    # checks every frame against the one before, has nothing to clamp at the hand-over,
    # and on the wire every step stays inside the rate limit, into speech and back to idle.
    with recording_sim() as (server, rec), serve("--bus", server.path, "--idle", "on") as svc:
        t0 = time.monotonic()
        time.sleep(3.0)  # breathing
        t_say = time.monotonic()
        report = wait_report(svc.url, post(f"{svc.url}/say", {"text": "Máma."})[1]["id"])
        time.sleep(1.5)  # and idle again
    assert report["state"] == "done" and report["plan"]["mode"] == "on"
    assert report["goals_clamped"]["rate"] == 0
    if report["frames"]["skipped"] == 0:
        assert report["goals_clamped"]["total"] == 0
    times, goals = frames(rec, t0 + 0.5)
    assert_within_rate(times, goals)
    j = HEAD.names.index("jaw")
    speech = (times > t_say) & (times < t_say + 1.0)
    assert np.ptp(goals[times < t_say, j]) >= 3  # it breathed before
    assert np.ptp(goals[speech, j]) > 50  # and then spoke
    assert times[-1] > t_say + report["timelines"]["servo_s"] + 1.0  # idle frames after


def test_serve_plan_takes_on_or_off() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "serve", "--plan", "maybe"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "--plan" in proc.stderr and "Traceback" not in proc.stderr


def test_a_failing_plan_fails_its_utterance_and_the_service_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A bug in the motion thread (here: the planner raising) brings the head up again; the
    # utterance it was starting must be reported failed, not left "speaking" for ever.
    # In process, so that the planner can be broken; the simulator on its pty, as ever.
    from controller.goalplan import GoalPlan
    from talkinghead.serve.requests import SayRequest
    from talkinghead.serve.service import HeadService, ServiceOptions

    def broken(self: GoalPlan, *args: object, **kwargs: object) -> None:
        raise RuntimeError("planner bug")

    service = HeadService(ServiceOptions(bus="sim", idle=False, reconnect_s=0.1))
    service.start()
    try:
        monkeypatch.setattr(GoalPlan, "start", broken)
        job = service.say(SayRequest(text="Ahoj."))
        report = _final(service, job.id)
        assert report["state"] == "failed" and "planner bug" in report["error"]
        monkeypatch.undo()
        deadline = time.monotonic() + 30
        while service.status()["state"] != "idle" and time.monotonic() < deadline:
            time.sleep(0.05)  # the head is brought up again
        again = _final(service, service.say(SayRequest(text="Ahoj.")).id)
        assert again["state"] == "done" and again["plan"]["mode"] == "on"
        assert service.reconnects == 1
    finally:
        service.close()


def _final(service: object, job_id: str, timeout: float = 30.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        report = service.report(job_id)  # type: ignore[attr-defined]
        if report is not None and report["state"] in ("done", "failed", "stopped"):
            return dict(report)
        time.sleep(0.05)
    raise AssertionError(f"utterance {job_id} did not finish: {service.report(job_id)}")  # type: ignore[attr-defined]
