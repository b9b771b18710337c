"""Where the audio goes without a sound card (issue 20 item 17), said truthfully: to
``--audio``, only into ``--video``'s sound track, or nowhere, and then ``say`` says so on
stderr; and ``say`` (so ``make demo``) lists the files it wrote. ``--sink wav`` stands in
for a machine without a sound card (it is the sink such a machine falls back to); the bus
is the simulator on a real pty, driven by the real dynamixel-sdk."""

from __future__ import annotations

import wave
from pathlib import Path

import pytest

from talkinghead.cli import main
from talkinghead.stages.audio import choose_sink

HEADER = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"


def _csv(tmp_path: Path) -> Path:
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "0,0,0,0,0\n0.4,0.3,0,0,0.5\n", encoding="utf-8")
    return path


def test_the_reason_says_where_the_audio_goes(tmp_path: Path) -> None:
    nowhere = choose_sink(None, "wav").choice.reason
    assert "not played" in nowhere and "no audio file was asked for" in nowhere
    assert "writing WAV instead" not in nowhere  # what it said, writing nothing
    to_file = choose_sink(tmp_path / "a.wav", "wav").choice
    assert f"written to {tmp_path / 'a.wav'}" in to_file.reason
    assert to_file.device == str(tmp_path / "a.wav")
    video = choose_sink(None, "wav", elsewhere="the video x.mp4").choice.reason
    assert "goes only into the video x.mp4" in video


def test_without_audio_say_says_nothing_was_played_or_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    csv = _csv(tmp_path)
    assert main(["say", "Dobrý den.", "--sink", "wav"]) == 0
    err = capsys.readouterr().err
    assert "talkinghead say: note: WAV sink requested; the audio is not played" in err
    assert not list(tmp_path.rglob("*.wav"))  # and truly none was written
    report = tmp_path / "r.json"
    audio = tmp_path / "a.wav"
    argv = ["say", "--trajectory", str(csv), "--sink", "wav", "--report", str(report)]
    assert main([*argv, "--audio", str(audio)]) == 0
    err = capsys.readouterr().err
    assert f"talkinghead say: wrote {audio} (audio), {report} (report)" in err
    assert "note:" not in err  # the audio went somewhere: nothing to warn about
    with wave.open(str(audio)) as w:
        assert w.getnframes() > 0


@pytest.mark.slow
def test_say_lists_the_video_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = tmp_path / "v.mp4"
    argv = ["say", "--trajectory", str(_csv(tmp_path)), "--sink", "wav", "--video", str(video)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert f"talkinghead say: wrote {video} (video)" in err and video.is_file()
    assert "note:" not in err  # the audio (silence here) is the video's sound track
