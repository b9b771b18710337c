"""Is the text in the language the aligner was told? Letters and function words, as data.

A text in another language than ``--lang`` would be synthesized with the wrong rules and
aligned to nonsense, so it is refused before any audio is read. Two signs, both cheap:

- **letters** the language's alphabet lacks (Cyrillic in a Czech text, ``ł`` or ``ß``): more
  than :data:`FOREIGN_LETTER_SHARE` of the words carrying one;
- **function words**: the most frequent short words of each language below (hand-picked from
  the top of standard frequency lists: the articles, pronouns, prepositions and conjunctions
  every grammar of the language lists). When another language's function words cover clearly
  more of the text than the chosen language's, the text is that language.

Languages without a table here (any other espeak-ng voice) are not checked.
"""

from __future__ import annotations

from synthesis.align.words import tokens

FOREIGN_LETTER_SHARE = 0.3
MIN_WORDS_FOR_FUNCTION_WORDS = 4

ALPHABETS: dict[str, str] = {
    "cs": "aábcčdďeéěfghiíjklmnňoópqrřsštťuúůvwxyýzž",
    "sk": "aáäbcčdďeéfghiíjklĺľmnňoóôpqrŕsštťuúvwxyýzž",
    "en": "abcdefghijklmnopqrstuvwxyz",
    "de": "abcdefghijklmnopqrstuvwxyzäöüß",
    "pl": "aąbcćdeęfghijklłmnńoóprsśtuwyzźż" + "qvx",
    "fr": "abcdefghijklmnopqrstuvwxyzàâæçéèêëîïôœùûüÿ",
    "es": "abcdefghijklmnñopqrstuvwxyzáéíóúü",
    "it": "abcdefghijklmnopqrstuvwxyzàèéìíîòóùú",
}
"""Letters of each language (lower case); digits are always allowed."""

LANGUAGE_NAMES: dict[str, str] = {
    "cs": "Czech",
    "sk": "Slovak",
    "en": "English",
    "de": "German",
    "pl": "Polish",
    "fr": "French",
    "es": "Spanish",
    "it": "Italian",
}


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


FUNCTION_WORDS: dict[str, frozenset[str]] = {
    "cs": _words(
        "a i k o s u v z se si je to na že ve za do od po pro jak ale už jsem jsou byl "
        "bylo tak ten ta co by jako kde když není nebo než jen také mi mě mu jeho její"
    ),
    "sk": _words(
        "a i k o s u v z sa si je to na že vo za do od po pre ako ale už som sú bol "
        "bolo tak ten tá čo by kde keď nie alebo len aj mi ma mu jeho jej"
    ),
    "en": _words(
        "the a an and or of to in on at by for with from is are was were be it this that "
        "he she they we you i not but as his her their have has had do does will would"
    ),
    "de": _words(
        "der die das ein eine und oder von zu in im an am auf mit für ist sind war waren "
        "es ich du er sie wir nicht aber den dem des sich auch noch wie"
    ),
    "pl": _words(
        "i w z na do nie się że to jest jak ale o od po przez dla czy tak już jego jej "
        "ten ta są był było też ze we co"
    ),
    "fr": _words(
        "le la les un une des et ou de du à au aux en dans sur pour avec par est sont "
        "était il elle ils nous vous je ne pas mais que qui ce cette"
    ),
    "es": _words(
        "el la los las un una unos y o de del a al en con por para es son era fue "
        "él ella yo no pero que se su sus lo"
    ),
    "it": _words(
        "il lo la i gli le un una e o di del della a al in con per è sono era io lui "
        "lei non ma che chi si suo sua"
    ),
}


def _base(language: str) -> str:
    return language.split("-", 1)[0].lower()


def language_problem(text: str, language: str) -> str | None:
    """Why ``text`` is not in ``language`` (an espeak-ng voice name, e.g. ``cs``, ``en-us``),
    or ``None`` when nothing says so (or the language has no table)."""
    base = _base(language)
    words = [w.lower() for _, _, w in tokens(text)]
    if not words or base not in ALPHABETS:
        return None
    name = LANGUAGE_NAMES.get(base, base)
    alphabet = set(ALPHABETS[base])
    foreign = [w for w in words if any(ch.isalpha() and ch not in alphabet for ch in w)]
    if len(foreign) > FOREIGN_LETTER_SHARE * len(words):
        letters = sorted({ch for w in foreign for ch in w if ch.isalpha() and ch not in alphabet})
        guess = _guess_by_letters(words)
        where = f" (it reads as {LANGUAGE_NAMES[guess]}: try --lang {guess})" if guess else ""
        return (
            f"{len(foreign)} of {len(words)} words use letters {name} does not have "
            f"({''.join(letters[:8])}), e.g. {foreign[0]!r}{where}; give {name} text or "
            f"the --lang of the text"
        )
    if len(words) < MIN_WORDS_FOR_FUNCTION_WORDS:
        return None
    shares = {
        lang: sum(w in table for w in words) / len(words) for lang, table in FUNCTION_WORDS.items()
    }
    best = max(shares, key=lambda k: shares[k])
    own = shares.get(base, 0.0)
    if best != base and shares[best] >= 0.2 and shares[best] >= 2 * own + 0.1:
        hits = sorted({w for w in words if w in FUNCTION_WORDS[best]})
        return (
            f"the text reads as {LANGUAGE_NAMES[best]} ({', '.join(hits[:5])}), not {name}; "
            f"give --lang {best} (or an espeak-ng voice of it) or {name} text"
        )
    return None


def _guess_by_letters(words: list[str]) -> str | None:
    """The language whose alphabet covers every letter of ``words``, if exactly one
    (preferring the one whose function words cover most) does."""
    letters = {ch for w in words for ch in w if ch.isalpha()}
    fits = [lang for lang, abc in ALPHABETS.items() if letters <= set(abc)]
    if not fits:
        return None
    return max(fits, key=lambda lang: sum(w in FUNCTION_WORDS[lang] for w in words))
