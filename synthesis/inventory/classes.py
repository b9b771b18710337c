"""Phonetic classes derived from panphon feature vectors.

A class is a plain name (``"vowel"``, ``"bilabial_stop"`` ...). :func:`derive_classes` turns
one panphon vector into classes by the rules below; composite phones (affricates are one
panphon segment, diphthongs several) are handled by :func:`composite_classes`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

CLASSES: tuple[str, ...] = (
    "pause", "vowel", "consonant", "long", "diphthong", "rounded", "high", "mid", "low",
    "front", "central", "back", "syllabic",
    "labial", "bilabial", "bilabial_stop", "labiodental", "dental", "alveolar",
    "post_alveolar", "retroflex", "palatal", "velar", "glottal",
    "stop", "nasal", "fricative", "affricate", "approximant", "trill", "tap", "lateral",
    "sibilant", "rhotic", "voiced",
)  # fmt: skip
"""Every class name the inventory uses."""


def derive_classes(f: Mapping[str, int]) -> set[str]:
    """Classes of one segment from its panphon vector ``f`` (feature name -> -1/0/+1).

    The rules, in panphon's feature names: a vowel is syl+ cons-; consonants get a place from
    lab/cor/ant/distr/hi/back and a manner from cont/son/nas/delrel/lat. ``bilabial_stop``
    includes m: a nasal is a stop for the lips (full closure), which is what the CART question
    "is the neighbour a bilabial stop" asks about.
    """
    out: set[str] = {c for c, key in (("voiced", "voi"), ("long", "long")) if f.get(key) == 1}
    if f.get("syl") == 1:
        out.add("syllabic")
    if f.get("syl") == 1 and f.get("cons") == -1:
        out.add("vowel")
        out.discard("syllabic")
        out.add("high" if f.get("hi") == 1 else "low" if f.get("lo") == 1 else "mid")
        out.add("back" if f.get("back") == 1 else "front")
        if f.get("round") == 1:
            out.add("rounded")
        return out
    out.add("consonant")
    out |= _place(f)
    if f.get("round") == 1:
        out.add("rounded")
    out |= _manner(f, bilabial="bilabial" in out)
    return out


def _place(f: Mapping[str, int]) -> set[str]:
    """A consonant's place classes (and ``sibilant``) from lab/cor/ant/distr/hi/lo/back/strid."""
    out: set[str] = set()
    lab, cor, ant, distr = f.get("lab"), f.get("cor"), f.get("ant"), f.get("distr")
    hi, lo, back = f.get("hi"), f.get("lo"), f.get("back")
    if lab == 1:
        out.add("labial")
        if f.get("strid") == 1:
            out.add("labiodental")  # panphon's labiodentals are exactly the strident labials
        elif not (hi == 1 and back == 1):  # w is labial-velar, not bilabial
            out.add("bilabial")
    if cor == 1:
        if ant == 1:
            out.add("dental" if distr == 1 else "alveolar")
        else:
            out.add("post_alveolar" if distr == 1 else "retroflex")
        if f.get("strid") == 1:
            out.add("sibilant")
    elif hi == 1:
        out.add("velar" if back == 1 else "palatal")
    elif lab != 1 and lo != 1:
        out.add("glottal")
    return out


def _manner(f: Mapping[str, int], bilabial: bool) -> set[str]:
    """A consonant's manner classes from nas/lat/cont/delrel/son (``bilabial_stop`` for a
    bilabial with full closure)."""
    out: set[str] = set()
    cont, son = f.get("cont"), f.get("son")
    if f.get("nas") == 1:
        out.add("nasal")
    if f.get("lat") == 1:
        out.add("lateral")
    if cont == -1:
        if f.get("delrel") == 1:
            out.add("affricate")
        elif f.get("nas") != 1:
            out.add("stop")
        if bilabial:
            out.add("bilabial_stop")
    elif son == -1:
        out.add("fricative")
    elif son == 1:
        out.add("approximant")
    return out


def composite_classes(parts: Sequence[set[str]]) -> set[str]:
    """Classes of a phone made of several panphon segments (a diphthong or triphthong).

    Height, backness, voicing and length come from the first part (the nucleus); the phone
    is ``rounded`` if any vowel part is, because the lips round during it (the slight rounding
    of an English r glide does not count); it is a ``diphthong`` if its first part is a vowel.
    """
    if not parts:
        raise ValueError("a composite phone needs at least one part")
    out = set(parts[0])
    if any("rounded" in p and "vowel" in p for p in parts):
        out.add("rounded")
    if "vowel" in parts[0] and len(parts) > 1:
        out.add("diphthong")
    return out
