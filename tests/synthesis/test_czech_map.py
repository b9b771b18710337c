"""The English -> Czech phone map: complete, onto Czech phones, reasoned, and length-blind."""

from __future__ import annotations

import pytest

from synthesis import inventory
from synthesis.inventory.czech_map import ENGLISH_TO_CZECH, czech_equivalent, target_key
from synthesis.models.cm_params import fit_class

CZECH = set(inventory.symbols("cs"))
ENGLISH = set(inventory.symbols("en"))


def test_every_english_only_phone_is_mapped_or_says_why_not() -> None:
    missing = sorted(ENGLISH - CZECH - set(ENGLISH_TO_CZECH))
    assert missing == []
    for symbol, (czech, reason) in ENGLISH_TO_CZECH.items():
        assert inventory.get(symbol).symbol == symbol, symbol  # canonical spellings only
        assert czech is None or czech in CZECH, (symbol, czech)
        assert len(reason) > 20, symbol  # a reason, not a placeholder


@pytest.mark.parametrize(
    ("symbol", "key"),
    [
        ("aː", "a"), ("a", "a"), ("ɑː", "a"), ("ʌ", "a"), ("iː", "i"), ("ɪ", "i"),
        ("ɛ", "e"), ("uː", "u"), ("ʊ", "u"), ("ɫ", "l"), ("ɾ", "r"), ("n̩", "n"),
        ("o͡ʊ", "o͡ʊ"), ("ə͡ʊ", "o͡ʊ"), ("r̝", "r̝"), ("sil", "sil"),
        ("æ", "æ"), ("ɹ", "ɹ"), ("ð", "ð"), ("ɔː", "ɔ"), ("w", "w"),
    ],
)  # fmt: skip
def test_target_keys(symbol: str, key: str) -> None:
    assert target_key(symbol) == key


def test_a_phone_with_no_czech_counterpart_never_shares_a_czech_class() -> None:
    # American ɔ is low and weakly rounded; it must not move Czech o through their class.
    assert czech_equivalent("ɔː") == "ɔː"
    assert fit_class(target_key("ɔː")) != fit_class(target_key("o"))
    assert fit_class(target_key("ɑː")) == fit_class("a")  # mapped: the same phone
    for symbol in CZECH:
        assert not fit_class(target_key(symbol)).endswith("[en]"), symbol
