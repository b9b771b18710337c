"""Phone labels of corpus recordings, in IPA or ARPAbet/TIMIT, onto inventory phones.

Corpus label files are ``start end label`` lines (XRMB ``.lab``, MOCHA-TIMIT ``.lab``, the
DESIGN.md label format) or Praat TextGrids. Their labels may be IPA or ARPAbet/TIMIT
(``DH AH0``, ``dh ax``, closures ``bcl``, ``breath``); ``alphabet="auto"`` picks ARPAbet
when every label reads as ARPAbet and some label is not an IPA phone of the inventory.
Synthesis input goes through the front end's :func:`synthesis.frontend.read_label_file`
instead; this reader exists because corpus labels need the alphabet decided before the
symbols are checked.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from synthesis import inventory
from synthesis.corpora.base import contiguous_phones
from synthesis.frontend.base import FrontendError
from synthesis.frontend.labels import read_raw_labels
from synthesis.inventory.arpabet import TIMIT_CLOSURES, arpabet_to_ipa, is_arpabet
from synthesis.types import PAUSE_ALIASES, Phone

ALPHABETS: tuple[str, ...] = ("auto", "ipa", "arpabet")


def choose_alphabet(labels: Sequence[str]) -> str:
    """``"arpabet"`` if every label is ARPAbet/TIMIT and one is not an IPA phone, else ``"ipa"``."""
    speech = [lab for lab in labels if lab.lower() not in PAUSE_ALIASES]
    arpabet = bool(speech) and all(is_arpabet(lab) for lab in speech)
    if arpabet and any(not inventory.is_known(lab) for lab in speech):
        return "arpabet"
    return "ipa"


def map_arpabet(phones: Sequence[Phone]) -> list[Phone]:
    """ARPAbet/TIMIT labels to IPA; a TIMIT closure joins the release of its own stop."""
    out: list[Phone] = []
    closure = False
    for p in phones:
        symbol = arpabet_to_ipa(p.symbol)
        if closure and out and out[-1].symbol == symbol and abs(out[-1].end - p.start) < 1e-6:
            out[-1] = Phone(symbol, out[-1].start, p.end)
        else:
            out.append(Phone(symbol, p.start, p.end))
        closure = p.symbol.strip().upper() in TIMIT_CLOSURES
    return out


def labelled_phones(
    phones: Sequence[Phone], source: str, alphabet: str = "auto"
) -> tuple[Phone, ...]:
    """Corpus phones in ``alphabet`` as contiguous canonical inventory phones."""
    if alphabet not in ALPHABETS:
        raise ValueError(f"unknown label alphabet {alphabet!r}; use one of {ALPHABETS}")
    if alphabet == "auto":
        alphabet = choose_alphabet([p.symbol for p in phones])
    if alphabet == "arpabet":
        try:
            phones = map_arpabet(phones)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None
    try:
        return contiguous_phones(phones, source)
    except ValueError as exc:
        if alphabet == "ipa" and choose_alphabet([p.symbol for p in phones]) == "arpabet":
            raise ValueError(
                f"{exc}; these labels read as ARPAbet: use alphabet 'arpabet'"
            ) from None
        raise


def read_labels(path: str | Path, alphabet: str = "auto") -> tuple[Phone, ...]:
    """Phones of a ``start end label`` file or a TextGrid's phone tier."""
    try:
        raw = read_raw_labels(path)
    except FrontendError as exc:
        raise ValueError(str(exc)) from None
    return labelled_phones(raw, f"label file {path}", alphabet)
