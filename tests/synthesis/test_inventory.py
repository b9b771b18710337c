"""The phone inventory: coverage, canonical spellings, classes, ARPAbet mapping, errors."""

from __future__ import annotations

import pytest

from synthesis import inventory as inv
from synthesis.inventory.arpabet import ARPABET, arpabet_to_ipa, is_arpabet
from synthesis.types import PAUSE

# Czech orthography -> IPA (Šimáčková et al. 2012), written out by hand.
CZECH_LETTERS = {
    "a": "a", "á": "aː", "e": "e", "é": "eː", "i": "i", "í": "iː", "o": "o", "ó": "oː",
    "u": "u", "ú": "uː", "ou": "o͡ʊ", "au": "a͡ʊ", "eu": "e͡ʊ", "ej": "e͡ɪ",
    "ř": "r̝", "ř (voiceless)": "r̝̊", "ň": "ɲ", "ť": "c", "ď": "ɟ", "ch": "x", "h": "ɦ",
    "c": "t͡s", "č": "t͡ʃ", "dž": "d͡ʒ", "š": "ʃ", "ž": "ʒ", "glottal stop": "ʔ",
    "r": "r", "l": "l", "j": "j", "v": "v", "f": "f", "s": "s", "z": "z", "k": "k", "g": "ɡ",
    "p": "p", "b": "b", "t": "t", "d": "d", "m": "m", "n": "n", "syllabic r": "r̩",
    "syllabic l": "l̩", "n before k": "ŋ",
}  # fmt: skip

# Phone names espeak-ng 1.52 emitted on this machine (cs, en, en-us voices, IPA mode).
ESPEAK_OUTPUT = [
    "ˈa", "aː", "ˈaʊ", "e", "eː", "ˈeʊ", "eɪ", "i", "ˈiː", "o", "ˈoʊ", "oː", "u", "ˈuː",
    "r̝", "r̝̊", "x", "c", "ɟ", "ɲ", "ts", "tʃ", "dʒ", "dʑ", "h", "r̩", "l̩", "ŋ", "ɡ", "j",
    "ð", "ə", "ɜː", "ɪ", "ɒ", "ɔː", "ʌ", "ɐ", "ɑː", "əʊ", "aɪ", "aɪə", "ɔɪ", "iə", "eə", "ʊə",
    "əl", "θ", "ɹ", "w", "æ", "ɚ", "ɾ", "n̩", "ʔ", "ɑːɹ", "ɔːɹ", "ɛɹ", "ɪɹ", "ʊɹ", "aɪɚ", "oʊ",
]  # fmt: skip

# Phones labelled in the Haskins HPRC sample (F01_B01_S01_R01_N.mat).
HASKINS_LABELS = [
    "sp", "DH", "AH0", "B", "ER1", "CH", "K", "N", "UW1", "S", "L", "IH1", "D", "AA1", "DH", "M",
    "P", "AE1", "NG",
]  # fmt: skip


@pytest.mark.parametrize("letter", sorted(CZECH_LETTERS))
def test_czech_coverage(letter: str) -> None:
    symbol = CZECH_LETTERS[letter]
    assert inv.is_known(symbol), letter
    assert symbol in inv.symbols("cs"), letter


@pytest.mark.parametrize("raw", ESPEAK_OUTPUT)
def test_espeak_symbols_are_known(raw: str) -> None:
    info = inv.get(raw)
    assert "ˈ" not in info.symbol
    assert info.symbol == inv.canonical(raw)


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        ("ts", "t͡s"), ("tʃ", "t͡ʃ"), ("dʒ", "d͡ʒ"), ("dz", "d͡z"), ("ʦ", "t͡s"), ("ʧ", "t͡ʃ"),
        ("t͜s", "t͡s"), ("oʊ", "o͡ʊ"), ("aʊ", "a͡ʊ"), ("eʊ", "e͡ʊ"), ("eɪ", "e͡ɪ"), ("aɪ", "a͡ɪ"),
        ("ɔɪ", "ɔ͡ɪ"), ("ˈaː", "aː"), ("ˌo", "o"), ("a:", "aː"), ("g", "ɡ"), ("h", "ɦ"),
        ("ɦ", "ɦ"), ("sil", PAUSE), ("sp", PAUSE), ("pau", PAUSE), ("", PAUSE), ("SIL", PAUSE),
        (" r̝ ", "r̝"), ("əl", "l̩"),
    ],
)  # fmt: skip
def test_canonical(raw: str, expected: str) -> None:
    assert inv.canonical(raw) == expected


def test_r_caron_stays_distinct_from_r() -> None:
    rz, r = inv.get("r̝"), inv.get("r")
    assert rz.symbol != r.symbol
    assert dict(rz.features) != dict(r.features)
    assert rz.has("trill") and rz.has("fricative")
    assert r.has("trill") and not r.has("fricative")
    assert inv.get("r̝̊").has("fricative") and not inv.get("r̝̊").has("voiced")


@pytest.mark.parametrize(
    ("symbol", "cls", "expected"),
    [
        ("p", "bilabial_stop", True), ("b", "bilabial_stop", True), ("m", "bilabial_stop", True),
        ("f", "bilabial_stop", False), ("f", "labiodental", True), ("v", "labiodental", True),
        ("ɱ", "labiodental", True), ("ɱ", "bilabial", False), ("w", "bilabial", False),
        ("w", "rounded", True), ("u", "rounded", True), ("o", "rounded", True),
        ("i", "rounded", False), ("a", "low", True), ("i", "high", True), ("e", "mid", True),
        ("s", "fricative", True), ("x", "fricative", True), ("ɦ", "fricative", True),
        ("ɦ", "glottal", True), ("ʔ", "stop", True), ("ʔ", "glottal", True),
        ("t͡s", "affricate", True), ("t͡s", "fricative", False), ("t͡ʃ", "post_alveolar", True),
        ("ʃ", "post_alveolar", True), ("ʒ", "post_alveolar", True), ("s", "post_alveolar", False),
        ("c", "palatal", True), ("ɟ", "palatal", True), ("ɲ", "nasal", True), ("k", "velar", True),
        ("ɡ", "velar", True), ("j", "approximant", True), ("l", "lateral", True),
        ("aː", "long", True), ("a", "long", False), ("o͡ʊ", "diphthong", True),
        ("o͡ʊ", "rounded", True), ("a͡ʊ", "rounded", True), ("e͡ɪ", "rounded", False),
        ("b", "voiced", True), ("p", "voiced", False), ("r̩", "syllabic", True),
        ("ə", "central", True), (PAUSE, "pause", True), (PAUSE, "vowel", False),
    ],
)  # fmt: skip
def test_classes(symbol: str, cls: str, expected: bool) -> None:
    assert inv.get(symbol).has(cls) is expected


@pytest.mark.parametrize("symbol", inv.symbols())
def test_every_phone_is_exactly_one_of_vowel_consonant_pause(symbol: str) -> None:
    info = inv.get(symbol)
    kinds = [c for c in ("vowel", "consonant", "pause") if info.has(c)]
    assert len(kinds) == 1, (symbol, info.classes)
    if info.has("vowel"):
        assert sum(info.has(h) for h in ("high", "mid", "low")) == 1, symbol
    if info.has("consonant"):
        places = ("labial", "dental", "alveolar", "post_alveolar", "palatal", "velar", "glottal")
        assert any(info.has(p) for p in places), symbol


def test_unknown_phone_error_names_the_phone() -> None:
    with pytest.raises(inv.UnknownPhoneError, match="ʘ") as err:
        inv.get("ʘ")
    assert isinstance(err.value, ValueError)
    assert err.value.symbol == "ʘ"
    assert not inv.is_known("ʘ")
    with pytest.raises(ValueError, match="bilabal"):
        inv.get("p").has("bilabal")


def test_symbols_per_language() -> None:
    cs, en, every = inv.symbols("cs"), inv.symbols("en-us"), inv.symbols()
    assert cs[0] == PAUSE and en[0] == PAUSE
    assert "r̝" in cs and "r̝" not in en
    assert "θ" in en and "θ" not in cs
    assert set(cs) | set(en) == set(every)
    with pytest.raises(ValueError, match="xx"):
        inv.symbols("xx")


def test_arpabet_table_maps_into_the_inventory() -> None:
    for label, symbol in ARPABET.items():
        assert inv.is_known(symbol), (label, symbol)
    assert [arpabet_to_ipa(x) for x in HASKINS_LABELS] == [
        PAUSE, "ð", "ə", "b", "ɝ", "t͡ʃ", "k", "n", "uː", "s", "l", "ɪ", "d", "ɑː", "ð", "m", "p",
        "æ", "ŋ",
    ]  # fmt: skip
    assert arpabet_to_ipa("ah1") == "ʌ" and arpabet_to_ipa("bcl") == "b"
    assert arpabet_to_ipa("h#") == PAUSE
    assert is_arpabet("ZH") and not is_arpabet("r̝")
    with pytest.raises(ValueError, match="XYZ"):
        arpabet_to_ipa("XYZ")
