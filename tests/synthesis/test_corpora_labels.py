"""Corpus labels: IPA or ARPAbet/TIMIT, closures merged, gaps filled, errors named."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthesis.corpora.labels import choose_alphabet, read_labels
from synthesis.frontend import write_label_file
from synthesis.types import PAUSE, Phone


def test_alphabet_is_detected() -> None:
    assert choose_alphabet(["sil", "s", "a", "s"]) == "ipa"  # XRMB 'sasasa'
    assert choose_alphabet(["h#", "dh", "ax", "bcl", "b"]) == "arpabet"
    assert choose_alphabet(["SP", "DH", "AH0", "B", "ER1"]) == "arpabet"
    assert choose_alphabet(["s", "t", "m"]) == "ipa"  # the same either way
    assert choose_alphabet(["t͡s", "r̝", "iː"]) == "ipa"


def test_timit_labels_become_inventory_phones(tmp_path: Path) -> None:
    lab = tmp_path / "u.lab"
    lab.write_text(
        "0.00 0.10 h#\n0.10 0.15 dcl\n0.15 0.18 d\n0.18 0.30 ih\n0.30 0.35 tcl\n"
        "0.35 0.40 t\n0.50 0.60 ay\n0.60 0.70 breath\n"
    )
    phones = read_labels(lab)
    assert [p.symbol for p in phones] == [PAUSE, "d", "ɪ", "t", PAUSE, "a͡ɪ", PAUSE]
    assert phones[1] == Phone("d", 0.10, 0.18)  # closure + release, one phone
    assert phones[4] == Phone(PAUSE, 0.40, 0.50)  # the unlabelled gap is a pause
    with pytest.raises(ValueError, match="'h#'.*use alphabet 'arpabet'"):
        read_labels(lab, alphabet="ipa")  # 'ih' is no IPA phone


def test_ipa_labels_and_textgrid(tmp_path: Path) -> None:
    phones = (Phone(PAUSE, 0.0, 0.1), Phone("r̝", 0.1, 0.2), Phone("eː", 0.2, 0.4))
    write_label_file(phones, tmp_path / "a.lab")
    write_label_file(phones, tmp_path / "a.TextGrid")
    assert read_labels(tmp_path / "a.lab") == phones
    assert read_labels(tmp_path / "a.TextGrid") == phones


def test_bad_labels_are_named(tmp_path: Path) -> None:
    bad = tmp_path / "b.lab"
    bad.write_text("0 0.1 sil\n0.1 x\n")
    with pytest.raises(ValueError, match=r"b\.lab, line 2"):
        read_labels(bad)
    unknown = tmp_path / "c.lab"
    unknown.write_text("0 0.1 sil\n0.1 0.2 ʘ\n")
    with pytest.raises(ValueError, match="ʘ"):
        read_labels(unknown)
    with pytest.raises(ValueError, match="does not exist"):
        read_labels(tmp_path / "none.lab")
