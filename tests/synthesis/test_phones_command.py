"""``talkinghead phones``, run as a real subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.io import wavfile

from synthesis.frontend import read_label_file


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", "phones", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_json_output() -> None:
    proc = _run("Dobrý den", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert set(data) == {"phones", "duration", "sample_rate", "language"}
    assert data["language"] == "cs" and data["sample_rate"] == 22050
    assert [p["phone"] for p in data["phones"] if p["phone"] != "sil"] == [
        *list("dobr"),
        "iː",
        "d",
        "e",
        "n",
    ]
    assert data["phones"][-1]["end"] == pytest.approx(data["duration"])
    assert all(set(p) == {"phone", "start", "end"} for p in data["phones"])


def test_writes_wav_and_textgrid(tmp_path: Path) -> None:
    wav, grid = tmp_path / "a.wav", tmp_path / "a.TextGrid"
    assert _run("Řeřicha", "--out", str(wav)).returncode == 0
    assert _run("Řeřicha", "--out", str(grid)).returncode == 0
    rate, data = wavfile.read(wav)
    phones = read_label_file(grid)
    assert rate == 22050
    assert phones[-1].end == pytest.approx(len(data) / rate, abs=1e-5)
    assert "r̝" in [p.symbol for p in phones]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("",), "empty"),
        (("🙂",), "nothing speakable"),
        (("ahoj", "--lang", "zz"), "unknown language 'zz'"),
        (("ahoj", "--out", "x.mp3"), "--out"),
    ],
)
def test_bad_input_is_one_line_not_a_traceback(args: tuple[str, ...], match: str) -> None:
    proc = _run(*args)
    assert proc.returncode == 2
    assert match in proc.stderr
    assert "Traceback" not in proc.stderr
