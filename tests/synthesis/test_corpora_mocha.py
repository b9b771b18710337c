"""MOCHA-TIMIT EMA: EST binary (both byte orders), EST ASCII and headerless ASCII.

There is no MOCHA sample in the shared folder, so this test writes a faithful small one: the
EST Track header as the Edinburgh Speech Tools write it (``EST_File Track``, ``DataType``,
``ByteOrder 10``/``01``, ``NumFrames``, ``NumChannels``, ``Channel_k`` names in MOCHA's order,
``EST_Header_End``), float32 frames of time, presence flag and 20 channels in hundredths of a
millimetre at 500 Hz, and TIMIT-style labels with ``breath`` and stop closures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.corpora.mocha import MOCHA_CHANNELS, load_mocha, read_est_track
from synthesis.types import PAUSE

RATE = 500.0
LABELS = """0.000 0.200 breath
0.200 0.260 bcl
0.260 0.300 b
0.300 0.450 ae
0.450 0.520 m
0.520 0.700 uw
0.700 0.800 sil
"""


def _channels(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Coil tracks (1/100 mm): lips open and close, the jaw follows; x grows towards the back."""
    t = np.arange(n) / RATE
    opening = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)  # 0..1
    ch = {name: np.zeros(n) for name in MOCHA_CHANNELS}
    ch["ul_x"], ch["ul_y"] = -1500 + 0 * t, 1000 + 150 * opening
    ch["ll_x"], ch["ll_y"] = -1400 + 0 * t, 200 - 1000 * opening
    ch["li_x"], ch["li_y"] = -1000 + 0 * t, 0 - 600 * opening
    ch["td_x"], ch["td_y"] = 3000 + 0 * t, 500 + 0 * t
    ch["ui_x"], ch["ui_y"] = -1100 + 0 * t, 900 + 0 * t
    return t, ch


def _write_est(path: Path, n: int, order: str, ascii_data: bool, gap: int | None) -> None:
    t, ch = _channels(n)
    table = np.column_stack([t, np.ones(n), *[ch[c] for c in MOCHA_CHANNELS]])
    if gap is not None:
        table[gap, 1] = 0.0  # a break: EST marks the frame absent
    header = [
        "EST_File Track",
        f"DataType {'ascii' if ascii_data else 'binary'}",
        f"ByteOrder {order}",
        f"NumFrames {n}",
        f"NumChannels {len(MOCHA_CHANNELS)}",
        "NumAuxChannels 0",
        "EqualSpace 1",
        "BreaksPresent true",
        "CommentChar ;",
        "",
        *[f"Channel_{k} {c}" for k, c in enumerate(MOCHA_CHANNELS)],
        "EST_Header_End",
    ]
    head = ("\n".join(header) + "\n").encode("ascii")
    if ascii_data:
        body = "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in table).encode()
    else:
        body = table.astype("<f4" if order == "10" else ">f4").tobytes()
    path.write_bytes(head + body)


def _write_plain_ascii(path: Path, n: int) -> None:
    t, ch = _channels(n)
    table = np.column_stack([t, np.ones(n), *[ch[c] for c in MOCHA_CHANNELS]])
    path.write_text("".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in table))


@pytest.fixture()
def forms(tmp_path: Path) -> dict[str, Path]:
    n = 400  # 0.8 s
    out = {}
    for name, writer in {
        "binary_le": lambda p: _write_est(p, n, "10", False, gap=100),
        "binary_be": lambda p: _write_est(p, n, "01", False, gap=100),
        "est_ascii": lambda p: _write_est(p, n, "10", True, gap=100),
        "plain": lambda p: _write_plain_ascii(p, n),
    }.items():
        folder = tmp_path / name
        folder.mkdir()
        path = folder / "fsew0_001.ema"
        writer(path)
        path.with_suffix(".lab").write_text(LABELS)
        out[name] = path
    return out


def test_all_forms_read_the_same_channels(forms: dict[str, Path]) -> None:
    t_ref, ch_ref = _channels(400)
    for name, path in forms.items():
        times, ch = read_est_track(path)
        np.testing.assert_allclose(times, t_ref, atol=1e-6, err_msg=name)
        assert set(ch) == set(MOCHA_CHANNELS)
        ul = ch["ul_y"].copy()
        if name != "plain":
            assert np.isnan(ul[100])  # the break frame is missing
            ul[100] = ch_ref["ul_y"][100]
        np.testing.assert_allclose(ul, ch_ref["ul_y"], rtol=1e-6, err_msg=name)


def test_loader_gives_mm_parameters_and_timit_phones(forms: dict[str, Path]) -> None:
    t, ch = _channels(400)
    expected_aperture = np.hypot(ch["ul_x"] - ch["ll_x"], ch["ul_y"] - ch["ll_y"]) / 100.0
    for name, path in forms.items():
        recs, notes = load_mocha(path)
        rec = recs[0]
        assert rec.speaker == "fsew0"
        # exact except at the break frame, which is interpolated from its neighbours
        keep = np.arange(400) != 100
        got = rec.measured.values[:, 0]
        np.testing.assert_allclose(got[keep], expected_aperture[keep], rtol=1e-5)
        assert got[100] == pytest.approx(expected_aperture[100], abs=0.01)
        if name != "plain":
            assert "1 inner frames interpolated" in notes[0]
        # x grows towards the back in this file: the loader turns it so protrusion is anterior
        np.testing.assert_allclose(rec.measured.values[:, 1], 14.5, rtol=1e-5)
        # jaw lowering follows the lower incisor down
        jaw = 600 * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) / 100
        np.testing.assert_allclose(rec.measured.values[:, 3], jaw, atol=0.01)
        # breath -> pause, bcl+b -> one b, ae -> æ, uw -> uː
        assert rec.utterance.symbols == (PAUSE, "b", "æ", "m", "uː", PAUSE)
        assert rec.utterance.phones[1].start == pytest.approx(0.2)


def test_corpus_directory_and_errors(forms: dict[str, Path], tmp_path: Path) -> None:
    corpus = load_corpus(forms["binary_le"].parent)
    assert len(corpus) == 1 and corpus.speakers == ("fsew0",)
    truncated = tmp_path / "cut_1.ema"
    truncated.write_bytes(forms["binary_le"].read_bytes()[:-400])
    with pytest.raises(ValueError, match="truncated"):
        read_est_track(truncated)
    garbage = tmp_path / "bad_1.ema"
    garbage.write_bytes(b"\x00\xff\x10 binary junk")
    with pytest.raises(ValueError, match="bad_1.ema"):
        read_est_track(garbage)
