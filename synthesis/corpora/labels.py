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
from synthesis.inventory.arpabet import TIMIT_CLOSURES, arpabet_to_ipa, is_arpabet
from synthesis.textgrid import read_phones_textgrid
from synthesis.types import PAUSE, PAUSE_ALIASES, Phone

ALPHABETS: tuple[str, ...] = ("auto", "ipa", "arpabet")


def _raw_lines(path: Path) -> list[tuple[float, float, str]]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"label file {path} cannot be read as UTF-8 text: {exc}") from None
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):  # comment lines; TIMIT's h# is a label
            continue
        try:
            if len(fields) != 3:
                raise ValueError
            out.append((float(fields[0]), float(fields[1]), fields[2]))
        except ValueError:
            raise ValueError(
                f"label file {path}, line {lineno}: expected 'start end phone', got {line!r}"
            ) from None
    return out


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
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"label file {p} does not exist")
    if p.suffix.lower() == ".textgrid":
        raw = read_phones_textgrid(p)
    else:
        raw = []
        for lineno, (start, end, label) in enumerate(_raw_lines(p), start=1):
            try:
                symbol = PAUSE if label.lower() in PAUSE_ALIASES else label
                raw.append(Phone(symbol, start, end))
            except ValueError as exc:
                raise ValueError(f"label file {p}, label {lineno}: {exc}") from None
    return labelled_phones(raw, f"label file {p}", alphabet)
