"""A pure-Python Czech front end: spelling rules to IPA phones, with a simple duration model.

It needs nothing but Python, gives the same phones every time, and has no audio. Use it where
espeak-ng is absent, for tests, or to check espeak-ng's phones against the textbook rules.
The rules and tables are in :mod:`synthesis.frontend.czech_tables`.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Sequence

from synthesis.frontend import czech_tables as T
from synthesis.frontend.base import Backend, FrontendError
from synthesis.frontend.phones import canonical_phones
from synthesis.frontend.text import clean_text
from synthesis.types import PAUSE, Phone, Utterance

_TOKEN = re.compile(r"\d+|[^\W\d_]+|[,;:.!?…–-]")


def number_to_words(n: int) -> str:
    """Czech cardinal for 0 <= n < 10**12 (``21`` → ``dvacet jedna``)."""
    if n < 0 or n >= 10**12:
        raise FrontendError(f"number {n} is out of range for the Czech rules (0 to 10^12 - 1)")
    if n < 10:
        return T.ONES[n]
    if n < 20:
        return T.TEENS[n - 10]
    if n < 100:
        tens, ones = divmod(n, 10)
        return T.TENS[tens] + ("" if ones == 0 else " " + T.ONES[ones])
    if n < 1000:
        hundreds, rest = divmod(n, 100)
        return T.HUNDREDS[hundreds] + ("" if rest == 0 else " " + number_to_words(rest))
    for size, one, few, many in (
        (10**9, "miliarda", "miliardy", "miliard"),
        (10**6, "milion", "miliony", "milionů"),
        (10**3, "tisíc", "tisíce", "tisíc"),
    ):
        if n >= size:
            count, rest = divmod(n, size)
            if count == 1:
                head = one
            elif count < 5:
                word = {2: "dva", 3: "tři", 4: "čtyři"}[count]
                head = f"{'dvě' if size == 10**9 and count == 2 else word} {few}"
            else:
                head = f"{number_to_words(count)} {many}"
            return head + ("" if rest == 0 else " " + number_to_words(rest))
    raise AssertionError(n)


def _letters_to_phones(word: str) -> list[str]:
    word = "".join(T.FOREIGN_LETTERS.get(ch, ch) for ch in word)
    out: list[str] = []
    i = 0
    while i < len(word):
        pair = word[i : i + 2]
        if pair in T.DIGRAPHS:
            out.extend(T.DIGRAPHS[pair])
            i += 2
            continue
        ch = word[i]
        if ch not in T.LETTERS:
            # An accented Latin letter we have no rule for reads as its base letter.
            base = unicodedata.normalize("NFD", ch)[0]
            if base not in T.LETTERS:
                raise FrontendError(
                    f"the Czech rules cannot pronounce {ch!r} in {word!r}; "
                    "use the espeak front end for this text"
                )
            ch = base
        out.extend(T.LETTERS[ch])
        i += 1
    return out


def _syllabic_liquids(phones: list[str]) -> list[str]:
    """r, l between consonants (or after a consonant at the word end) are syllabic (vlk, krk)."""
    out = list(phones)
    for i, ph in enumerate(phones):
        if ph not in ("r", "l"):
            continue
        prev_c = i > 0 and phones[i - 1] not in T.VOWELS
        next_c = i + 1 == len(phones) or phones[i + 1] not in T.VOWELS
        if (prev_c and next_c) or (i == 0 and len(phones) > 1 and phones[1] not in T.VOWELS):
            out[i] = ph + "\u0329"
    return out


def _assimilate(phrase: list[str]) -> list[str]:
    """Regressive voicing assimilation across a phrase, final devoicing at its end, and n → ŋ
    before velars. ``phrase`` is one pause-free run of phones (word boundaries don't block)."""
    out = list(phrase)
    voiced_next: bool | None = False  # the phrase ends in a pause: devoice (Palková §5.4.2)
    for i in range(len(out) - 1, -1, -1):
        ph = out[i]
        if ph in T.OBSTRUENTS:
            if voiced_next is not None:
                if voiced_next and ph in T.VOICE:
                    out[i] = T.VOICE[ph]
                elif not voiced_next and ph in T.DEVOICE:
                    out[i] = T.DEVOICE[ph]
            if ph not in T.NON_TRIGGERS:
                voiced_next = out[i] in T.DEVOICE or out[i] == "r̝"
        else:
            voiced_next = None
        if ph == "n" and i + 1 < len(out) and out[i + 1] in ("k", "g"):
            out[i] = "ŋ"
    return out


def typical_duration(symbol: str) -> float:
    """The class-average duration (seconds) of a phone in any spelling the inventory reads
    (stress marks and missing tie bars are fine). Phones outside the Czech tables take the
    duration of their inventory class (a long vowel, a stop ...); unknown ones a liquid's."""
    from synthesis import inventory

    ph = inventory.canonical(symbol)
    czech = T.VOWELS | T.DIPHTHONGS | T.STOPS | T.AFFRICATES | T.FRICATIVES | T.NASALS
    if ph in czech or ph in ("r̝", "j", "l", "r") or not inventory.is_known(ph):
        return _duration(ph)
    classes = inventory.get(ph).classes
    for cls, key in (
        ("diphthong", "diphthong"),
        ("long", "long_vowel"),
        ("vowel", "vowel"),
        ("affricate", "affricate"),
        ("stop", "stop"),
        ("fricative", "fricative"),
        ("nasal", "nasal"),
    ):
        if cls in classes:
            return T.DURATION[key]
    return _duration(ph)


def _duration(ph: str) -> float:
    if ph in T.DIPHTHONGS:
        return T.DURATION["diphthong"]
    if ph in T.LONG_VOWELS:
        return T.DURATION["long_vowel"]
    if ph in T.VOWELS:
        return T.DURATION["vowel"]
    if ph.endswith("\u0329"):
        return T.DURATION["syllabic"]
    if ph in T.AFFRICATES:
        return T.DURATION["affricate"]
    if ph in T.STOPS:
        return T.DURATION["stop"]
    if ph == "r̝":
        return T.DURATION["trill_fricative"]
    if ph in T.FRICATIVES:
        return T.DURATION["fricative"]
    if ph in T.NASALS:
        return T.DURATION["nasal"]
    if ph == "j":
        return T.DURATION["glide"]
    return T.DURATION["liquid"]


def transcribe(text: str) -> list[tuple[str, float]]:
    """Czech ``text`` → ``(symbol, duration)`` pairs, pauses included, before canonicalization.

    Digits are read as Czech cardinals; punctuation gives pauses; the timeline starts and ends
    with a pause.
    """
    text = clean_text(text)
    phrases: list[tuple[list[list[str]], float]] = []  # (words, pause after)
    words: list[list[str]] = []
    for tok in _TOKEN.findall(text.lower()):
        if tok in T.PAUSE_AFTER:
            if words:
                phrases.append((words, T.PAUSE_AFTER[tok]))
                words = []
            continue
        spoken = number_to_words(int(tok)) if tok.isdigit() else tok
        words.extend(_syllabic_liquids(_letters_to_phones(w)) for w in spoken.split())
    if words:
        phrases.append((words, T.TRAILING_PAUSE))
    if not phrases:
        raise FrontendError("text has no Czech words to say; give words to say")
    out: list[tuple[str, float]] = [(PAUSE, T.LEADING_PAUSE)]
    for phrase_words, pause in phrases:
        flat = _assimilate([ph for w in phrase_words for ph in w])
        starts = {0}
        pos = 0
        for w in phrase_words[:-1]:
            pos += len(w)
            starts.add(pos)
        durations = [_duration(ph) for ph in flat]
        _apply_prosody(flat, durations, starts)
        out.extend(zip(flat, durations, strict=True))
        out.append((PAUSE, pause))
    return out


def _apply_prosody(phones: Sequence[str], durations: list[float], word_starts: set[int]) -> None:
    nucleus = [i for i, ph in enumerate(phones) if ph in T.VOWELS or ph.endswith("\u0329")]
    for start in word_starts:
        first = next((i for i in nucleus if i >= start), None)
        if first is not None:
            durations[first] *= T.STRESS_FACTOR
    if nucleus:
        durations[nucleus[-1]] *= T.FINAL_LENGTHENING


class CzechRulesBackend(Backend):
    """Rule-based Czech grapheme-to-phoneme with a class-average duration model (no audio)."""

    name = "czech-rules"

    def __init__(self, rate: float = 1.0) -> None:
        if not rate > 0:
            raise ValueError(f"speaking rate must be positive, got {rate}")
        self.rate = rate

    @classmethod
    def is_available(cls) -> bool:
        return True

    def supported_languages(self) -> tuple[str, ...]:
        return ("cs",)

    def utterance(self, text: str, language: str = "cs") -> Utterance:
        """Transcribe ``text`` and lay the phones end to end from t = 0."""
        self.check_language(language)
        phones: list[Phone] = []
        t = 0.0
        for symbol, duration in transcribe(text):
            end = t + duration / self.rate
            phones.append(Phone(symbol, t, end))
            t = end
        return Utterance(
            text=text,
            language=language,
            phones=tuple(canonical_phones(phones, source="czech rules")),
        )
