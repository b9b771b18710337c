"""Vowel-midpoint tables (XRMB JW12 layout), and several corpora loaded as one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.corpora.midpoints import COLUMNS, is_midpoint_table, load_midpoints
from tests.synthesis.corpus_data import EXTRA, JW12, SAMPLES, needs_extra, needs_samples

OPEN, PROT, RAISE, JAW = range(4)

HEADER = ",".join(COLUMNS) + ",T1x,F1"


def _row(pre: str, lab: str, nex: str, ul: tuple, ll: tuple, mni: tuple, t4: tuple) -> str:  # type: ignore[type-arg]
    values = [*ul, *ll, *mni, *t4]
    return ",".join(["S9", "S9_TP001", pre, lab, nex, "0.1", *map(str, values), "1.0", "500"])


def test_a_small_table_by_hand(tmp_path: Path) -> None:
    table = tmp_path / "s9_midpoints.csv"
    rows = [
        # lips 30 mm apart in y, upper lip 2 mm more anterior than the lower; jaw at -10
        _row("P", "AA1", "T", (10, 12), (8, -18), (0, -10), (-50, 5)),
        _row("sp", "IY1", "N", (10, 11), (8, -9), (0, -5), (-50, 6)),
        _row("W", "UW1", "sp", (14, 11), (12, -9), (0, -6), (-50, 6)),
        "S9,S9_TP002,T,AA1,T,0.1,,1,2,3,4,5,6,7,1,1",  # a missing pellet value: skipped
    ]
    table.write_text(HEADER + "\n" + "\n".join(rows) + "\n", encoding="utf-8")
    assert is_midpoint_table(table)
    sets, notes = load_midpoints(table)
    assert len(sets) == 1 and sets[0].speaker == "S9" and len(sets[0]) == 3
    assert "1 rows with missing values skipped" in notes[0]
    a, i, u = sets[0].tokens
    assert (a.previous, a.vowel, a.following) == ("p", "ɑː", "t")
    assert (i.previous, u.following, u.previous) == ("sil", "sil", "w")
    # by hand: aperture |UL - LL| = hypot(2, 30); protrusion = mean x = 9 (lips anterior to
    # T4, so x grows forwards); raise = UL y = 12; jaw lowering = -MNI y = 10
    np.testing.assert_allclose(a.raw, (np.hypot(2.0, 30.0), 9.0, 12.0, 10.0))
    assert u.raw[PROT] > i.raw[PROT] and a.raw[OPEN] > i.raw[OPEN]
    # in a directory it is told from a track CSV by its header, and loads as token sets
    corpus_dir = tmp_path / "corpus"
    corpus_dir.mkdir()
    table.rename(corpus_dir / table.name)
    with pytest.raises(ValueError, match="no trajectory recordings"):
        from synthesis.evaluation import evaluate

        evaluate(load_corpus(corpus_dir), "cohen-massaro")
    assert len(load_corpus(corpus_dir).token_sets[0]) == 3


def test_bad_labels_name_the_line(tmp_path: Path) -> None:
    table = tmp_path / "bad.csv"
    table.write_text(
        HEADER + "\n" + _row("P", "XX1", "T", (1, 2), (1, -2), (0, -1), (-5, 0)) + "\n"
    )
    with pytest.raises(ValueError, match="bad.csv line 2.*XX1"):
        load_midpoints(table)
    table.write_text(HEADER + "\n" + _row("P", "T", "T", (1, 2), (1, -2), (0, -1), (-5, 0)) + "\n")
    with pytest.raises(ValueError, match="not a vowel"):
        load_midpoints(table)


@needs_extra
def test_the_shared_jw12_table() -> None:
    sets, notes = load_midpoints(JW12)
    assert notes == [] and len(sets) == 1
    jw = sets[0]
    assert jw.speaker == "JW12" and len(jw) == 945 and len(jw.recordings) == 51
    raw = jw.raw
    by_vowel = {v: raw[[t.vowel == v for t in jw.tokens]] for v in ("ɑː", "iː", "uː")}
    # physics of lips and jaw: the open vowel opens lips and jaw most, u protrudes most
    assert by_vowel["ɑː"][:, OPEN].mean() > by_vowel["iː"][:, OPEN].mean() + 1.5
    assert by_vowel["ɑː"][:, JAW].mean() > by_vowel["iː"][:, JAW].mean() + 3
    assert by_vowel["uː"][:, PROT].mean() > by_vowel["iː"][:, PROT].mean() + 1


@needs_samples
@needs_extra
def test_two_folders_load_as_one_corpus_with_one_normalization_per_speaker() -> None:
    both = load_corpus([SAMPLES, EXTRA])
    assert [r.name for r in both] == ["F01_B01_S01_R01_F", "F01_B01_S01_R01_N", "jw11_tp005"]
    assert both.speakers == ("F01", "jw11", "JW12") and len(both.token_sets) == 1
    alone = load_corpus(SAMPLES)
    # F01's scale now comes from both of its recordings, not from the normal rate alone
    assert both.normalization["F01"].n_frames == sum(
        len(r.measured) for r in both if r.speaker == "F01"
    )
    assert both.normalization["F01"].n_frames > alone.normalization["F01"].n_frames
    assert [r.unanchored for r in both] == [frozenset(), frozenset(), frozenset({"lip_opening"})]
