"""Mapping front-end phone symbols onto the inventory's canonical symbols."""

from __future__ import annotations

from collections.abc import Iterable

from synthesis import inventory
from synthesis.frontend.base import FrontendError
from synthesis.types import PAUSE, Phone


def canonical_phones(phones: Iterable[Phone], source: str) -> list[Phone]:
    """Canonicalize every symbol (stress marks off, tie bars on) and check it is known.

    Adjacent pauses are merged. Raises :class:`FrontendError` naming ``source``, the phone and
    its time when a symbol is not in the inventory.
    """
    out: list[Phone] = []
    for p in phones:
        symbol = inventory.canonical(p.symbol)
        if not inventory.is_known(symbol):
            raise FrontendError(
                f"{source}: phone {p.symbol!r} at {p.start:.3f}-{p.end:.3f} s is not in the phone "
                f"inventory; use an IPA symbol from synthesis.inventory.symbols() or a pause "
                f"(sil, sp, pau)"
            )
        if symbol == PAUSE and out and out[-1].symbol == PAUSE and out[-1].end >= p.start - 1e-9:
            out[-1] = Phone(PAUSE, out[-1].start, p.end)
            continue
        out.append(Phone(symbol, p.start, p.end))
    return out
