"""The inventory phone nearest to a symbol it lacks, by panphon features.

Used where espeak-ng switches language inside a sentence (a foreign word in a Czech text is
spoken with that language's phones): a phone of the other language that the inventory lacks
is shown on the face as its nearest inventory phone instead of losing the sentence.

The distance is a weighted Hamming distance between panphon vectors (-1/0/+1 per feature).
What the face and the servos show is the lips and the jaw, so the features that change them
weigh most: rounding and labiality (the lips), syllabicity and consonantality (vowel or not),
height (the jaw). A symbol of several segments (an affricate or diphthong the inventory
lacks) maps segment by segment and is joined with a tie bar where the inventory has that
composite; otherwise its first segment's nearest phone stands for it.
"""

from __future__ import annotations

from functools import cache

from synthesis.inventory import TIE, _features_of, canonical, get, is_known, symbols

WEIGHTS: dict[str, float] = {
    "round": 3.0,
    "lab": 3.0,
    "syl": 3.0,
    "cons": 2.0,
    "hi": 2.0,
    "lo": 2.0,
}
"""Feature weights of the distance (panphon names); every other feature weighs 1."""


@cache
def _singles() -> tuple[tuple[str, dict[str, int]], ...]:
    """Every one-segment phone of the inventory with its panphon vector, in inventory order."""
    out = []
    for sym in symbols():
        info = get(sym)
        if info.is_pause or info.components or TIE in sym:
            continue
        out.append((sym, dict(info.features)))
    return tuple(out)


def _distance(a: dict[str, int], b: dict[str, int]) -> float:
    return sum(WEIGHTS.get(k, 1.0) * abs(v - b.get(k, 0)) for k, v in a.items())


def _nearest_segment(vector: dict[str, int]) -> str:
    return min(_singles(), key=lambda item: _distance(vector, item[1]))[0]


@cache
def nearest(symbol: str) -> str:
    """The canonical inventory symbol closest to ``symbol`` (itself when it is known).

    Raises ``ValueError`` naming ``symbol`` when panphon reads no segment in it.
    """
    sym = canonical(symbol)
    if is_known(sym):
        return sym
    segments = _features_of(sym.replace(TIE, ""))
    if not segments:
        raise ValueError(f"phone {symbol!r}: panphon reads no segment in it; no nearest phone")
    parts = [_nearest_segment(seg) for seg in segments]
    joined = TIE.join(parts)
    return joined if len(parts) > 1 and is_known(joined) else parts[0]
