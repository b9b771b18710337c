"""The phone inventory as data: which symbols exist, how they are spelled, where panphon is wrong.

Sources:

- Czech: Šimáčková, Podlipský & Chládková, "Czech spoken in Bohemia and Moravia", JIPA 42(2),
  2012 (the Czech phone set, ř as a raised alveolar non-sonorant trill, the diphthongs ou, au,
  eu), and the symbols espeak-ng 1.52 emits for its ``cs`` voice (listed in
  ``/work/shared/NOTES.md``: ``r̝ r̝̊ x c ɟ ɲ ts tʃ dʒ dʑ h r̩ l̩ oʊ aʊ eʊ eɪ`` and long vowels).
- English: the IPA symbols espeak-ng emits for ``en`` and ``en-us`` (``əʊ aɪə ɪɹ ɚ ɾ n̩`` ...),
  and the ARPAbet/TIMIT labels mapped in :mod:`synthesis.inventory.arpabet`.
- Features: panphon 0.22 (Mortensen et al., "PanPhon", COLING 2016). Its vectors are used as
  they are, except for the overrides below, each with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

TIE = "\u0361"
"""The combining double inverted breve (tie bar) joining the parts of affricates and diphthongs."""

# --- symbol lists -----------------------------------------------------------------------------

CZECH_VOWELS: tuple[str, ...] = (
    "a", "aː", "e", "eː", "ɛ", "ɛː", "i", "iː", "ɪ", "o", "oː", "u", "uː", "ə",
)  # fmt: skip
"""Czech monophthongs. espeak writes Czech e as ``e``; other transcriptions use ``ɛ`` and ``ɪ``."""

CZECH_DIPHTHONGS: tuple[str, ...] = ("o͡ʊ", "a͡ʊ", "e͡ʊ", "e͡ɪ")
"""ou, au, eu, and ej as espeak emits it (``eɪ``)."""

CZECH_CONSONANTS: tuple[str, ...] = (
    "p", "b", "t", "d", "c", "ɟ", "k", "ɡ", "ʔ",
    "m", "ɱ", "n", "ɲ", "ŋ",
    "f", "v", "s", "z", "ʃ", "ʒ", "x", "ɣ", "ɦ",
    "t͡s", "d͡z", "t͡ʃ", "d͡ʒ", "d͡ʑ",
    "r", "r̝", "r̝̊", "r̩", "l", "l̩", "m̩", "j",
)  # fmt: skip
"""Czech consonants: ť = c, ď = ɟ, ň = ɲ, ch = x, h = ɦ, ř = r̝ (voiceless r̝̊), c = t͡s, č = t͡ʃ,
syllabic r̩ l̩ m̩, the allophones ɱ (before f v), ŋ (before k g), ɣ (voiced ch) and the glottal
stop ʔ before word-initial vowels."""

ENGLISH_VOWELS: tuple[str, ...] = (
    "i", "iː", "ɪ", "e", "ɛ", "æ", "a", "ɐ", "ʌ", "ə", "ɚ", "ɜ", "ɜː", "ɝ",
    "ɑ", "ɑː", "ɒ", "ɔ", "ɔː", "ʊ", "u", "uː",
)  # fmt: skip
"""English monophthongs (British and American, as espeak and ARPAbet give them)."""

ENGLISH_DIPHTHONGS: tuple[str, ...] = (
    "e͡ɪ", "a͡ɪ", "ɔ͡ɪ", "o͡ʊ", "ə͡ʊ", "a͡ʊ", "ɪ͡ə", "i͡ə", "e͡ə", "ʊ͡ə",
    "a͡ɪ͡ə", "a͡ɪ͡ɚ", "ɑː͡ɹ", "ɔː͡ɹ", "ɛ͡ɹ", "ɪ͡ɹ", "ʊ͡ɹ",
)  # fmt: skip
"""English diphthongs, triphthongs and the r-coloured vowels espeak ``en-us`` emits as one
phoneme (``ɪɹ``, ``ɑːɹ`` ...). They are single phones here, joined by tie bars."""

ENGLISH_CONSONANTS: tuple[str, ...] = (
    "p", "b", "t", "d", "k", "ɡ", "ʔ", "m", "n", "ŋ",
    "f", "v", "θ", "ð", "s", "z", "ʃ", "ʒ", "ɦ",
    "t͡ʃ", "d͡ʒ", "ɹ", "l", "ɫ", "w", "ʍ", "j", "ɾ", "n̩", "l̩", "m̩",
)  # fmt: skip
"""English consonants. English h is written ``ɦ`` too (see :data:`ALIASES`)."""

LANGUAGES: dict[str, tuple[str, ...]] = {
    "cs": CZECH_VOWELS + CZECH_DIPHTHONGS + CZECH_CONSONANTS,
    "en": ENGLISH_VOWELS + ENGLISH_DIPHTHONGS + ENGLISH_CONSONANTS,
}
"""The symbols each language uses (a phone may belong to both)."""

# --- spellings --------------------------------------------------------------------------------

STRIPPED: frozenset[str] = frozenset({"ˈ", "ˌ", "'", ",", ".", "ˑ", "%", "=", "\u200d"})
"""Stress, syllable and half-length marks: prosody, not segments; removed before lookup."""

CHARACTER_SPELLINGS: dict[str, str] = {
    "g": "ɡ",  # ASCII g; IPA uses U+0261
    ":": "ː",
    "\u035c": TIE,  # undertie, as some transcriptions join affricates
    "ʦ": "t͡s",
    "ʣ": "d͡z",
    "ʧ": "t͡ʃ",
    "ʤ": "d͡ʒ",
    "ʨ": "t͡ɕ",
    "ʥ": "d͡ʑ",
}
"""Single characters with a preferred spelling."""

ALIASES: dict[str, str] = {
    "h": "ɦ",  # Czech h is the voiced glottal fricative; espeak writes h. English h shares
    # the symbol: voicing of a glottal fricative has no visible articulation.
    "əl": "l̩",  # espeak en writes syllabic l as əl
    "ɹ̩": "ɚ",
    "ɝː": "ɝ",
    "ᵻ": "ɪ",  # espeak en-us writes the reduced vowel of "-es", "-ed" (roses, wanted) as ᵻ,
    # a near-close central vowel: the lips and jaw of ɪ.
}
"""Whole-symbol aliases, applied after untied spellings are given their tie bars."""

# --- overrides of panphon ---------------------------------------------------------------------


@dataclass(frozen=True)
class Override:
    """A correction of one phone's panphon vector or derived classes, with its reason."""

    why: str
    features: dict[str, int] = field(default_factory=dict)
    add: frozenset[str] = frozenset()
    remove: frozenset[str] = frozenset()
    base: str | None = None  # take the vector of this symbol (panphon lacks the phone)


OVERRIDES: dict[str, Override] = {
    "r̝": Override(
        "panphon gives r̝ the vector of r. Czech ř is a raised alveolar non-sonorant (fricative) "
        "trill (Šimáčková et al. 2012; Ladefoged & Maddieson 1996, §7.1): son -1, which "
        "also makes it a fricative.",
        features={"son": -1},
        add=frozenset({"trill"}),
    ),
    "r̝̊": Override(
        "voiceless ř (after voiceless consonants, as in 'při'); as r̝ with voi -1.",
        features={"son": -1, "voi": -1},
        add=frozenset({"trill"}),
    ),
    "r": Override(
        "panphon does not separate trill from tap, and its rules would call r an approximant.",
        add=frozenset({"trill"}),
        remove=frozenset({"approximant"}),
    ),
    "r̩": Override(
        "syllabic trill (Czech 'krk'), as r.",
        add=frozenset({"trill"}),
        remove=frozenset({"approximant"}),
    ),
    "ɾ": Override(
        "panphon does not separate tap from trill; ɾ is a tap.",
        add=frozenset({"tap"}),
        remove=frozenset({"approximant"}),
    ),
    "ɦ": Override(
        "panphon marks the glottal fricatives son +1, cons +1; they are fricatives "
        "(voiceless h, voiced ɦ) without a supralaryngeal place.",
        features={"son": -1, "cons": -1},
    ),
    "ʔ": Override(
        "panphon marks ʔ son +1; it is a glottal stop (obstruent).",
        features={"son": -1},
    ),
    "ɱ": Override(
        "panphon's only labiodental cue is strid +1, which nasals lack; ɱ is labiodental.",
        add=frozenset({"labiodental"}),
        remove=frozenset({"bilabial", "bilabial_stop"}),
    ),
    "ʋ": Override(
        "panphon's only labiodental cue is strid +1, which approximants lack.",
        add=frozenset({"labiodental"}),
        remove=frozenset({"bilabial"}),
    ),
    "ɚ": Override(
        "panphon lacks ɚ; it is ə with r-colouring.", base="ə", add=frozenset({"rhotic"})
    ),
    "ɝ": Override(
        "panphon lacks ɝ; it is ɜ with r-colouring.", base="ɜ", add=frozenset({"rhotic"})
    ),
    "ɹ": Override("English r: rhotic, with some lip rounding.", add=frozenset({"rhotic"})),
}
"""Per-phone corrections of panphon, keyed by canonical symbol."""

CENTRAL_VOWELS: frozenset[str] = frozenset({"ə", "ɐ", "ɜ", "ɜː", "ɚ", "ɝ", "ɨ", "ʉ"})
"""panphon marks these back +1; for lip shape they are central (neither spread nor rounded)."""
