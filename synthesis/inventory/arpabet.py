"""ARPAbet (CMU dictionary, Haskins HPRC) and TIMIT labels -> IPA symbols of the inventory.

Sources: the CMU Pronouncing Dictionary phone set (39 ARPAbet phones with stress digits 0/1/2)
and the TIMIT phone set (Garofolo et al. 1993, "DARPA TIMIT", doc/phoncode.doc: closures
``bcl dcl gcl pcl tcl kcl``, ``dx nx q hv ax-h ix ux eng``, pauses ``h# pau epi``). Vowel
quality follows espeak-ng's English output so that both front ends meet in one symbol set
(``UW`` -> ``uː``, ``IY`` -> ``iː``, ``AO`` -> ``ɔː``); unstressed ``AH0`` is schwa and
``ER0`` is ``ɚ``. TIMIT's marginal vowels are folded into the nearest inventory phone
(``ix`` -> ``ɪ``, ``ux`` -> ``uː``, ``ax-h`` -> ``ə``).
"""

from __future__ import annotations

from synthesis.types import PAUSE

ARPABET: dict[str, str] = {
    # vowels
    "AA": "ɑː", "AE": "æ", "AH": "ʌ", "AO": "ɔː", "AW": "a͡ʊ", "AX": "ə", "AXR": "ɚ",
    "AY": "a͡ɪ", "EH": "ɛ", "ER": "ɝ", "EY": "e͡ɪ", "IH": "ɪ", "IX": "ɪ", "IY": "iː",
    "OW": "o͡ʊ", "OY": "ɔ͡ɪ", "UH": "ʊ", "UW": "uː", "UX": "uː", "AX-H": "ə",
    # consonants
    "B": "b", "CH": "t͡ʃ", "D": "d", "DH": "ð", "DX": "ɾ", "EL": "l̩", "EM": "m̩", "EN": "n̩",
    "ENG": "ŋ", "F": "f", "G": "ɡ", "HH": "ɦ", "HV": "ɦ", "JH": "d͡ʒ", "K": "k", "L": "l",
    "M": "m", "N": "n", "NG": "ŋ", "NX": "n", "P": "p", "Q": "ʔ", "R": "ɹ", "S": "s",
    "SH": "ʃ", "T": "t", "TH": "θ", "V": "v", "W": "w", "WH": "ʍ", "Y": "j", "Z": "z",
    "ZH": "ʒ",
}  # fmt: skip
"""ARPAbet phone (no stress digit, upper case) -> IPA."""

UNSTRESSED: dict[str, str] = {"AH": "ə", "ER": "ɚ"}
"""Vowels whose stress-0 form is a different IPA phone."""

TIMIT_CLOSURES: dict[str, str] = {
    "BCL": "b", "DCL": "d", "GCL": "ɡ", "PCL": "p", "TCL": "t", "KCL": "k",
}  # fmt: skip
"""TIMIT stop closures -> the stop they belong to (the loader merges closure and release)."""

PAUSE_LABELS: frozenset[str] = frozenset(
    {"SIL", "SP", "PAU", "H#", "EPI", "SPN", "NSN", "BREATH", "BR", "LG", "NS", "#", "_", ""}
)
"""ARPAbet/TIMIT/MOCHA labels of silence, breath and noise: all become :data:`PAUSE`."""


def arpabet_to_ipa(label: str) -> str:
    """The IPA symbol for one ARPAbet or TIMIT label (case-insensitive, stress digit allowed).

    A closure such as ``bcl`` maps to its stop (``b``). Raises ``ValueError`` naming the label
    if it is not ARPAbet.
    """
    raw = label.strip()
    key = raw.upper()
    if key in PAUSE_LABELS:
        return PAUSE
    if key in TIMIT_CLOSURES:
        return TIMIT_CLOSURES[key]
    stress = key[-1] if key and key[-1] in "012" else None
    base = key[:-1] if stress is not None else key
    if base not in ARPABET:
        raise ValueError(
            f"unknown ARPAbet label {label!r}; expected a CMU/TIMIT phone such as AA1, CH, "
            f"HH, bcl or a pause (sil, sp, h#)"
        )
    if stress == "0" and base in UNSTRESSED:
        return UNSTRESSED[base]
    return ARPABET[base]


def is_arpabet(label: str) -> bool:
    """Whether ``label`` reads as an ARPAbet/TIMIT label."""
    try:
        arpabet_to_ipa(label)
    except ValueError:
        return False
    return True
