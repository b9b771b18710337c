"""The articulatory targets a viewer must see reached, as data: phone classes → parameter.

Which targets matter comes from issue #15 ("bilabial and labiodental closure, open vowels,
and rounding": what lipreaders and speech-therapy users read), and from phonetics:

- ``bilabial_closure``: p, b, m close both lips (Ladefoged & Johnson, *A Course in
  Phonetics*, 7th ed., ch. 1, places of articulation); read from ``lip_opening``.
- ``labiodental``: f, v raise the lower lip to the upper teeth (ibid.), a near closure; read
  from ``lip_opening``.
- ``open_vowel``: the open (low) vowels have the widest jaw opening (ibid., ch. 4 and 9);
  read from ``jaw_rotation``.
- ``rounding``: rounded vowels protrude the lips (ibid., ch. 9); read from
  ``lip_protrusion``.

Bilabial, labiodental and rounded-vowel groups are the most reliably seen viseme classes
(Fisher, "Confusions among visually perceived consonants", *J. Speech Hear. Res.* 11, 1968).
Classes are the inventory's (:mod:`synthesis.inventory.classes`); a phone belongs to a target
when it has all of the target's classes.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from synthesis import inventory
from synthesis.types import Phone


@dataclass(frozen=True)
class KeyTarget:
    """A target: phones with all of ``classes`` must reach the ideal ``parameter``."""

    name: str
    classes: frozenset[str]
    parameter: str


KEY_TARGETS: tuple[KeyTarget, ...] = (
    KeyTarget("bilabial_closure", frozenset({"bilabial_stop"}), "lip_opening"),
    KeyTarget("labiodental", frozenset({"labiodental"}), "lip_opening"),
    KeyTarget("open_vowel", frozenset({"vowel", "low"}), "jaw_rotation"),
    KeyTarget("rounding", frozenset({"vowel", "rounded"}), "lip_protrusion"),
)

TOLERANCE = 0.1
"""How close (normalized parameter units, a tenth of lip_opening's or jaw_rotation's full
range) the physical head must come to the ideal at a key phone's centre to count as
reached."""


def key_phones(phones: Iterable[Phone]) -> list[tuple[KeyTarget, Phone]]:
    """Each phone that belongs to a key target, with the target (phones the inventory does
    not know belong to none)."""
    out = []
    for phone in phones:
        if not inventory.is_known(phone.symbol):
            continue
        classes = inventory.get(phone.symbol).classes
        for target in KEY_TARGETS:
            if target.classes <= classes:
                out.append((target, phone))
    return out
