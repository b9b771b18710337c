"""Recovery of lost servos (controller/recovery.py), against the simulator's fault injection
through the real dynamixel-sdk, in both protocols (the default X-series head and the shipped
AX head), on the simulator's own clock (``tests/harness/sim_time.py``): the fault schedule
(``silent_at``, ``stall_at``: seconds after the simulator starts) and the player share one
clock, so how long ``say`` takes to start, or a machine that stalls, changes nothing.

- A servo silenced for 2 s mid-utterance (``silent_at`` / ``silent_for``) is lost, pinged
  again, rejoins and finishes the utterance; its goals resume from its measured position
  within the rate limit; every reply it owed counts once on both sides.
- A jammed horn (``stall_at`` / ``stall_for``) trips an overload; with
  ``on_hardware_error = "reboot"`` it is rebooted (2.0 REBOOT, 1.0 Torque Limit written
  back) after the cool-down and rejoins; without it, it stays lost and limp.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller.config import default_head_path, load_head
from synthesis.types import Trajectory
from talkinghead.stages.say import SayOptions, SayResult
from tests.harness.sim_time import say_on_sim_time

pytestmark = pytest.mark.slow

HEADS = {
    "x-series": default_head_path(),
    "ax": Path(__file__).resolve().parents[2] / "controller" / "heads" / "ax12-mouth.toml",
}
SECONDS = 6.0


def _head(tmp_path: Path, which: str, bus_lines: str, sim: str) -> Path:
    text = HEADS[which].read_text(encoding="utf-8")
    # Drop the shipped recovery settings, put the test's in.
    keep = [
        line
        for line in text.splitlines()
        if not line.startswith(("on_hardware_error", "reboot_cooldown_s", "rejoin_interval_s"))
    ]
    text = "\n".join(keep).replace("[bus]\n", "[bus]\n" + bus_lines + "\n", 1)
    path = tmp_path / f"{which}.toml"
    path.write_text(text + "\n" + sim, encoding="utf-8")
    return path


def _csv(tmp_path: Path, kind: str) -> Path:
    t = np.arange(0.0, SECONDS + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    if kind == "wave":  # the jaw opens and closes at 1.5 Hz
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
    else:  # the jaw opens at 1.2 s and is held open until 5 s: a jam there overloads it
        values[:, 3] = np.clip((t - 1.2) / 0.3, 0.0, 1.0) * (t < 5.0)
    path = tmp_path / f"{kind}.csv"
    Trajectory(t, values).to_csv(path)
    return path


def _say(head: Path, csv: Path) -> tuple[SayResult, dict[str, Any]]:
    return say_on_sim_time(SayOptions(trajectory=csv, head=head), seed=7)


def _events(result: SayResult, servo: str) -> list[dict[str, Any]]:
    return [e for e in result.report["faults"]["events"] if e["servo"] == servo]


def _resumes_without_a_jump(result: SayResult, head: Path, servo: str) -> None:
    """Goals sent after the rejoin move at most one rate step a frame, starting within one
    step of where the servo was measured when it rejoined."""
    config = load_head(head)
    index = config.names.index(servo)
    cfg = config.servo(servo)
    rec = result.recording
    assert rec is not None
    goals, measured = rec.array("goals")[:, index], rec.array("measured")[:, index]
    # It was lost for a while: the longest stretch of frames without its reading. (A frame
    # whose reads ran out of its time, on a loaded machine, defers a servo to the next
    # one: a single frame without a reading now and then.)
    unread = np.concatenate([[0], np.isnan(measured).astype(np.int8), [0]])
    starts, ends = np.flatnonzero(np.diff(unread) == 1), np.flatnonzero(np.diff(unread) == -1)
    assert starts.size > 0
    longest = int(np.argmax(ends - starts))
    assert ends[longest] - starts[longest] >= config.bus.lost_after
    back = int(ends[longest])  # the first frame read after it
    assert back < len(goals) - 20  # it rejoined well before the end
    step = cfg.velocity_limit * config.bus.period + 1.0
    rejoined = [e for e in _events(result, servo) if e["kind"] == "servo_rejoined"]
    at = float(str(rejoined[-1]["message"]).rsplit("from ", 1)[1].split()[0])
    times = rec.array("times")
    # Within one step of the measured position (two, if the player skipped the frame before).
    frames = round((times[back] - times[back - 1]) / config.bus.period)
    assert abs(goals[back] - at) <= frames * step, (goals[back], at)
    # Then at most the rate limit over each frame's time (a skipped frame: twice the time).
    allowed = cfg.velocity_limit * np.diff(times[back:]) + 1.0
    assert np.all(np.abs(np.diff(goals[back:])) <= allowed + 1e-6)
    # It answered to the end of the utterance (all but the odd deferred frame).
    assert np.mean(np.isfinite(measured[back:])) >= 0.9


@pytest.mark.parametrize("which", sorted(HEADS))
def test_a_servo_silent_for_2_s_mid_utterance_rejoins_and_finishes(
    tmp_path: Path, which: str
) -> None:
    head = _head(
        tmp_path,
        which,
        "rejoin_interval_s = 0.25",
        "[sim.servos.jaw]\nsilent_at = 1.5\nsilent_for = 2.0\n",
    )
    result, stats = _say(head, _csv(tmp_path, "wave"))
    assert result.error is None, result.error
    counts = result.report["faults"]["counts"]
    assert counts["servo_lost"] == 1 and counts["servo_rejoined"] == 1
    kinds = [e["kind"] for e in _events(result, "jaw")]
    assert kinds.index("servo_lost") < kinds.index("servo_rejoined")
    times = [e["t"] for e in _events(result, "jaw")]
    assert all(isinstance(t, float) for t in times) and times == sorted(times)
    lost_at = next(e["t"] for e in _events(result, "jaw") if e["kind"] == "servo_lost")
    back_at = next(e["t"] for e in _events(result, "jaw") if e["kind"] == "servo_rejoined")
    # Silent 2 s; lost after 3 failed frames, found again within one ping interval of the
    # silence's end.
    assert 1.0 <= back_at - lost_at <= 2.0 + 0.25 + 0.5, back_at - lost_at
    # Every reply the silent servo owed (frames, retries, the pings) counts once each side.
    jaw = stats["servos"]["1"]
    replies = result.report["faults"]["replies"]
    late = replies["late_max"]
    mine = replies["by_servo"]["jaw"]
    # At least: the reads of the lost_after frames that lose it, and a ping each 0.25 s of
    # the rest of the 2 s (reads are not retried past their frame's end).
    assert jaw["faults"]["silenced"] >= 3 + 6
    assert mine["no_reply"] - late <= jaw["faults"]["silenced"] <= mine["no_reply"]
    assert sum(mine.values()) == jaw["replies_expected"]
    assert result.report["faults"]["lost_servos"] == []
    recovery = result.report["faults"]["recovery"]
    assert recovery["rejoined"] == {"jaw": 1}
    assert [e["kind"] for e in recovery["events"]] == ["servo_lost", "servo_rejoined"]
    _resumes_without_a_jump(result, head, "jaw")


@pytest.mark.parametrize("which", sorted(HEADS))
def test_an_overload_with_reboot_allowed_is_rebooted_and_rejoins(
    tmp_path: Path, which: str
) -> None:
    head = _head(
        tmp_path,
        which,
        'on_hardware_error = "reboot"\nreboot_cooldown_s = 1.0',
        "[sim.servos.jaw]\nstall_at = 1.0\nstall_for = 2.0\n",
    )
    result, stats = _say(head, _csv(tmp_path, "hold"))
    assert result.error is None, result.error
    jaw = stats["servos"]["1"]
    overloads = jaw["hardware_errors"].get("overload", 0)
    assert overloads == 1 and jaw["faults"]["stall"] == 1
    counts = result.report["faults"]["counts"]
    # One injected overload: one hardware error reported, one reboot, one rejoin.
    assert counts["hardware_error"] == overloads
    assert counts["servo_rebooted"] == overloads and counts["servo_rejoined"] == overloads
    kinds = [e["kind"] for e in _events(result, "jaw")]
    order = ["hardware_error", "reboot_scheduled", "servo_rebooted", "servo_rejoined"]
    assert [k for k in kinds if k in order] == order
    history = [e["kind"] for e in result.report["faults"]["recovery"]["events"]]
    assert history == ["hardware_error", "reboot_scheduled", "servo_lost", *order[2:]]
    events = {e["kind"]: e["t"] for e in _events(result, "jaw")}
    assert events["servo_rebooted"] - events["hardware_error"] >= 1.0  # the cool-down
    expected = "rebooted" if which == "x-series" else "torque off, torque limit written back"
    rebooted = next(e for e in _events(result, "jaw") if e["kind"] == "servo_rebooted")
    assert str(rebooted["message"]).startswith(expected)
    instructions = stats["instructions"]
    assert instructions.get("reboot", 0) == (1 if which == "x-series" else 0)
    assert jaw["hardware_error_status"] == 0  # cleared
    assert (
        sum(result.report["faults"]["replies"]["by_servo"]["jaw"].values())
        == jaw["replies_expected"]
    )
    _resumes_without_a_jump(result, head, "jaw")


@pytest.mark.parametrize("which", sorted(HEADS))
def test_without_reboot_an_overloaded_servo_is_left_limp(tmp_path: Path, which: str) -> None:
    head = _head(
        tmp_path,
        which,
        'on_hardware_error = "limp"',
        "[sim.servos.jaw]\nstall_at = 1.0\nstall_for = 2.0\n",
    )
    result, stats = _say(head, _csv(tmp_path, "hold"))
    counts = result.report["faults"]["counts"]
    assert counts["hardware_error"] == 1 and counts["servo_lost"] == 1
    assert "servo_rebooted" not in counts and "servo_rejoined" not in counts
    assert result.report["faults"]["lost_servos"] == ["jaw"]
    assert result.report["faults"]["recovery"]["waiting"]["jaw"]["due"] is None  # never
    jaw = stats["servos"]["1"]
    assert jaw["hardware_error_status"] != 0 and stats["instructions"].get("reboot", 0) == 0
