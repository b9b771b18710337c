"""Data tables of the Czech rule-based front end: spelling → IPA, voicing pairs, durations.

Sources: the grapheme–phoneme correspondences, palatalization before i/í/ě, regressive
voicing assimilation and final devoicing follow the standard descriptions of Czech
pronunciation (Z. Palková, *Fonetika a fonologie češtiny*, Karolinum 1994, ch. 5–6;
J. Volín, "Fonetika a fonologie", in *Mluvnice současné češtiny* 1, Karolinum 2010). The
symbols are those espeak-ng's Czech voice emits (``e`` not ``ɛ``, ``h`` written ``ɦ``), so both
front ends give the same phones for the same word.

The durations are hand-set class averages (seconds) in the range reported for read Czech
speech at a moderate rate; they make a plausible, deterministic timeline, not a fitted model.
"""

from __future__ import annotations

# Multi-letter spellings first: the converter tries the longest match.
DIGRAPHS: dict[str, tuple[str, ...]] = {
    "ch": ("x",),
    "ou": ("o͡ʊ",),
    "au": ("a͡ʊ",),
    "eu": ("e͡ʊ",),
    # ě after labials is [jɛ], after m [ɲɛ]; after d, t, n it palatalizes them.
    "bě": ("b", "j", "e"),
    "pě": ("p", "j", "e"),
    "vě": ("v", "j", "e"),
    "fě": ("f", "j", "e"),
    "mě": ("m", "ɲ", "e"),
    "dě": ("ɟ", "e"),
    "tě": ("c", "e"),
    "ně": ("ɲ", "e"),
    "di": ("ɟ", "i"),
    "ti": ("c", "i"),
    "ni": ("ɲ", "i"),
    "dí": ("ɟ", "iː"),
    "tí": ("c", "iː"),
    "ní": ("ɲ", "iː"),
}

LETTERS: dict[str, tuple[str, ...]] = {
    "a": ("a",),
    "á": ("aː",),
    "b": ("b",),
    "c": ("t͡s",),
    "č": ("t͡ʃ",),
    "d": ("d",),
    "ď": ("ɟ",),
    "e": ("e",),
    "é": ("eː",),
    "ě": ("j", "e"),
    "f": ("f",),
    "g": ("g",),
    "h": ("ɦ",),
    "i": ("i",),
    "í": ("iː",),
    "j": ("j",),
    "k": ("k",),
    "l": ("l",),
    "m": ("m",),
    "n": ("n",),
    "ň": ("ɲ",),
    "o": ("o",),
    "ó": ("oː",),
    "p": ("p",),
    "q": ("k", "v"),
    "r": ("r",),
    "ř": ("r̝",),
    "s": ("s",),
    "š": ("ʃ",),
    "t": ("t",),
    "ť": ("c",),
    "u": ("u",),
    "ú": ("uː",),
    "ů": ("uː",),
    "v": ("v",),
    "w": ("v",),
    "x": ("k", "s"),
    "y": ("i",),
    "ý": ("iː",),
    "z": ("z",),
    "ž": ("ʒ",),
}

# Foreign letters read the Czech way (loan words and names).
FOREIGN_LETTERS: dict[str, str] = {
    "ä": "e",
    "ö": "e",
    "ü": "i",
    "ß": "s",
    "à": "a",
    "â": "a",
    "è": "e",
    "ê": "e",
    "ë": "e",
    "î": "i",
    "ï": "i",
    "ô": "o",
    "ù": "u",
    "û": "u",
    "ç": "c",
    "ñ": "ň",
    "ł": "l",
    "ľ": "l",
    "ĺ": "l",
    "ŕ": "r",
}

# Voiced obstruent → voiceless partner (Palková 1994, §5.4.2). ř's voiceless variant is
# written with the same symbol here, as espeak-ng does.
DEVOICE: dict[str, str] = {
    "b": "p",
    "d": "t",
    "ɟ": "c",
    "g": "k",
    "v": "f",
    "z": "s",
    "ʒ": "ʃ",
    "ɦ": "x",
    "d͡z": "t͡s",
    "d͡ʒ": "t͡ʃ",
}
VOICE: dict[str, str] = {voiceless: voiced for voiced, voiceless in DEVOICE.items()}

VOWELS = frozenset({"a", "aː", "e", "eː", "i", "iː", "o", "oː", "u", "uː", "o͡ʊ", "a͡ʊ", "e͡ʊ"})
LONG_VOWELS = frozenset({"aː", "eː", "iː", "oː", "uː"})
DIPHTHONGS = frozenset({"o͡ʊ", "a͡ʊ", "e͡ʊ"})
SONORANTS = frozenset({"m", "n", "ɲ", "ŋ", "l", "r", "j", "r̩", "l̩", "m̩"})
OBSTRUENTS = frozenset(DEVOICE) | frozenset(VOICE) | {"r̝"}
# v takes part in assimilation but does not trigger it (kvůli [kv], not [gv]).
NON_TRIGGERS = frozenset({"v", "r̝"})

# Class durations in seconds.
DURATION: dict[str, float] = {
    "vowel": 0.085,
    "long_vowel": 0.150,
    "diphthong": 0.160,
    "syllabic": 0.095,
    "stop": 0.075,
    "affricate": 0.100,
    "fricative": 0.095,
    "nasal": 0.070,
    "liquid": 0.060,
    "trill_fricative": 0.090,
    "glide": 0.060,
}
STOPS = frozenset({"p", "b", "t", "d", "c", "ɟ", "k", "g", "ʔ"})
AFFRICATES = frozenset({"t͡s", "d͡z", "t͡ʃ", "d͡ʒ"})
FRICATIVES = frozenset({"f", "v", "s", "z", "ʃ", "ʒ", "x", "ɦ"})
NASALS = frozenset({"m", "n", "ɲ", "ŋ"})

STRESS_FACTOR = 1.10
"""Lengthening of the vowel in a word's first syllable (Czech stress is word-initial)."""
FINAL_LENGTHENING = 1.35
"""Lengthening of the last syllable's vowel before a pause."""

PAUSE_AFTER: dict[str, float] = {
    ",": 0.20,
    ";": 0.25,
    ":": 0.25,
    "-": 0.15,
    "–": 0.15,
    ".": 0.40,
    "!": 0.40,
    "?": 0.40,
    "…": 0.45,
}
LEADING_PAUSE = 0.10
TRAILING_PAUSE = 0.20

ONES = ("nula", "jedna", "dva", "tři", "čtyři", "pět", "šest", "sedm", "osm", "devět")
TEENS = (
    "deset",
    "jedenáct",
    "dvanáct",
    "třináct",
    "čtrnáct",
    "patnáct",
    "šestnáct",
    "sedmnáct",
    "osmnáct",
    "devatenáct",
)
TENS = (
    "",
    "",
    "dvacet",
    "třicet",
    "čtyřicet",
    "padesát",
    "šedesát",
    "sedmdesát",
    "osmdesát",
    "devadesát",
)
HUNDREDS = (
    "",
    "sto",
    "dvě stě",
    "tři sta",
    "čtyři sta",
    "pět set",
    "šest set",
    "sedm set",
    "osm set",
    "devět set",
)
