"""What reaches the servos while the service runs: barge-in, idle, bus faults.

The simulator runs in the test process on a real pty and records every Goal Position its
servos receive (device side, machine monotonic clock); the real ``talkinghead serve`` in a
subprocess drives it with dynamixel-sdk over that pty, as it would a USB adapter.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.sync.client import connect

from controller.config import load_head
from controller.mapping import ServoMap
from sim import BusFaults
from talkinghead.commands.sim_setup import server_for_head
from tests.talkinghead.serve_harness import (
    GoalRecorder,
    frames_spanned,
    get,
    post,
    recording_sim,
    serve,
    wait_report,
    wait_until,
)

pytestmark = pytest.mark.slow

HEAD = load_head()
PERIOD = HEAD.bus.period
BUS_ALLOWANCE_S = 0.010  # one frame's sync write + sync read on a pty, with room for a busy CPU
VMAX = {s.id: s.velocity_limit for s in HEAD.servos}
JAW = HEAD.servo("jaw")


def wobble_csv(seconds: float = 4.0) -> str:
    """A jaw swinging at 2 Hz between 0.1 and 0.9 (lips following), ``seconds`` long."""
    t = np.arange(0.0, seconds, 0.01)
    jaw = 0.5 + 0.4 * np.sin(2 * np.pi * 2.0 * t)
    rows = ["t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"]
    rows += [f"{a:.3f},{0.6 * j:.4f},0,0.1,{j:.4f}" for a, j in zip(t, jaw, strict=True)]
    return "\n".join(rows) + "\n"


def frames(recorder: GoalRecorder, since: float, until: float = np.inf) -> tuple[np.ndarray, ...]:
    """Per-frame goals of every servo (n, m) in head order, and the frame times (n,)."""
    series = [recorder.series(s.id, since) for s in HEAD.servos]
    n = min(len(t) for t, _ in series)
    times = series[0][0][:n]
    keep = times <= until
    goals = np.stack([g[:n] for _, g in series], axis=1)[keep]
    return times[keep], goals


def assert_rate_limited(times: np.ndarray, goals: np.ndarray) -> None:
    # Over the frames each step spans (a skipped frame lets the next move two frames'
    # worth, as the limiter allows: harness.frames_spanned).
    vmax = np.array([s.velocity_limit for s in HEAD.servos])
    steps = np.abs(np.diff(goals, axis=0))
    spans = frames_spanned(times, PERIOD)
    assert np.all(steps <= vmax * PERIOD * spans + 1.0), (steps / spans).max(axis=0)
    low = np.array([s.min for s in HEAD.servos])
    high = np.array([s.max for s in HEAD.servos])
    assert np.all((goals >= low) & (goals <= high))


def test_barge_in_stops_within_a_frame_and_rests_through_the_limiter() -> None:
    with recording_sim() as (server, rec), serve("--bus", server.path, "--idle", "off") as svc:
        job = post(f"{svc.url}/say", {"trajectory": wobble_csv()})[1]["id"]
        queued = post(f"{svc.url}/say", {"text": "Tohle už nezazní."})[1]["id"]
        wait_until(lambda: get(f"{svc.url}/status")["current"] == job, 30, "speaking")
        time.sleep(1.2)
        t_stop = time.monotonic()
        code, answer = post(f"{svc.url}/stop")
        assert code == 200 and answer == {"stopped": job, "cleared": [queued]}
        report = wait_report(svc.url, job)
        assert report["state"] == "stopped"
        assert wait_report(svc.url, queued)["state"] == "cancelled"
        # the service's own account: the last frame of the utterance went out at most one
        # servo period (plus the bus work of that frame) after the stop arrived
        stop = report["stop"]
        assert stop["last_frame_s"] - stop["requested_s"] <= PERIOD + BUS_ALLOWANCE_S
        assert report["frames"]["sent"] >= 40  # it really was mid-utterance
        time.sleep(2.5)
        status = get(f"{svc.url}/status")
    assert status["state"] == "idle" and status["queue"] == [] and status["current"] is None
    # the wire: after the stop (and the braking the acceleration limit needs) the jaw only
    # closes, monotonically, to rest; the utterance would have swung it open again
    times, goals = frames(rec, t_stop - 0.5)
    assert_rate_limited(times, goals)
    j = HEAD.names.index("jaw")
    braking = JAW.velocity_limit / JAW.acceleration_limit + 2 * PERIOD
    after = times > t_stop + PERIOD + BUS_ALLOWANCE_S + braking
    closing = np.diff(goals[after, j])
    assert np.all(closing <= 0), closing
    assert np.all(goals[-1] == [s.neutral for s in HEAD.servos])  # rest reached
    before = (times > t_stop - 0.5) & (times < t_stop)
    assert np.ptp(goals[before, j]) > 50  # and before the stop it was swinging


def test_idle_breathes_with_lips_closed_and_hands_over_to_speech() -> None:
    # Unplanned speech, whose first steps are the limiter's: the hand-over bound below is
    # theirs. A planned hand-over (the default) is tested in test_serve_plan.py.
    with (
        recording_sim() as (server, rec),
        serve("--bus", server.path, "--idle", "on", "--plan", "off") as svc,
    ):
        t0 = time.monotonic()
        time.sleep(10.5)
        t_say = time.monotonic()
        job = post(f"{svc.url}/say", {"text": "Máma."})[1]["id"]
        report = wait_report(svc.url, job)
        time.sleep(0.5)
    times, goals = frames(rec, t0 + 0.5, t_say)
    assert times[-1] - times[0] > 9.5 and len(times) > 0.8 * 9.5 / PERIOD  # frames all along
    assert_rate_limited(times, goals)
    j = HEAD.names.index("jaw")
    for start in np.arange(times[0], times[-1] - 2.0, 2.0):  # the jaw never freezes for 2 s
        window = goals[(times >= start) & (times < start + 2.0), j]
        assert np.ptp(window) >= 3, start
    assert np.ptp(goals[:, j]) <= HEAD.idle.jaw * (JAW.max - JAW.neutral) + 2  # small
    # lips closed: lip_opening from the goals through the inverse map stays at 0
    params = ServoMap(HEAD.servos).inverse(goals, np.zeros((len(goals), 4)))
    lip = HEAD.names.index("lower_lip")
    tick = 1.0 / (HEAD.servos[lip].max - HEAD.servos[lip].neutral)
    assert np.max(np.abs(params[:, 0])) <= 2.0 * tick + 0.6 * tick, np.max(np.abs(params[:, 0]))
    # hand-over: the first speech frame keeps a period's distance and steps no further
    # than the breathing amplitude plus speech's own steps
    all_t, all_g = frames(rec, t0)
    # the first speech frame left ttfm after the request (client and wire share the clock)
    k = int(np.searchsorted(all_t, t_say + report["time_to_first_motion_s"] - 0.003))
    speech_steps = np.abs(np.diff(all_g[k : k + 10], axis=0)).max(axis=0)
    handover = np.abs(all_g[k] - all_g[k - 1])
    amp = HEAD.idle.jaw * (JAW.max - JAW.neutral) + 2
    assert np.all(handover <= speech_steps + amp), (handover, speech_steps)
    # a period after the last idle frame: sent a period apart; the simulator stamps a goal
    # when it handles it, later by as much as the machine's load delays it, which the idle
    # frames just before show (their own gaps from their slots)
    idle_gaps = np.diff(all_t[max(0, k - 100) : k])
    receipt_jitter = np.max(np.abs(idle_gaps - np.round(idle_gaps / PERIOD) * PERIOD))
    assert all_t[k] - all_t[k - 1] >= PERIOD - max(0.003, receipt_jitter)
    assert report["state"] == "done"


def test_unplugged_bus_is_reported_and_the_service_reconnects(tmp_path: Path) -> None:
    link = tmp_path / "ttyHEAD"  # like /dev/serial/by-id/...: the same name after a replug
    messages: list[dict] = []
    with recording_sim() as (first, _):
        os.symlink(first.path, link)
        with serve("--bus", str(link), "--idle", "on") as svc:
            # the simulator's unplug fault, due one second from now (the pty closes)
            bus = first.bus
            at = bus.clock.now() - bus.started_at + 1.0
            bus.faults = dataclasses.replace(bus.faults, bus=BusFaults(unplug_at=at))
            stack = contextlib.ExitStack()
            ws = stack.enter_context(
                connect(svc.url.replace("http://", "ws://") + "/live", open_timeout=10)
            )

            def listen() -> None:
                try:
                    while True:
                        messages.append(json.loads(ws.recv(timeout=30)))
                except Exception:
                    return

            threading.Thread(target=listen, daemon=True).start()
            status = wait_until(
                lambda: (s := get(f"{svc.url}/status"))["state"] == "fault" and s, 15, "fault"
            )
            assert status["bus"]["connected"] is False
            error = status["bus"]["error"]
            assert "went away" in error or "Disconnected" in error or "PortGone" in error
            assert status["bus"]["exit_action"].startswith("hold not possible: the port is gone")
            # HTTP keeps answering, and says why it cannot speak now
            code, answer = post(f"{svc.url}/say", {"text": "Ahoj."})
            assert code == 503 and "reconnects" in answer["error"]
            assert get(f"{svc.url}/status")["state"] == "fault"
            # the port comes back: a new pty under the same name
            second = server_for_head(None, client_in_process=False)
            replug = GoalRecorder(second)
            second.start()
            try:
                tmp = tmp_path / "ttyHEAD.new"
                os.symlink(second.path, tmp)
                os.replace(tmp, link)
                status = wait_until(
                    lambda: (s := get(f"{svc.url}/status"))["state"] == "idle" and s, 20, "up"
                )
                assert status["bus"]["reconnects"] == 1
                report = wait_report(
                    svc.url, post(f"{svc.url}/say", {"text": "Jsem zpět."})[1]["id"]
                )
                assert report["state"] == "done"
                assert len(replug.rows) > 0  # the goals go to the new port
            finally:
                stack.close()
                second.stop()
    kinds = [(m["type"], m.get("state")) for m in messages]
    assert ("fault", None) in kinds or ("state", "fault") in kinds
    assert ("state", "idle") in kinds[kinds.index(("state", "fault")) :]
