"""Label files past the duration bound, non-UTF-8 TextGrids, and block-wise phone energy
(issue #14 items 7 and 9)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synthesis.frontend import FrontendError, read_label_file
from synthesis.frontend.audio import _ENERGY_BLOCK, phone_energy
from synthesis.frontend.labels import MAX_LABEL_SECONDS
from synthesis.textgrid import write_phones_textgrid
from synthesis.types import Phone


def test_a_label_file_ending_at_1e12_seconds_is_one_clear_error(tmp_path: Path) -> None:
    lab = tmp_path / "huge.lab"
    lab.write_text("0 0.1 a\n0.1 1e12 sil\n", encoding="utf-8")
    with pytest.raises(FrontendError, match=r"huge.lab, line 2: time 1e\+12 s is past the limit"):
        read_label_file(lab)


def test_the_bound_itself_is_accepted(tmp_path: Path) -> None:
    lab = tmp_path / "long.lab"
    lab.write_text(f"0 {MAX_LABEL_SECONDS} a\n", encoding="utf-8")
    assert read_label_file(lab)[-1].end == MAX_LABEL_SECONDS


def test_a_textgrid_past_the_bound_is_refused(tmp_path: Path) -> None:
    grid = tmp_path / "huge.TextGrid"
    write_phones_textgrid([Phone("a", 0.0, 0.1), Phone("sil", 0.1, 1e12)], grid)
    with pytest.raises(FrontendError, match="huge.TextGrid, interval 2: time 1e\\+12 s"):
        read_label_file(grid)


def test_the_cli_says_it_in_one_line(tmp_path: Path) -> None:
    lab = tmp_path / "huge.lab"
    lab.write_text("0 0.1 a\n0.1 1e12 sil\n", encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "talkinghead", "trajectory", "--labels", str(lab)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "huge.lab" in lines[0] and "10800 s" in lines[0]


def test_a_non_utf8_textgrid_names_the_file(tmp_path: Path) -> None:
    grid = tmp_path / "latin1.TextGrid"
    write_phones_textgrid([Phone("a", 0.0, 0.1)], grid)
    grid.write_bytes(grid.read_bytes().replace(b'"a"', b'"\xe1"'))
    with pytest.raises(FrontendError, match=r"latin1.TextGrid is not UTF-8 text \(byte 0xe1"):
        read_label_file(grid)


def test_a_utf16_textgrid_is_still_read(tmp_path: Path) -> None:
    grid = tmp_path / "praat16.TextGrid"
    write_phones_textgrid([Phone("a", 0.0, 0.1)], grid)
    grid.write_bytes(grid.read_text(encoding="utf-8").encode("utf-16"))
    assert [p.symbol for p in read_label_file(grid)] == ["a"]


def test_a_non_utf8_label_file_names_the_file(tmp_path: Path) -> None:
    lab = tmp_path / "latin1.lab"
    lab.write_bytes(b"0 0.1 \xe1\n")
    with pytest.raises(FrontendError, match="latin1.lab is not UTF-8"):
        read_label_file(lab)


def test_blockwise_energy_equals_the_direct_sum() -> None:
    rng = np.random.default_rng(0)
    n = 3 * _ENERGY_BLOCK + 1234
    audio = rng.uniform(-1, 1, n).astype(np.float32)
    rate = 1000
    # Phones whose edges fall on, just before and just after block edges.
    edges = [0, 5, _ENERGY_BLOCK - 1, _ENERGY_BLOCK, _ENERGY_BLOCK + 1, 2 * _ENERGY_BLOCK + 7, n]
    phones = [Phone("a", a / rate, b / rate) for a, b in itertools.pairwise(edges)]
    got = phone_energy(audio, phones, rate)
    a64 = audio.astype(np.float64)
    want = [np.sqrt(np.mean(a64[a:b] ** 2)) for a, b in itertools.pairwise(edges)]
    np.testing.assert_allclose(got, want, rtol=1e-9)
