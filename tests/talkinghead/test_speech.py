"""``--speech VOICE.wav``: a recorded voice and its text on ``say``, ``trajectory``, ``render``
and ``phones`` (talkinghead/stages/speech.py).

The "recorded voice" is espeak-ng's English, written as a 16 kHz WAV after 0.4 s of silence:
its phone times are known, so the alignment (and the articulation that follows it) can be
checked against them, and its samples are what must come out of the WAV sink and the MP4.
Faked here: the sound card (there is none; the WAV sink stands in, as in test_say_sim.py).
Real: espeak-ng, the aligner, the simulated bus on a pty with dynamixel-sdk, ffmpeg (the MP4's
sound track is decoded by it and cross-correlated with the WAV).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.io import wavfile
from scipy.signal import resample_poly

from synthesis.frontend import get_backend
from synthesis.frontend.audio import read_wav
from synthesis.types import PAUSE
from talkinghead.limits import MAX_SPEECH_S
from talkinghead.stages.say import SayOptions, say

TEXT = "Please bring me a map."
LANG = "en-us"
RATE = 16_000
LEAD_S = 0.4


@pytest.fixture(scope="module")
def voice(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[tuple[str, float]]]:
    """The voice WAV (with ``NAME.txt`` beside it) and its phones' known starts (s)."""
    utt = get_backend("espeak").utterance(TEXT, LANG)
    assert utt.audio is not None
    audio = resample_poly(utt.audio.astype(np.float64), RATE, utt.sample_rate)
    audio = np.concatenate([np.zeros(int(LEAD_S * RATE)), audio, np.zeros(int(0.3 * RATE))])
    folder = tmp_path_factory.mktemp("voice")
    wav = folder / "take.wav"
    wavfile.write(wav, RATE, np.round(np.clip(audio, -1, 1) * 32767).astype(np.int16))
    (folder / "take.txt").write_text(TEXT + "\n", encoding="utf-8")
    known = [(p.symbol, p.start + LEAD_S) for p in utt.phones if p.symbol != PAUSE]
    return wav, known


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def _decode(mp4: Path, rate: int, out: Path) -> np.ndarray:
    """The MP4's sound track as mono samples at ``rate`` (ffmpeg)."""
    import imageio_ffmpeg

    subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(mp4), "-vn",
         "-ac", "1", "-ar", str(rate), str(out)],
        check=True,
    )  # fmt: skip
    return read_wav(out)[0]


def _lag_and_r(a: np.ndarray, b: np.ndarray, rate: int) -> tuple[float, float]:
    """The lag (s) of ``b`` behind ``a`` at their cross-correlation peak, and r there."""
    n = min(a.shape[0], b.shape[0])
    a, b = a[:n] - a[:n].mean(), b[:n] - b[:n].mean()
    xc = np.correlate(b, a, mode="full")
    lag = int(np.argmax(xc)) - (n - 1)
    x, y = (a[: n - lag], b[lag:]) if lag >= 0 else (a[-lag:], b[: n + lag])
    return lag / rate, float(np.corrcoef(x, y)[0, 1])


@pytest.mark.slow
def test_say_plays_the_voice_in_sync_and_the_mp4_has_it(voice, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    wav, known = voice
    out, mp4, rep = tmp_path / "out.wav", tmp_path / "out.mp4", tmp_path / "r.json"
    result = say(SayOptions(text=TEXT, speech=wav, language=LANG, audio=out, video=mp4, report=rep))
    assert result.error is None, result.error
    report = json.loads(rep.read_text(encoding="utf-8"))
    speech = report["speech"]
    assert speech["match_score"] >= speech["match_threshold"] == 2.0
    assert [w["text"] for w in speech["words"]] == ["Please", "bring", "me", "a", "map"]
    assert all(0.0 <= w["confidence"] <= 1.0 for w in speech["words"])
    # What played is the recording: the WAV sink wrote its samples (16-bit to 16-bit).
    played, rate = read_wav(out)
    source, _ = read_wav(wav)
    assert rate == RATE
    assert played.shape[0] >= source.shape[0]
    np.testing.assert_allclose(played[: source.shape[0]], source, atol=2 / 32768)
    tail = played[source.shape[0] :]  # the last servo frame's rounding: silence
    assert np.all(tail == 0) and tail.shape[0] < 0.03 * RATE
    assert report["audio_duration_s"] == pytest.approx(source.shape[0] / RATE, abs=0.03)
    # The MP4's sound track is that WAV, not shifted (AAC adds no lag ffmpeg does not undo).
    lag, r = _lag_and_r(source, _decode(mp4, RATE, tmp_path / "mp4.wav"), RATE)
    assert abs(lag) <= 0.002 and r > 0.95, (lag, r)
    # In sync: the phones played are the recording's, where espeak-ng put them.
    played_phones = [(s, a) for s, a, _ in report["phones"] if s != PAUSE]
    assert [s for s, _ in played_phones] == [s for s, _ in known]
    errors = np.abs([a - b for (_, a), (_, b) in zip(played_phones, known, strict=True)])
    assert np.median(errors) < 0.03 and errors.max() < 0.1
    # and the servos moved to them: the lips close at the m of "map" on the commanded face
    rec = result.recording
    assert rec is not None and rec.frames_sent > 0.9 * report["audio_duration_s"] * 50
    m = next(a for s, a, b in report["phones"] if s == "m" and a > 1.0)
    assert result.timeline is not None
    at = result.timeline.at(np.array([m + 0.03, m + 0.2]))
    lips = result.timeline.names.index("lip_opening")
    assert at[0, lips] < 0.1 < at[1, lips]  # closed in the m, open in the a after it


def test_trajectory_and_phones_follow_the_voice(voice, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    wav, known = voice
    csv = tmp_path / "t.csv"
    # No --text: the text is take.txt beside take.wav.
    done = _cli("trajectory", "--speech", str(wav), "--lang", LANG, "--out", str(csv))
    assert done.returncode == 0, done.stderr
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    seconds = read_wav(wav)[0].shape[0] / RATE
    assert rows[-1, 0] == pytest.approx(seconds, abs=0.04)  # the recording's length, 25 fps
    assert np.all(rows[rows[:, 0] < LEAD_S - 0.15, 1] < 0.05)  # at rest before the voice
    done = _cli("phones", "--speech", str(wav), "--text", TEXT, "--lang", LANG, "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    speech = [p for p in data["phones"] if p["phone"] != PAUSE]
    assert [p["phone"] for p in speech] == [s for s, _ in known]
    assert data["speech"]["file"] == str(wav) and len(data["speech"]["words"]) == 5
    assert data["duration"] == pytest.approx(seconds, abs=1e-3)


def _long_wav(path: Path) -> Path:
    rate = 8000
    wavfile.write(path, rate, np.full(int((MAX_SPEECH_S + 1) * rate), 128, np.uint8))
    return path


def _bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


BAD = {
    "not a WAV": (lambda d: _bytes(d / "x.wav", b"hello, not audio"), "not a RIFF/WAVE"),
    "empty": (lambda d: _bytes(d / "e.wav", b""), "is empty"),
    "too long": (lambda d: _long_wav(d / "l.wav"), "MAX_SPEECH_S"),
    "missing": (lambda d: d / "nowhere.wav", "does not exist"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_voice_files_are_one_line_and_exit_2(case: str, tmp_path: Path) -> None:
    make, says = BAD[case]
    wav = make(tmp_path)
    # A port that does not exist: were the bus touched first, that would be the error (exit 1).
    done = _cli("say", "--speech", str(wav), "--text", TEXT, "--bus", str(tmp_path / "ttyX"))
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and str(wav) in lines[0], lines


def test_a_text_the_voice_does_not_say_is_refused_before_the_bus(voice, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    wav, _ = voice
    wrong = "The birch canoe slid on the smooth planks."
    done = _cli("say", "--speech", str(wav), "--text", wrong, "--lang", LANG,
                "--bus", str(tmp_path / "ttyX"), "--report", str(tmp_path / "r.json"))  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "does not say the text" in lines[0] and "match score" in lines[0]
    assert not (tmp_path / "r.json").exists()  # refused as input: nothing ran to report on
    # silence has no speech to align at all
    silent = tmp_path / "silent.wav"
    wavfile.write(silent, RATE, np.zeros(RATE, np.int16))
    done = _cli("trajectory", "--speech", str(silent), "--text", TEXT, "--lang", LANG)
    assert done.returncode == 2 and "no speech" in done.stderr, done.stderr
    # the text must come from somewhere
    alone = tmp_path / "alone.wav"
    alone.write_bytes(wav.read_bytes())
    done = _cli("phones", "--speech", str(alone), "--lang", LANG)
    assert done.returncode == 2 and "needs its text" in done.stderr, done.stderr


@pytest.mark.slow
def test_render_mp4_has_the_voice(voice, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    wav, _ = voice
    mp4 = tmp_path / "v.mp4"
    done = _cli("render", "--speech", str(wav), "--lang", LANG, "--out", str(mp4),
                "--width", "160", "--height", "120")  # fmt: skip
    assert done.returncode == 0, done.stderr
    source = read_wav(wav)[0]
    lag, r = _lag_and_r(source, _decode(mp4, RATE, tmp_path / "v.wav"), RATE)
    assert abs(lag) <= 0.002 and r > 0.95, (lag, r)
