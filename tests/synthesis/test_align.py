"""``talkinghead align`` on real speech (Haskins HPRC, with the corpus's own WORDS and PHONES),
on time-stretched espeak-ng Czech, and on bad input. Real espeak-ng and librosa throughout."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synthesis.align import AlignError, align, align_file, read_words, write_alignment
from synthesis.align.evaluate import (
    haskins_reference,
    letter_count_words,
    phone_boundary_errors,
    summary,
    word_boundary_errors,
)
from synthesis.align.features import HOP_S, features, speech_span
from synthesis.frontend import get_backend, read_label_file
from synthesis.frontend.audio import write_wav
from synthesis.types import PAUSE

SHARED = Path(__file__).resolve().parents[3] / "shared"
HASKINS = [
    SHARED / "corpus-samples" / "F01_B01_S01_R01_N.mat",
    SHARED / "corpus-extra" / "F01_B01_S01_R01_F.mat",
]
needs_haskins = pytest.mark.skipif(
    not all(p.is_file() for p in HASKINS), reason=f"Haskins samples not in {SHARED}"
)
CZECH = (
    "Dobrý den, jak se máte?",
    "Král, který byl v Praze, řekl, že Pavel měl vůl a palmu.",
    "Mluvící hlava převádí psaný text na řeč a současně na pohyby rtů.",
    "Přečtěte si prosím tuto větu nahlas, pomalu a zřetelně.",
)


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def haskins() -> list[tuple[object, object]]:
    out = []
    for path in HASKINS:
        ref = haskins_reference(path)
        out.append((ref, align(ref.audio, ref.sample_rate, ref.text, "en-us", source=path.name)))
    return out


@needs_haskins
def test_haskins_word_boundaries_meet_the_acceptance(haskins) -> None:  # type: ignore[no-untyped-def]
    errors, baseline = [], []
    for ref, result in haskins:
        assert [w.text.lower() for w in result.words] == [w.lower() for w, _, _ in ref.words]
        errors.append(
            word_boundary_errors([(w.text, w.start, w.end) for w in result.words], ref.words)
        )
        span = speech_span(features(ref.audio, ref.sample_rate).energy_db)
        assert span is not None
        guess = letter_count_words(ref.text, span[0] * HOP_S, span[1] * HOP_S)
        baseline.append(word_boundary_errors(guess, ref.words))
    ours, base = summary(np.concatenate(errors)), summary(np.concatenate(baseline))
    print(f"\nHaskins word boundaries: aligner {ours}, letter-count baseline {base}")
    assert ours["n"] == 32
    assert ours["median_ms"] <= 30.0
    assert ours["within_60ms"] >= 0.90
    # The same run's baseline is much worse, so the figures measure the aligner.
    assert base["median_ms"] > 2 * ours["median_ms"]
    assert base["within_60ms"] < ours["within_60ms"]


@needs_haskins
def test_haskins_phone_boundaries(haskins) -> None:  # type: ignore[no-untyped-def]
    errors = np.concatenate([phone_boundary_errors(r.phones, ref.phones) for ref, r in haskins])
    s = summary(errors, within=0.020)
    print(f"\nHaskins phone boundaries (phones paired by symbol): {s}")
    assert s["n"] >= 40  # most of the 54 speech phones pair up despite espeak's English
    assert s["median_ms"] <= 30.0


@needs_haskins
def test_haskins_words_are_confident_and_unwarned(haskins) -> None:  # type: ignore[no-untyped-def]
    for _, result in haskins:
        assert result.matches and result.match > 2.0
        assert not any("does not match" in w for w in result.warnings)


@pytest.fixture(scope="module")
def stretched() -> list[tuple[str, float, object, np.ndarray]]:
    librosa = pytest.importorskip("librosa")
    espeak = get_backend("espeak")
    out = []
    for text in CZECH:
        utt = espeak.utterance(text)
        for rate in (0.8, 1.25):
            out.append((text, rate, utt, librosa.effects.time_stretch(utt.audio, rate=rate)))
    return out


def test_czech_time_stretched_espeak_recovers_the_boundaries(stretched) -> None:  # type: ignore[no-untyped-def]
    errors = []
    for text, rate, utt, audio in stretched:
        result = align(audio, utt.sample_rate, text, "cs")
        known = [p.start / rate for p in utt.phones if p.symbol != PAUSE]
        got = [p.start for p in result.phones if p.symbol != PAUSE]
        assert [p.symbol for p in result.phones if p.symbol != PAUSE] == [
            p.symbol for p in utt.phones if p.symbol != PAUSE
        ]
        errors.append(np.array(got) - np.array(known))
    s = summary(np.concatenate(errors), within=0.020)
    print(f"\nCzech espeak-ng, time-stretched x0.8 and x1.25: {s}")
    assert s["median_ms"] <= 20.0


def test_phones_cover_the_audio_and_words_keep_text_order() -> None:
    text = "Dobrý den, jak se máte?"
    utt = get_backend("espeak").utterance(text)
    assert utt.audio is not None
    result = align(utt.audio, utt.sample_rate, text, "cs")
    assert result.phones[0].start == 0.0
    assert result.phones[-1].end == pytest.approx(utt.audio.shape[0] / utt.sample_rate)
    for a, b in zip(result.phones, result.phones[1:], strict=False):
        assert a.end == pytest.approx(b.start)
    assert [w.text for w in result.words] == ["Dobrý", "den", "jak", "se", "máte"]
    assert all(0.0 <= w.confidence <= 1.0 for w in result.words)
    assert all(
        a.end <= b.start + 1e-9 for a, b in zip(result.words, result.words[1:], strict=False)
    )


def test_textgrid_has_phones_and_words_tiers(tmp_path: Path) -> None:
    text = "Máma mele maso."
    utt = get_backend("espeak").utterance(text)
    assert utt.audio is not None
    result = align(utt.audio, utt.sample_rate, text, "cs")
    grid = write_alignment(result, tmp_path / "x.TextGrid")
    phones = read_label_file(grid)  # the project's own reader takes the phones tier
    assert [p.symbol for p in phones] == [p.symbol for p in result.phones]
    assert [w for w, _, _ in read_words(grid)] == ["Máma", "mele", "maso"]
    lab = write_alignment(result, tmp_path / "x.lab")
    assert [p.symbol for p in read_label_file(lab)] == [p.symbol for p in result.phones]


def test_a_long_silence_is_warned_about() -> None:
    espeak = get_backend("espeak")
    a, b = espeak.utterance("Dobrý den."), espeak.utterance("Jak se máte?")
    assert a.audio is not None and b.audio is not None
    gap = np.zeros(int(1.2 * a.sample_rate), np.float32)
    audio = np.concatenate([a.audio, gap, b.audio])
    result = align(audio, a.sample_rate, "Dobrý den. Jak se máte?", "cs")
    assert any("long silence" in w and "'den'" in w and "'Jak'" in w for w in result.warnings)
    pause = max((p for p in result.phones if p.symbol == PAUSE), key=lambda p: p.duration)
    assert pause.duration > 1.0


def test_text_that_does_not_match_the_audio_is_warned_about() -> None:
    utt = get_backend("espeak").utterance("Máma mele maso a táta čte noviny.")
    assert utt.audio is not None
    result = align(utt.audio, utt.sample_rate, "Šest křečků se schovalo ve skříni.", "cs")
    assert any("does not match the text" in w for w in result.warnings)
    assert not result.matches
    good = align(utt.audio, utt.sample_rate, "Máma mele maso a táta čte noviny.", "cs")
    assert good.matches and good.confidence > result.confidence + 0.2
    assert not any("does not match" in w for w in good.warnings)


# --- bad input: one line, exit 2 ------------------------------------------------------------


def _one_error_line(out: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert out.returncode == 2, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_cli_no_speech(tmp_path: Path) -> None:
    wav = tmp_path / "quiet.wav"
    write_wav(wav, np.random.default_rng(0).normal(scale=1e-4, size=22050), 22050)
    _one_error_line(_cli("align", str(wav), "--text", "Dobrý den"), "no speech in", "quiet.wav")


def test_cli_noise_is_no_speech(tmp_path: Path) -> None:
    wav = tmp_path / "hiss.wav"
    write_wav(wav, np.random.default_rng(0).normal(scale=0.2, size=22050), 22050)
    _one_error_line(_cli("align", str(wav), "--text", "Dobrý den"), "no speech in")


def test_cli_empty_file(tmp_path: Path) -> None:
    wav = tmp_path / "empty.wav"
    wav.write_bytes(b"")
    _one_error_line(_cli("align", str(wav), "--text", "Dobrý den"), "empty.wav", "empty")


def test_cli_unreadable_file(tmp_path: Path) -> None:
    wav = tmp_path / "garbage.wav"
    wav.write_bytes(np.random.default_rng(1).bytes(5000))
    _one_error_line(_cli("align", str(wav), "--text", "Dobrý den"), "garbage.wav", "WAV")


def test_cli_missing_file(tmp_path: Path) -> None:
    _one_error_line(
        _cli("align", str(tmp_path / "nope.wav"), "--text", "Dobrý den"), "does not exist"
    )


def test_cli_wav_without_samples(tmp_path: Path) -> None:
    wav = tmp_path / "nosamples.wav"
    write_wav(wav, np.zeros(0, np.float32), 22050)
    _one_error_line(_cli("align", str(wav), "--text", "Dobrý den"), "no audio samples")


def test_cli_text_in_another_language(tmp_path: Path) -> None:
    utt = get_backend("espeak").utterance("Dobrý den")
    assert utt.audio is not None
    wav = tmp_path / "take.wav"
    write_wav(wav, utt.audio, utt.sample_rate)
    text = "The birch canoe slid on the smooth planks."
    _one_error_line(_cli("align", str(wav), "--text", text, "--lang", "cs"), "reads as English")


def test_cli_bad_out_name(tmp_path: Path) -> None:
    utt = get_backend("espeak").utterance("Dobrý den")
    assert utt.audio is not None
    wav = tmp_path / "take.wav"
    write_wav(wav, utt.audio, utt.sample_rate)
    _one_error_line(
        _cli("align", str(wav), "--text", "Dobrý den", "--out", str(tmp_path / "x.json")),
        ".TextGrid",
    )


def test_align_file_names_the_file_in_every_error(tmp_path: Path) -> None:
    with pytest.raises(AlignError, match="nothing.wav"):
        align_file(tmp_path / "nothing.wav", "Dobrý den")


def test_cli_single_and_directory_mode(tmp_path: Path) -> None:
    espeak = get_backend("espeak")
    texts = {"a_1": "Dobrý den.", "a_2": "Máma mele maso."}
    for stem, text in texts.items():
        utt = espeak.utterance(text)
        assert utt.audio is not None
        write_wav(tmp_path / f"{stem}.wav", utt.audio, utt.sample_rate)
        (tmp_path / f"{stem}.txt").write_text(text, encoding="utf-8")
    one = _cli("align", str(tmp_path / "a_1.wav"), "--out", str(tmp_path / "one.TextGrid"))
    assert one.returncode == 0, one.stderr
    assert "Dobrý" in one.stdout and (tmp_path / "one.TextGrid").is_file()
    out_dir = tmp_path / "labels"
    both = _cli("align", str(tmp_path), "--out", str(out_dir))
    assert both.returncode == 0, both.stderr
    for stem, text in texts.items():
        words = [w for w, _, _ in read_words(out_dir / f"{stem}.TextGrid")]
        assert words == [w.strip(".") for w in text.split()]
    # A recording without its text: named in one line, the others still done, exit 2.
    (tmp_path / "a_3.wav").write_bytes((tmp_path / "a_1.wav").read_bytes())
    partial = _cli("align", str(tmp_path), "--out", str(tmp_path / "again"))
    assert partial.returncode == 2
    assert "a_3.txt" in partial.stderr
    assert (tmp_path / "again" / "a_1.TextGrid").is_file()
