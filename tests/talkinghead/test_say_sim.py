"""``say`` end to end on the simulated bus: the sim serves a real pty, the real dynamixel-sdk
drives it; how well the servos track is measured with ``say`` on the simulator's own clock
(``tests/harness/sim_time.py``), where a busy machine cannot make frames late. Faked here: the
audio device (there is none on this machine; the WAV sink stands in for it, and the test
checks the choice is reported), and in one test the front end, which fails on the second
sentence to raise an error after the servos are torqued."""

from __future__ import annotations

import json
import re
import wave
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller.config import load_head
from synthesis.pipeline import text_to_trajectory
from talkinghead.stages.bus import ServoLimp
from talkinghead.stages.say import SayOptions, say
from tests.harness.sim_time import say_on_sim_time

pytestmark = pytest.mark.slow

SENTENCE = "Dobrý den, jak se máte?"
JAW_CORRELATION_BOUND = 0.9
"""Measured jaw position vs the synthesized jaw_rotation at the same instants. The lead time
cancels the servo lag, so no time shift is allowed; 0.96 was seen on this machine."""


def _wav_seconds(path: Path) -> float:
    with wave.open(str(path)) as w:
        return w.getnframes() / w.getframerate()


def test_servos_follow_the_synthesized_jaw() -> None:
    # On the simulator's clock: how well the horn follows is the servos' doing, not the
    # machine's (a busy one makes frames late on real time).
    result, _ = say_on_sim_time(SayOptions(text=SENTENCE, sink="wav"))
    assert result.error is None
    rec = result.recording
    assert rec is not None and rec.frames_sent > 50
    # The synthesized jaw, computed independently of the run.
    traj = text_to_trajectory(SENTENCE, "cs", fps=100)[1]
    jaw_cmd = traj.at(np.asarray(rec.times))[:, traj.names.index("jaw_rotation")]
    jaw_measured = rec.array("measured")[:, 0]
    assert np.isfinite(jaw_measured).all()  # no reply is late there
    r = np.corrcoef(jaw_measured, jaw_cmd)[0, 1]
    assert r > JAW_CORRELATION_BOUND, r
    assert result.report["tracking"]["servos"]["jaw"]["rms"] < 60  # ticks, of a 512 range


def test_say_on_the_simulators_pty_plays_safely_and_reports(tmp_path: Path) -> None:
    report_path, wav = tmp_path / "r.json", tmp_path / "a.wav"
    result = say(SayOptions(text=SENTENCE, report=report_path, audio=wav))
    assert result.error is None
    rec = result.recording
    assert rec is not None and rec.frames_sent > 10
    utt = text_to_trajectory(SENTENCE, "cs", fps=100)[0]

    head = load_head()
    goals = rec.array("goals")
    low = np.array([s.min for s in head.servos])
    high = np.array([s.max for s in head.servos])
    vmax = np.array([s.velocity_limit for s in head.servos])
    assert np.all((goals >= low) & (goals <= high))
    # At most velocity_limit x dt between two frames sent; dt is more than one period where
    # the player skipped frames (a loaded machine).
    dt = np.diff(np.asarray(rec.times))[:, None]
    assert np.all(np.abs(np.diff(goals, axis=0)) <= vmax * dt + 1e-6)

    report = json.loads(report_path.read_text(encoding="utf-8"))
    frame = head.bus.period
    # audio, servo timelines agree within one frame; the WAV is the audio timeline
    assert abs(_wav_seconds(wav) - utt.duration) <= frame
    assert abs(report["timelines"]["servo_s"] - _wav_seconds(wav)) <= frame
    assert abs(report["audio_duration_s"] - _wav_seconds(wav)) < 1e-3
    assert report["frames"]["sent"] == rec.frames_sent
    assert report["audio_sink"]["kind"] == "wav"
    assert (
        "PortAudio" in report["audio_sink"]["reason"] or "device" in report["audio_sink"]["reason"]
    )
    assert [p[0] for p in report["phones"]] == list(utt.symbols)
    assert report["time_to_first_motion_s"] > 0
    for key in ("p50", "p99", "max"):
        assert report["jitter_ms"][key] >= 0
    assert set(report["tracking"]["servos"]) == set(head.names)
    assert report["exit"] == {"ended": "finished", "action": "neutral"}
    # on_exit = "neutral": the sim's servos end at neutral with torque still on
    for servo in head.servos:
        sim_servo = report["sim"]["servos"][str(servo.id)]
        assert sim_servo["torque_enable"] == 1
        assert abs(sim_servo["present_position"] - servo.neutral) <= 3
    assert report["bus"]["limits_written"] == list(head.names)  # fresh sim: all written
    # the sim saw the Min/Max Position Limit writes: its registers hold the calibrated range
    assert report["sim"]["instructions"]["write"] > 0


def test_unresponsive_servo_the_others_finish(
    head_file: Callable[..., Path], tmp_path: Path
) -> None:
    # upper_lip (ID 3) goes silent after 60 packets: mid-utterance. On the simulator's clock,
    # where the timeouts it costs every frame make no frame late (on real time, a busy
    # machine then skips frames, the last one among them).
    head = head_file("[sim.servos.upper_lip]\nstop_after = 60\n")
    options = SayOptions(text=SENTENCE, head=head, report=tmp_path / "r.json", sink="wav")
    result, stats = say_on_sim_time(options)
    # The others finished; the silent one's torque cannot be confirmed, and the run says so.
    from controller.exit_policy import TorqueUnconfirmed

    assert isinstance(result.error, TorqueUnconfirmed), result.error
    report = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert report["torque"]["unconfirmed"] == ["upper_lip"]
    assert report["faults"]["lost_servos"] == ["upper_lip"]
    assert report["faults"]["counts"]["servo_lost"] == 1
    assert report["faults"]["counts"].get("timeout", 0) >= 3
    assert stats["faults"]["silenced"] > 0
    rec = result.recording
    assert rec is not None
    measured = rec.array("measured")
    # every other servo answered to the last frame, which is at the end of the audio
    others = [i for i, n in enumerate(rec.names) if n != "upper_lip"]
    assert np.all(np.isfinite(measured[-10:, others]))
    assert np.isnan(measured[-1, rec.names.index("upper_lip")])
    assert abs(rec.times[-1] - report["audio_duration_s"]) <= 0.02
    jaw_answers = int(np.isfinite(measured[:, rec.names.index("jaw")]).sum())
    assert report["tracking"]["servos"]["jaw"]["frames"] == jaw_answers
    assert jaw_answers >= 0.95 * rec.frames_sent  # the jaw answered to the end
    assert report["exit"]["ended"] == "finished"


def test_unplugged_bus_clean_error_and_report(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path], tmp_path: Path
) -> None:
    head = head_file("[sim.faults]\nunplug_at = 1.0\n")
    report_path = tmp_path / "r.json"
    result = say(SayOptions(trajectory=jaw_csv(4.0), head=head, report=report_path))
    from controller.bus import BusDisconnected

    assert isinstance(result.error, BusDisconnected)
    report = json.loads(report_path.read_text(encoding="utf-8"))
    assert report["error"].startswith("PortGone")  # the OS said so: nothing more was tried
    assert report["exit"]["ended"] == "bus_fault"
    assert report["torque"]["port_gone"] is True
    assert 0 < report["frames"]["sent"] < 4.0 * 50
    assert report["sim"]["unplugged"] is True


def test_hardware_error_servo_is_reported_and_left_alone(
    head_file: Callable[..., Path], tmp_path: Path
) -> None:
    # The jaw's horn jams 0.3 s in while it opens; the goal stays far away, the motor
    # saturates, and after the model's overload time the servo trips its overload error.
    head = head_file("[sim.servos.jaw]\nstall_at = 0.3\n")
    csv = tmp_path / "open.csv"
    csv.write_text(
        "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"
        "0,0,0,0,0\n1.0,0.5,0,0,0.9\n3.0,0.5,0,0,0.9\n",
        encoding="utf-8",
    )
    result = say(SayOptions(trajectory=csv, head=head, report=tmp_path / "r.json"))
    # The rest of the head finished; the jaw is limp at the end, which fails the run (exit 1).
    assert isinstance(result.error, ServoLimp), result.error
    report = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert report["exit"]["ended"] == "finished" and report["torque"]["limp"] == ["jaw"]
    counts = report["faults"]["counts"]
    assert counts.get("hardware_alert", 0) >= 1 and counts.get("hardware_error", 0) >= 1
    assert report["faults"]["lost_servos"] == ["jaw"]
    assert any(
        e["kind"] == "hardware_error" and "overload" in e["message"]
        for e in report["faults"]["events"]
    )
    assert report["sim"]["hardware_errors"]["overload"] == 1
    rec = result.recording
    assert rec is not None
    measured = rec.array("measured")
    assert np.all(np.isfinite(measured[-5:, 1:]))  # the rest of the head kept going
    assert abs(rec.times[-1] - 3.0) <= 0.02


def test_lead_time_cancels_the_servo_lag(head_file: Callable[..., Path]) -> None:
    text = head_file().read_text(encoding="utf-8")
    no_lead = head_file(
        replace={m: "lead_time = 0.0" for m in re.findall(r"lead_time = [\d.]+", text)},
        name="no-lead",
    )
    # The lead time is how the unplanned player (--plan off) cancels the lag. The head's lead
    # times were set by hand for the hand table's trajectories; the fitted default moves the
    # jaw more smoothly and its lag differs by a frame, so name the model they were set for.
    table = "cohen-massaro-table"
    runs = [  # on the simulator's clock: the lag measured is the servos', not the machine's
        say_on_sim_time(SayOptions(text=SENTENCE, head=h, plan=False, model=table, sink="wav"))
        for h in (None, no_lead)
    ]
    with_lead, without = (result.report["tracking"] for result, _ in runs)
    with_lead, without = with_lead["servos"]["jaw"], without["servos"]["jaw"]
    frame = load_head().bus.period
    assert without["lag_s"] >= frame  # the servo lags its goals by a frame or more
    assert abs(with_lead["lag_s"]) <= frame / 2  # the default head's lead time cancels it
    assert with_lead["rms"] < without["rms"]


@pytest.mark.parametrize(("on_fault", "torque"), [("torque_off", 0), ("hold", 1)])
def test_error_after_torque_on_leaves_torque_as_on_fault_says(
    on_fault: str,
    torque: int,
    head_file: Callable[..., Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from synthesis.frontend.espeak import EspeakBackend

    # espeak-ng itself fails on the second sentence (the producer's one front-end call).
    real = EspeakBackend.synthesize
    calls: list[str] = []

    def failing_second(self: EspeakBackend, text: str, *args: Any, **kwargs: Any) -> Any:
        calls.append(text)
        if len(calls) == 2:
            raise RuntimeError("the front end crashed")
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(EspeakBackend, "synthesize", failing_second)
    head = head_file(replace={'on_fault = "hold"': f'on_fault = "{on_fault}"'})
    report_path = tmp_path / "r.json"
    result = say(SayOptions(text="Dobrý den. Jak se máte? Dobře.", head=head, report=report_path))
    assert isinstance(result.error, RuntimeError)
    report = json.loads(report_path.read_text(encoding="utf-8"))
    assert report["exit"] == {"ended": "error", "action": on_fault}
    assert report["frames"]["sent"] > 10  # the first sentence played, torque was on
    assert [s["text"] for s in report["sentences"]] == ["Dobrý den."]
    servos = report["sim"]["servos"]
    assert {servos[str(s.id)]["torque_enable"] for s in load_head(head).servos} == {torque}
