"""Label files and TextGrids as a front end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthesis.frontend import FrontendError, get_backend, read_label_file, write_label_file
from synthesis.frontend.audio import write_wav
from synthesis.types import PAUSE, Phone

PHONES = [
    Phone(PAUSE, 0.0, 0.1),
    Phone("m", 0.1, 0.2),
    Phone("a", 0.2, 0.45),
    Phone(PAUSE, 0.45, 0.6),
]


def _key(phones: list[Phone]) -> list[tuple[str, float, float]]:
    return [(p.symbol, round(p.start, 6), round(p.end, 6)) for p in phones]


@pytest.mark.parametrize("name", ["x.lab", "x.TextGrid"])
def test_round_trip(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    write_label_file(PHONES, path)
    assert _key(read_label_file(path)) == _key(PHONES)


def test_pause_spellings_comments_and_gaps(tmp_path: Path) -> None:
    path = tmp_path / "x.lab"
    path.write_text(
        "# made by another TTS\n0 0.1 pau\n\n0.1 0.2 m\n0.3 0.5 a  # gap before\n0.5 0.6 sp\n"
    )
    phones = read_label_file(path)
    assert _key(phones) == [
        (PAUSE, 0.0, 0.1),
        ("m", 0.1, 0.2),
        (PAUSE, 0.2, 0.3),  # the gap became a pause
        ("a", 0.3, 0.5),
        (PAUSE, 0.5, 0.6),
    ]


def test_canonicalizes_affricates(tmp_path: Path) -> None:
    path = tmp_path / "x.lab"
    path.write_text("0 0.1 ts\n0.1 0.2 ˈa\n")
    assert [p.symbol for p in read_label_file(path)] == ["t͡s", "a"]


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("0 0.2 a\n0.1 0.3 m\n", "overlaps"),
        ("-0.1 0.2 a\n", "negative"),
        ("0.2 0.3 a\n0.0 0.1 m\n", "sort"),
        ("0.2 0.1 a\n", "line 1: end 0.1 is not after start 0.2"),
        ("0 x a\n", "line 1: times must be numbers"),
        ("0 0.1\n", "expected 'start end phone'"),
        ("# only a comment\n", "no labels"),
        ("0 0.1 a\n0.1 0.2 Q9\n", "'Q9'"),
    ],
)
def test_broken_label_files_are_clear_errors(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "bad.lab"
    path.write_text(content)
    with pytest.raises(FrontendError, match=match) as info:
        read_label_file(path)
    assert "bad.lab" in str(info.value)


def test_broken_textgrid_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.TextGrid"
    path.write_text("this is not a TextGrid\n")
    with pytest.raises(FrontendError, match="bad.TextGrid"):
        read_label_file(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FrontendError, match="does not exist"):
        read_label_file(tmp_path / "nope.lab")


def test_backend_loads_the_wav_beside_the_labels(tmp_path: Path) -> None:
    rate = 16000
    t = np.arange(int(0.6 * rate)) / rate
    audio = np.where((t >= 0.2) & (t < 0.45), 0.5 * np.sin(2 * np.pi * 200 * t), 0.0)
    write_wav(tmp_path / "x.wav", audio, rate)
    write_label_file(PHONES, tmp_path / "x.lab")
    utt = get_backend("labels").utterance(str(tmp_path / "x.lab"))
    assert utt.audio is not None and utt.sample_rate == rate and utt.energy is not None
    # A sine of amplitude 0.5 has RMS 0.5/sqrt(2); silence has none.
    assert utt.energy[2] == pytest.approx(0.5 / np.sqrt(2), rel=0.01)
    assert utt.energy[0] == pytest.approx(0.0, abs=1e-4)


def test_labels_longer_than_the_audio_are_refused(tmp_path: Path) -> None:
    write_wav(tmp_path / "x.wav", np.zeros(1600), 16000)
    write_label_file(PHONES, tmp_path / "x.lab")
    with pytest.raises(FrontendError, match="do not belong"):
        get_backend("labels").utterance(str(tmp_path / "x.lab"))


def test_raw_labels_keep_timit_h_sharp(tmp_path: Path) -> None:
    from synthesis.frontend.labels import read_raw_labels

    path = tmp_path / "x.lab"
    path.write_text("0 0.1 h#  # TIMIT's silence label, then a comment\n0.1 0.2 dh\n")
    assert [p.symbol for p in read_raw_labels(path)] == ["h#", "dh"]
