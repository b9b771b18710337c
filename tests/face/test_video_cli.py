"""MP4 export with muxed audio, contact sheets, and the ``talkinghead render`` command."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from face.video import probe, write_video, write_wav
from synthesis.types import PARAMETERS, Phone, Trajectory
from talkinghead.cli import main

FPS = 25.0


def _trajectory(seconds: float) -> Trajectory:
    t = np.arange(0.0, seconds + 1e-9, 0.02)
    wave = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)
    return Trajectory(t, np.stack([wave, 0.3 * np.cos(t), 0 * t, 0.6 * wave], axis=1), PARAMETERS)


def _tone(path: Path, seconds: float, rate: int = 22050) -> Path:
    n = round(seconds * rate)
    return write_wav(path, 0.2 * np.sin(2 * np.pi * 220 * np.arange(n) / rate), rate)


def _streams(path: Path) -> str:
    proc = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    return proc.stderr


@pytest.mark.slow
def test_mp4_is_h264_at_25_fps_and_matches_the_audio(tmp_path: Path) -> None:
    seconds = 1.37
    audio = _tone(tmp_path / "tone.wav", seconds)
    out = tmp_path / "talk.mp4"
    info = write_video(
        out,
        [_trajectory(seconds), _trajectory(seconds)],
        audio,
        fps=FPS,
        labels=["commanded", "measured"],
        width=160,
        height=120,
    )
    got = probe(out)
    assert got["frames"] == round(seconds * FPS) == info.frames
    assert abs(got["video_s"] - seconds) <= 1 / FPS  # the video ends with the speech
    assert (
        got["audio_s"] is not None and abs(got["audio_s"] - seconds) <= 1 / FPS
    )  # the audio is muxed in
    streams = _streams(out)
    assert "Video: h264" in streams and "25 fps" in streams and "Audio: aac" in streams
    assert "320x120" in streams  # two panels side by side
    frame = next(imageio_ffmpeg.read_frames(str(out)))  # the first item is metadata
    assert frame["size"] == (320, 120)


def test_write_video_rejects_bad_input(tmp_path: Path) -> None:
    traj = _trajectory(0.2)
    with pytest.raises(ValueError, match="Trajectory"):
        write_video(tmp_path / "a.mp4", [], None)
    with pytest.raises(ValueError, match="labels"):
        write_video(tmp_path / "a.mp4", [traj], None, labels=["a", "b"])
    with pytest.raises(ValueError, match="even"):
        write_video(tmp_path / "a.mp4", [traj], None, width=161)
    with pytest.raises(ValueError, match=".mp4"):
        write_video(tmp_path / "a.avi", [traj], None)
    with pytest.raises(ValueError, match="does not exist"):
        write_video(tmp_path / "a.mp4", [traj], tmp_path / "none.wav")


def test_render_png_from_a_trajectory_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = tmp_path / "t.csv"
    _trajectory(0.5).to_csv(csv)
    out = tmp_path / "frame.png"
    assert (
        main(
            [
                "render",
                "--trajectory",
                str(csv),
                "--out",
                str(out),
                "--at",
                "0.25",
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    assert Image.open(out).size == (160, 120)
    assert str(out) in capsys.readouterr().out
    sheet = tmp_path / "sheet.png"
    assert (
        main(
            [
                "render",
                "--trajectory",
                str(csv),
                "--contact-sheet",
                str(sheet),
                "--view",
                "three_quarter",
            ]
        )
        == 0
    )
    assert Image.open(sheet).size[0] == 6 * 256


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["render", "--trajectory", "x.csv"], "nothing to do"),
        (["render", "--trajectory", "x.csv", "--out", "x.gif"], "ending in .png or .mp4"),
        (["render", "Ahoj", "--trajectory", "x.csv", "--out", "x.png"], "exactly one"),
        (
            ["render", "--trajectory", "x.csv", "--out", "x.png", "--mesh", "m.ply"],
            "--mesh needs --features",
        ),
        (["render", "--trajectory", "missing.csv", "--out", "x.png"], "missing.csv"),
        (["render", "--trajectory", "x.csv", "--out", "x.mp4", "--at", "1"], "--at"),
    ],
)
def test_render_errors_are_one_line(
    argv: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    _trajectory(0.2).to_csv(tmp_path / "x.csv")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


def test_contact_sheet_one_cell_per_phone(tmp_path: Path) -> None:
    from face.contact_sheet import CELL, contact_sheet

    phones = [
        Phone("sil", 0.0, 0.1),
        Phone("m", 0.1, 0.2),
        Phone("a", 0.2, 0.4),
        Phone("sil", 0.4, 0.5),
    ]
    path = contact_sheet(tmp_path / "c.png", _trajectory(0.5), phones, columns=3, title="ma")
    img = Image.open(path)
    assert img.size == (3 * CELL[0], 2 * CELL[1] + 34)


@pytest.mark.slow
def test_render_text_to_mp4_matches_the_speech(tmp_path: Path) -> None:
    """TEXT goes through the real front end (espeak-ng) and model; the video lasts the speech."""
    from synthesis.pipeline import spoken

    out = tmp_path / "ahoj.mp4"
    assert (
        main(
            ["render", "Ahoj, jak se máš?", "--out", str(out), "--width", "160", "--height", "120"]
        )
        == 0
    )
    speech = spoken("Ahoj, jak se máš?")
    assert speech.audio is not None
    seconds = len(speech.audio) / speech.sample_rate
    got = probe(out)
    assert abs(got["video_s"] - seconds) <= 1 / FPS
    assert got["audio_s"] is not None and abs(got["audio_s"] - seconds) <= 1 / FPS
