"""The demo as ``make demo`` runs it: ``talkinghead say`` on the default head, simulated bus,
writing the side-by-side video with sound, the WAV and the report. The audio device is the
one thing faked (there is none here): the WAV sink stands in, and the report says so."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import wave
from pathlib import Path

import pytest

from face.video import probe

pytestmark = pytest.mark.slow


def test_demo_timelines_agree_within_one_frame(tmp_path: Path) -> None:
    video, wav, report = tmp_path / "demo.mp4", tmp_path / "demo.wav", tmp_path / "demo.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "talkinghead",
            "say",
            "Dobrý den, jak se máte?",
            "--video",
            str(video),
            "--audio",
            str(wav),
            "--report",
            str(report),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYOPENGL_PLATFORM": "egl"},
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text(encoding="utf-8"))
    with wave.open(str(wav)) as w:
        wav_s = w.getnframes() / w.getframerate()
    media = probe(video)
    frame = data["timelines"]["frame_s"]
    assert frame == pytest.approx(1 / 25)
    assert media["frames"] == data["timelines"]["video_frames"]
    assert media["fps"] == pytest.approx(25, rel=0.01)
    video_s = media["frames"] * frame
    servo_s = data["timelines"]["servo_s"]
    assert abs(video_s - wav_s) <= frame
    assert abs(servo_s - wav_s) <= frame
    assert media["audio_s"] is not None and abs(media["audio_s"] - wav_s) <= frame
    assert data["audio_sink"]["kind"] == "wav"
    assert data["exit"]["ended"] == "finished" and data["error"] is None
