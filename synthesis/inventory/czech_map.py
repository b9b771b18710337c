"""English phones of the articulation corpora onto the Czech inventory (a data module).

The measured corpora at hand are American English (Haskins HPRC, Wisconsin XRMB); the product speaks
Czech. A model fitted on English recordings transfers to Czech phones only through an explicit
map: each English phone either **is** a Czech phone for the purposes of lip and jaw
articulation (its occurrences then fit that Czech phone's target and dominance), or it has no
Czech counterpart with the same lip and jaw gesture and keeps its own symbol (its occurrences
are fitted as themselves, they shape the class-level dominance they share, and they never move
a Czech phone's target). The parameters being fitted are lip opening, lip protrusion, upper lip
raise and jaw opening, so the map asks about lips and jaw, not about the tongue or voicing.

Sources for the Czech side: Šimáčková, Podlipský & Chládková, "Czech spoken in Bohemia and
Moravia", JIPA 42(2), 2012 (Czech short i is [ɪ], e is [ɛ], a is open central [a]~[ɐ], o is
[o̞], short u is [ʊ]-like; r is an apical trill, often realized as one tap; no reduced vowel, no
dental fricatives, no labial-velar approximant), and the phones espeak-ng's ``cs`` voice emits
(``a e i o u`` with ``ː``, ``o͡ʊ a͡ʊ e͡ʊ e͡ɪ``). For English: Ladefoged & Johnson, A Course in
Phonetics (7th ed., 2015), ch. 4 and 9 (lip rounding of English r and ʃ, interdental θ ð, the
American flap), and the ARPAbet mapping of :mod:`synthesis.inventory.arpabet`.

Length is not a lip or jaw gesture: a long and a short vowel of the same quality share one
fitted target (:func:`target_key`); their durations stay as the front end gives them.
"""

from __future__ import annotations

from functools import cache

from synthesis import inventory
from synthesis.types import PAUSE

ENGLISH_TO_CZECH: dict[str, tuple[str | None, str]] = {
    # --- vowels -------------------------------------------------------------------------
    "ɪ": ("i", "Czech short i is phonetically [ɪ] (Šimáčková 2012): the same spread, "
          "close-mid front lips and jaw"),
    "ɛ": ("e", "Czech e is [ɛ]: the same open-mid front unrounded vowel"),
    "ɐ": ("a", "near-open central unrounded; Czech a ranges over [a]~[ɐ]"),
    "ʌ": ("a", "American ʌ is a low-mid central-back unrounded vowel; Czech a is the nearest "
          "open unrounded vowel, with the same open jaw and unrounded lips"),
    "ɑ": ("a", "open back unrounded; Czech a is open central unrounded: the same open jaw "
          "and neutral lips, backness is the tongue's"),
    "ɑː": ("a", "as ɑ (ARPAbet AA); length is not a lip or jaw gesture"),
    "ɒ": (None, "open back rounded (British LOT): lower jaw than Czech o [o̞]"),
    "ɔ": (None, "the corpora's American English ɔ (ARPAbet AO) is low and weakly rounded "
          "(near the cot-caught merger), while Czech o is mid and rounded: mapping it would "
          "open Czech o's jaw and unround its lips"),
    "ɔː": (None, "as ɔ (ARPAbet AO); length is not a lip or jaw gesture"),
    "ʊ": ("u", "near-close back rounded; Czech short u is [ʊ]-like"),
    "ə͡ʊ": ("o͡ʊ", "the British GOAT diphthong is Czech ou in lip terms: rounding that grows"),
    "æ": (None, "near-open front: between Czech e and a; mapping it onto either would move "
          "that vowel's jaw target, so it is fitted as itself"),
    "ə": (None, "Czech has no reduced vowel (espeak cs does not emit one)"),
    "ɚ": (None, "r-coloured schwa: the lip rounding of English r, which Czech lacks"),
    "ɝ": (None, "r-coloured vowel: the lip rounding of English r, which Czech lacks"),
    "ɜ": (None, "open-mid central: Czech has no central vowel"),
    "ɜː": (None, "as ɜ: open-mid central, which Czech lacks"),
    "a͡ɪ": (None, "Czech aj is two phones (a + j), not a diphthong"),
    "ɔ͡ɪ": (None, "Czech oj is two phones (o + j)"),
    "a͡ɪ͡ə": (None, "English triphthong, no Czech counterpart"),
    "a͡ɪ͡ɚ": (None, "English r-coloured triphthong"),
    "e͡ə": (None, "English centring diphthong"),
    "i͡ə": (None, "English centring diphthong"),
    "ɪ͡ə": (None, "English centring diphthong"),
    "ʊ͡ə": (None, "English centring diphthong"),
    "ɑː͡ɹ": (None, "r-coloured vowel (espeak en-us)"),
    "ɔː͡ɹ": (None, "r-coloured vowel (espeak en-us)"),
    "ɛ͡ɹ": (None, "r-coloured vowel (espeak en-us)"),
    "ɪ͡ɹ": (None, "r-coloured vowel (espeak en-us)"),
    "ʊ͡ɹ": (None, "r-coloured vowel (espeak en-us)"),
    # --- consonants ---------------------------------------------------------------------
    "ɫ": ("l", "velarized l: the velarization is the tongue's; lips and jaw are those of l"),
    "ɾ": ("r", "the American flap is a single apical tap, which is how Czech r is usually "
          "realized between vowels (Šimáčková 2012)"),
    "n̩": ("n", "syllabic n: the same gesture as n"),
    "ɹ": (None, "English r is produced with lip rounding (Ladefoged & Johnson ch. 4); Czech "
          "r is not, so mapping it would round Czech r"),
    "w": (None, "labial-velar approximant: its lips are u's, but Czech has no such consonant, "
          "and as a consonant it has its own timing"),
    "ʍ": (None, "voiceless w: no Czech counterpart, as w"),
    "θ": (None, "interdental: the tongue between the teeth holds the jaw open; Czech has no "
          "dental fricative"),
    "ð": (None, "voiced interdental: as θ, no Czech counterpart"),
}  # fmt: skip
"""English-only phone -> (Czech phone, reason) or (None, reason) for no lip/jaw counterpart.

Every phone of the English inventory that the Czech inventory lacks has an entry (a test
checks it); a phone both inventories list maps to itself, except where an entry here says
otherwise (``ɪ``, ``ɛ``: the Czech front end writes those vowels ``i`` and ``e``)."""


NOT_TRANSFERRED: dict[str, tuple[str, str]] = {
    "lip_protrusion": (
        "vowel",
        "American English rounds and spreads the lips less than Czech: its /u/ is fronted "
        "and weakly rounded, its /ɪ/ and lax vowels barely spread, and its /ɔ/ is nearly "
        "unrounded (Ladefoged & Johnson ch. 9), while Czech u and o are rounded and i is "
        "spread (Šimáčková 2012). Fitted on these speakers, Czech u would hardly round "
        "(the mouth of 'ušij' as wide as its i). Czech vowels keep the hand table's "
        "protrusion: target, dominance and rates; consonants' protrusion is still fitted",
    ),
}
"""parameter -> (phone class, reason): what English measurements do not set for Czech phones
of that class. The fit leaves those phones' parameters at the hand table, and the rates' shift
common to every phone of that parameter, which would move them too, at zero."""


def transfers(parameter: str, symbol: str) -> bool:
    """Whether English data may move ``parameter`` of the Czech phone ``symbol``
    (:data:`NOT_TRANSFERRED`); phones the Czech inventory lacks always transfer (to
    themselves)."""
    info = inventory.get(symbol)
    rule = NOT_TRANSFERRED.get(parameter)
    if rule is None or "cs" not in info.languages:
        return True
    return not info.has(rule[0])


@cache
def czech_equivalent(symbol: str) -> str:
    """The Czech phone whose lip and jaw gesture ``symbol`` shares, or ``symbol`` itself.

    Any inventory spelling is accepted; an unknown one raises
    :class:`synthesis.inventory.UnknownPhoneError`.
    """
    info = inventory.get(symbol)
    mapped, _reason = ENGLISH_TO_CZECH.get(info.symbol, (None, ""))
    return mapped if mapped is not None else info.symbol


@cache
def target_key(symbol: str) -> str:
    """The fitted-target identity of ``symbol``: its Czech equivalent, length removed.

    ``aː``, ``a``, ``ɑː`` and ``ʌ`` all give ``a``; ``æ`` gives ``æ``; the pause gives the pause.
    """
    czech = czech_equivalent(symbol)
    if czech == PAUSE:
        return czech
    short = czech.replace("ː", "")
    return short if short != czech and inventory.is_known(short) else czech
