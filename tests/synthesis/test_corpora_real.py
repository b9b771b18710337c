"""Loaders on the shared real samples (Haskins HPRC .mat, Wisconsin XRMB .txy + .lab).

The samples live beside the project in ``../shared/corpus-samples/`` (or where
``TALKINGHEAD_CORPUS_SAMPLES`` points); the tests skip cleanly where they are absent.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.corpora.haskins import load_haskins
from synthesis.corpora.xrmb import load_xrmb, read_txy
from synthesis.types import PARAMETERS, PAUSE
from tests.synthesis.corpus_data import HASKINS, SAMPLES, XRMB, needs_samples

OPEN, PROT, RAISE, JAW = range(4)


def _at(rec, symbols: set[str]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Measured values at the centres of the phones with these symbols, (k, 4)."""
    centres = [p.centre for p in rec.utterance.phones if p.symbol in symbols]
    return rec.measured.at(np.array(centres))


@needs_samples
def test_haskins_mat_parses_sensors_audio_and_phones() -> None:
    recs, notes = load_haskins(HASKINS)
    assert notes == [] and len(recs) == 1
    rec = recs[0]
    assert rec.speaker == "F01" and rec.raw_units == "mm"
    utt = rec.utterance
    assert utt.text == "The birch canoe slid on the smooth planks."
    assert utt.sample_rate == 44100 and utt.audio is not None
    assert utt.duration == pytest.approx(utt.audio.shape[0] / 44100)
    # ARPAbet -> IPA: "sp DH AH0 B ER1 CH K ..." and the phones tile the audio
    assert utt.symbols[:8] == (PAUSE, "ð", "ə", "b", "ɝ", "t͡ʃ", "k", "ə")
    assert utt.symbols[-1] == PAUSE
    for a, b in zip(utt.phones, utt.phones[1:], strict=False):
        assert a.end == pytest.approx(b.start)
    assert utt.energy is not None and utt.energy.shape == (len(utt.phones),)
    # sensors at 100 Hz, 262 frames
    assert len(rec.measured) == 262
    np.testing.assert_allclose(np.diff(rec.measured.times), 0.01)
    # physics of the raw values (mm): the lips are closest during b p m, widest in the vowels
    bilabial = _at(rec, {"b", "p", "m"})[:, OPEN]
    vowels = _at(rec, {"ɑː", "æ", "ɝ"})[:, OPEN]
    assert bilabial.max() < vowels.min()
    assert 10 < bilabial.min() < 25  # sensor-to-sensor distance at closure, in mm


@needs_samples
def test_xrmb_txy_parses_pellets_missing_values_and_labels() -> None:
    times, pellets = read_txy(XRMB)
    assert times.shape == (730,)
    assert 1 / np.median(np.diff(times)) == pytest.approx(145.6, abs=0.1)
    assert np.isnan(pellets["UL"][:6]).all() and np.isfinite(pellets["UL"][6:]).all()
    recs, notes = load_xrmb(XRMB)
    rec = recs[0]
    assert len(rec.measured) == 730 - 6 and "6 edge frames" in notes[0]
    assert rec.utterance.symbols == (PAUSE, *["s", "a"] * 9)
    s_vals, a_vals = _at(rec, {"s"}), _at(rec, {"a"})
    # "sasasa": the jaw and the lips open for every a and close for every s
    assert (a_vals[:, OPEN] > s_vals[:, OPEN] + 5).all()
    assert (a_vals[:, JAW] > s_vals[:, JAW] + 5).all()


@needs_samples
def test_directory_corpus_normalizes_each_speaker() -> None:
    corpus = load_corpus(SAMPLES)
    assert corpus.speakers == ("F01", "jw11")
    assert {r.raw_units for r in corpus} == {"normalized"}
    for rec in corpus:
        for k, name in enumerate(PARAMETERS):
            lo, hi = (-1.0, 1.0) if name == "lip_protrusion" else (0.0, 1.0)
            assert lo <= rec.measured.values[:, k].min() and rec.measured.values[:, k].max() <= hi
    f01 = next(r for r in corpus if r.speaker == "F01")
    # closure anchors 0 (up to interpolating between clipped frames)
    assert float(np.median(_at(f01, {"b", "p", "m"})[:, OPEN])) == pytest.approx(0.0, abs=0.02)
    assert _at(f01, {"ɑː", "æ"})[:, OPEN].min() > 0.3
    # jw11 says only "sasasa": no bilabials to anchor closure, and the notes say so
    assert any("jw11" in n and "no bilabial" in n for n in corpus.notes)
    jw = next(r for r in corpus if r.speaker == "jw11")
    assert (_at(jw, {"a"})[:, JAW] > 0.5).all() and (_at(jw, {"s"})[:, JAW] < 0.3).all()


@needs_samples
def test_loader_errors_name_the_file(tmp_path: Path) -> None:
    lonely = tmp_path / "jw11_tp005.txy"
    shutil.copy(XRMB, lonely)
    with pytest.raises(ValueError, match=r"jw11_tp005\.lab"):
        load_xrmb(lonely)
    broken = tmp_path / "x_1.txy"
    broken.write_text("0\t1\t2\n")
    with pytest.raises(ValueError, match="x_1.txy.*columns"):
        read_txy(broken)
    unknown = tmp_path / "x_1.dat"
    unknown.write_text("")
    with pytest.raises(ValueError, match="cannot tell the corpus format of .*x_1.dat"):
        load_corpus(unknown)
    not_mat = tmp_path / "F9_x.mat"
    not_mat.write_bytes(b"not a matlab file")
    with pytest.raises(ValueError, match="F9_x.mat"):
        load_haskins(not_mat)
