"""Outputs are complete or absent (issue #14 item 5): a full disk gives one line and leaves
no half file, a WAV that cannot be written does not cost the report, signal deferral.

The full disk is faked at the write boundary: ``FullDisk`` (tests/harness/fakes.py),
a file object that raises ENOSPC after a few bytes, stands in for the file that
``open_for_writing`` opens. Everything else is real: the sim on a pty, the SDK, espeak-ng."""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from talkinghead.cli import main
from talkinghead.signals import signals_deferred
from talkinghead.stages.say import SayOptions, say
from tests.harness.fakes import FullDisk


def say_on_a_full_disk(
    argv: list[str], fake_at: str, room: int, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> str:
    """Run ``talkinghead say ARGV`` with the file ``fake_at`` opens on a full disk; the
    one error line (exit status 1)."""
    monkeypatch.setattr(fake_at, lambda _path: FullDisk(room))
    assert main(["say", *argv]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return str(lines[0])


@pytest.mark.slow
def test_full_disk_for_the_wav_still_writes_the_report(
    jaw_csv: Callable[[float], Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    full, other = tmp_path / "full", tmp_path / "other"  # two "filesystems"
    full.mkdir()
    other.mkdir()
    wav, report = full / "a.wav", other / "r.json"
    argv = ["--trajectory", str(jaw_csv(1.0)), "--audio", str(wav), "--report", str(report)]
    line = say_on_a_full_disk(
        argv, "talkinghead.stages.audio.open_for_writing", 4000, monkeypatch, capsys
    )
    assert f"cannot write audio {wav}: No space left on device" in line
    assert f"report written to {report}" in line
    assert list(full.iterdir()) == []  # no half WAV, no temporary file
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["outputs"]["audio"] is None
    assert data["outputs"]["errors"] == [f"cannot write audio {wav}: No space left on device"]
    assert data["exit"]["ended"] == "output_failed" and data["frames"]["sent"] > 40


@pytest.mark.slow
def test_full_disk_for_the_report_keeps_the_old_one_whole(
    jaw_csv: Callable[[float], Path],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    report = tmp_path / "r.json"
    report.write_text('{"old": true}\n', encoding="utf-8")
    argv = ["--trajectory", str(jaw_csv(0.5)), "--report", str(report)]
    line = say_on_a_full_disk(argv, "talkinghead.atomic.open_for_writing", 100, monkeypatch, capsys)
    assert f"cannot write report {report}: No space left on device" in line
    assert "report written" not in line
    assert json.loads(report.read_text(encoding="utf-8")) == {"old": True}  # not truncated
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jaw_0.5.csv", "r.json"]


def _wait_signal_handled(state_check: Callable[[], bool]) -> None:
    deadline = time.monotonic() + 5.0
    while not state_check() and time.monotonic() < deadline:
        time.sleep(0.01)  # the handler runs between bytecodes of this loop


def test_signals_are_deferred_until_the_block_ends() -> None:
    with signals_deferred(deadline_s=10.0) as deferred:
        os.kill(os.getpid(), signal.SIGINT)
        _wait_signal_handled(lambda: bool(deferred.received))
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_signal_handled(lambda: len(deferred.received) == 2)
    assert deferred.received == ["SIGINT", "SIGTERM"] and deferred.interrupted
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_signal_after_the_deadline_interrupts() -> None:
    with pytest.raises(KeyboardInterrupt), signals_deferred(deadline_s=0.0) as deferred:
        time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)
        _wait_signal_handled(lambda: False)
    assert deferred.received == []


@pytest.mark.slow
def test_an_interrupt_a_library_swallows_still_stops_the_video(
    jaw_csv: Callable[[float], Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Faked: the video renderer, as one that catches the KeyboardInterrupt of a SIGTERM
    (a bare ``except``, as some libraries have) and goes on to write the whole file."""

    def swallowing_renderer(path: Path, *_args: Any) -> dict[str, Any]:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            _wait_signal_handled(lambda: False)
        except BaseException:
            pass
        path.write_bytes(b"a whole video")
        return {"video_s": 0.5, "video_frames": 12, "frame_s": 0.04}

    monkeypatch.setattr("talkinghead.stages.say.write_video", swallowing_renderer)
    video, report = tmp_path / "v.mp4", tmp_path / "r.json"
    result = say(SayOptions(trajectory=jaw_csv(0.5), video=video, report=report))
    assert isinstance(result.error, KeyboardInterrupt)
    data = json.loads(report.read_text(encoding="utf-8"))
    assert data["exit"]["ended"] == "interrupted"
    assert data["outputs"]["errors"] == [f"video {video} not written: interrupted"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["jaw_0.5.csv", "r.json"]


def test_phones_out_is_checked_first_and_written_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``phones --out`` names a missing directory before synthesis (exit 2, one line), and a
    written label file is complete with no temporary file left beside it."""
    assert main(["phones", "Dobrý den", "--out", str(tmp_path / "no" / "x.TextGrid")]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not exist" in err and len(err.splitlines()) == 1
    out = tmp_path / "x.lab"
    assert main(["phones", "Dobrý den", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[-1].split()[2] == "sil" and len(lines) >= 8  # sil d o b r iː d e n sil
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.lab"]
