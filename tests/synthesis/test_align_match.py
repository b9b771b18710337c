"""The wrong-transcript rule (synthesis/align/match.py) over many pairs of real recordings
and texts, and the speech + text -> Utterance API (synthesis/align/speech.py).

Real recordings: the two Haskins F01 readings and the three GRID talking-face clips (their
audio from the .mpg by the real ffmpeg of imageio-ffmpeg), each with its own text and with
the others' (plus two Harvard sentences, one the issue tried): 5 right pairs, 25 wrong."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synthesis.align import TranscriptMismatch, align, align_speech, speech_utterance
from synthesis.align.evaluate import haskins_reference
from synthesis.align.match import MATCH_Z_MIN
from synthesis.frontend import get_backend
from synthesis.frontend.audio import read_wav, write_wav
from synthesis.types import PAUSE

SHARED = Path(__file__).resolve().parents[3] / "shared"
HASKINS = [
    SHARED / "corpus-samples" / "F01_B01_S01_R01_N.mat",
    SHARED / "corpus-extra" / "F01_B01_S01_R01_F.mat",
]
GRID = ["bbaf2n", "brbk7n", "lbax4n"]
EXTRA_WRONG = (
    "Open the crate but don't break the glass.",
    "Glue the sheet to the dark blue background.",
)


def _grid_wav(stem: str, folder: Path) -> Path:
    import imageio_ffmpeg

    out = folder / f"{stem}.wav"
    src = SHARED / "video-samples" / f"{stem}.mpg"
    subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-y",
            "-loglevel",
            "error",
            "-i",
            str(src),
            "-ac",
            "1",
            str(out),
        ],
        check=True,
    )
    return out


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[str, np.ndarray, int, str]]:
    if not all(p.is_file() for p in HASKINS) or not (SHARED / "video-samples").is_dir():
        pytest.skip(f"shared recordings not in {SHARED}")
    folder = tmp_path_factory.mktemp("grid")
    out = []
    for p in HASKINS:
        ref = haskins_reference(p)
        out.append((p.stem, ref.audio, ref.sample_rate, ref.text))
    for stem in GRID:
        audio, rate = read_wav(_grid_wav(stem, folder))
        text = (SHARED / "video-samples" / f"{stem}.txt").read_text(encoding="utf-8").strip()
        out.append((stem, audio, rate, text))
    return out


def test_wrong_transcripts_are_refused_and_right_ones_pass(recordings) -> None:  # type: ignore[no-untyped-def]
    texts = list(dict.fromkeys([t for *_, t in recordings] + list(EXTRA_WRONG)))
    right, wrong = [], []
    for name, audio, rate, own in recordings:
        for text in texts:
            result = align(audio, rate, text, "en-us", source=name)
            (right if text == own else wrong).append((name, text, result.match))
    print("\nright:", [(n, round(z, 2)) for n, _, z in right])
    print("wrong, highest:", sorted(round(z, 2) for *_, z in wrong)[-5:])
    assert len(right) == 5 and len(wrong) == 25
    assert all(z >= MATCH_Z_MIN for *_, z in right), right
    assert all(z < MATCH_Z_MIN for *_, z in wrong), [w for w in wrong if w[2] >= MATCH_Z_MIN]


def test_wrong_czech_transcripts_of_changed_espeak_voices() -> None:
    # espeak-ng's Czech made into other voices (pitch 3 semitones up or down, slower or
    # faster: librosa), each scored against its own text and the three others. Pitch-shifted
    # audio is not bit-identical across machines (librosa's resampler), and one wrong pair
    # was measured at 1.47 in one run and 2.69 on CI, so this asserts the rule's rates over
    # the 8 right and 24 wrong pairs, not every pair. Measured here: 7/8 right pass (the
    # one refused, 3 semitones down and faster, scores 0.81), 2/24 wrong pass (2.04, 2.39),
    # ranking AUC 0.95 (on the synthetic voices of MATCH_Z_MIN's note 2 of 84 wrong pairs
    # passed).
    librosa = pytest.importorskip("librosa")
    texts = (
        "Máma mele maso a táta čte noviny.",
        "Šest křečků se schovalo ve skříni.",
        "Zítra ráno pojedeme vlakem do Brna.",
        "Babička upekla buchty s povidly.",
    )
    espeak = get_backend("espeak")
    right: list[float] = []
    wrong: list[float] = []
    for k, text in enumerate(texts):
        utt = espeak.utterance(text)
        assert utt.audio is not None
        sr = utt.sample_rate
        for steps, rate in ((3, 0.85), (-3, 1.2)):
            audio = librosa.effects.time_stretch(
                librosa.effects.pitch_shift(utt.audio, sr=sr, n_steps=steps), rate=rate
            )
            for j, other in enumerate(texts):
                (right if j == k else wrong).append(align(audio, sr, other, "cs").match)
    auc = float(np.mean([[r > w for w in wrong] for r in right]))
    print("\nright:", [round(z, 2) for z in right], "wrong, highest:", sorted(wrong)[-3:], auc)
    assert len(right) == 8 and len(wrong) == 24
    assert sum(z >= MATCH_Z_MIN for z in right) >= 6, right
    assert sum(z >= MATCH_Z_MIN for z in wrong) <= 4, wrong
    # Ranking: the chance that a right pair outscores a wrong one (the ROC area).
    assert auc >= 0.9, (auc, right, wrong)


def test_speech_utterance_from_a_wav(tmp_path: Path) -> None:
    text = "Dobrý den, jak se máte?"
    utt = get_backend("espeak").utterance(text)
    assert utt.audio is not None
    wav = tmp_path / "take.wav"
    # 24 kHz stereo float: the API takes any WAV kind and rate.
    from scipy.io import wavfile
    from scipy.signal import resample_poly

    mono = resample_poly(utt.audio.astype(np.float64), 160, 147).astype(np.float32)
    wavfile.write(wav, 24_000, np.stack([mono, mono], axis=1))
    got = speech_utterance(wav, text)
    assert got.sample_rate == 24_000 and got.audio is not None
    assert got.audio.shape == mono.shape  # the recording's own audio
    assert got.duration == pytest.approx(mono.shape[0] / 24_000)
    assert [w.text for w in got.words] == ["Dobrý", "den", "jak", "se", "máte"]
    assert all(w.confidence is not None and 0.0 <= w.confidence <= 1.0 for w in got.words)
    assert got.energy is not None and got.energy.shape == (len(got.phones),)
    speech = [k for k, p in enumerate(got.phones) if p.symbol != PAUSE]
    quiet = [k for k, p in enumerate(got.phones) if p.symbol == PAUSE]
    assert np.mean(got.energy[speech]) > 5 * np.mean(got.energy[quiet])


def test_speech_utterance_refuses_a_wrong_text(tmp_path: Path) -> None:
    utt = get_backend("espeak").utterance("Máma mele maso a táta čte noviny.")
    assert utt.audio is not None
    with pytest.raises(TranscriptMismatch, match="does not match the text") as info:
        speech_utterance(utt.audio, "Šest křečků se schovalo ve skříni.", rate=utt.sample_rate)
    assert not info.value.alignment.matches
    flagged, result = align_speech(
        utt.audio, "Šest křečků se schovalo ve skříni.", rate=utt.sample_rate, check=False
    )
    assert flagged.phones == result.phones and any("does not match" in w for w in result.warnings)


def test_cli_refuses_the_issue_example_and_accepts_on_request(tmp_path: Path) -> None:
    if not HASKINS[0].is_file():
        pytest.skip(f"Haskins samples not in {SHARED}")
    ref = haskins_reference(HASKINS[0])
    wav = tmp_path / "birch.wav"
    write_wav(wav, ref.audio, ref.sample_rate)
    cmd = [sys.executable, "-m", "talkinghead", "align", str(wav), "--lang", "en-us"]
    wrong = ["--text", "Open the crate but don't break the glass."]
    out = subprocess.run([*cmd, *wrong], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "does not match the text" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = subprocess.run(
        [*cmd, *wrong, "--accept-mismatch"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0 and "does not match the text" in out.stderr
    right = subprocess.run([*cmd, "--text", ref.text], capture_output=True, text=True, timeout=120)
    assert right.returncode == 0, right.stderr
