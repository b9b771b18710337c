"""Vowel-midpoint tables: one row per vowel token, measured at its midpoint, with its context.

This is the layout of the Wisconsin XRMB JW12 table (``../shared/corpus-extra/``, README
there): a CSV with the columns

- ``Subj`` (speaker), ``FName`` (recording), ``PreLab`` / ``Label`` / ``NexLab`` (ARPAbet: the
  phone before, the vowel, the phone after; ``sp`` is a pause), ``Dur`` (the vowel's duration,
  s);
- the pellets ``ULx ULy LLx LLy MNIx MNIy T4x T4y`` (mm, x anterior, y up) at the midpoint;
  other columns (T1..T3, formants) are read past.

These are **targets in context, not trajectories**: a token gives the four raw parameters at
one instant (the vowel's centre) and the phones on either side, nothing about their durations
or the frames in between. The raw parameters are those of every pellet loader
(:func:`synthesis.corpora.base.lip_parameters`): lip aperture, protrusion, upper-lip height and
jaw lowering, in mm. They are not normalized: a speaker with only vowel midpoints has no
bilabial closure and no range to set lip opening 0 and 1 from, so models use the tokens
through a per-speaker affine map that they fit themselves (see
:mod:`synthesis.models.cm_fit`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.corpora.base import lip_parameters
from synthesis.inventory.arpabet import arpabet_to_ipa

COLUMNS: tuple[str, ...] = (
    "Subj", "FName", "PreLab", "Label", "NexLab", "Dur",
    "ULx", "ULy", "LLx", "LLy", "MNIx", "MNIy", "T4x", "T4y",
)  # fmt: skip
"""The columns a vowel-midpoint table must have."""


@dataclass(frozen=True)
class VowelToken:
    """One vowel at its midpoint: IPA ``previous``, ``vowel``, ``following`` (pause allowed),
    the vowel's ``duration`` (s) and the ``raw`` parameters (4,) in mm."""

    speaker: str
    recording: str
    previous: str
    vowel: str
    following: str
    duration: float
    raw: tuple[float, float, float, float]


@dataclass(frozen=True, eq=False)
class TokenSet:
    """The vowel tokens of one speaker; ``raw`` stacks their values, shape (n, 4)."""

    speaker: str
    tokens: tuple[VowelToken, ...]
    source: Path | None = None

    @property
    def raw(self) -> NDArray[np.float64]:
        """Raw parameters of every token, (n, 4) mm."""
        return np.array([t.raw for t in self.tokens], dtype=np.float64)

    @property
    def recordings(self) -> tuple[str, ...]:
        """Recording names, in first-seen order."""
        return tuple(dict.fromkeys(t.recording for t in self.tokens))

    def __len__(self) -> int:
        return len(self.tokens)


def is_midpoint_table(path: Path) -> bool:
    """Whether the CSV at ``path`` has the vowel-midpoint header (not a track CSV)."""
    try:
        with path.open(encoding="utf-8", newline="") as fh:
            header = next(csv.reader(fh), [])
    except (OSError, UnicodeDecodeError):
        return False
    return set(COLUMNS) <= {h.strip() for h in header}


def _phone(label: str, where: str) -> str:
    try:
        return inventory.get(arpabet_to_ipa(label)).symbol
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def load_midpoints(path: str | Path, alphabet: str = "auto") -> tuple[list[TokenSet], list[str]]:
    """One :class:`TokenSet` per speaker of a vowel-midpoint CSV, and load notes.

    ``alphabet`` is accepted for the loader signature; labels are ARPAbet. Rows with a missing
    or non-numeric pellet value are skipped and counted in a note.
    """
    p = Path(path)
    try:
        with p.open(encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"vowel-midpoint table {p} cannot be read: {exc}") from None
    if not rows or not set(COLUMNS) <= set(rows[0]):
        missing = sorted(set(COLUMNS) - set(rows[0] if rows else {}))
        raise ValueError(f"vowel-midpoint table {p} lacks the columns {missing}")
    by_speaker: dict[str, list[VowelToken]] = {}
    pellets: dict[str, list[list[float]]] = {}
    skipped = 0
    for lineno, row in enumerate(rows, start=2):
        where = f"vowel-midpoint table {p} line {lineno}"
        try:
            values = [float(row[c]) for c in COLUMNS[6:]]
            duration = float(row["Dur"])
        except (TypeError, ValueError):
            skipped += 1
            continue
        if not all(np.isfinite(values)) or not duration > 0:
            skipped += 1
            continue
        vowel = _phone(row["Label"], where)
        if not inventory.get(vowel).has("vowel"):
            raise ValueError(f"{where}: Label {row['Label']!r} is not a vowel")
        speaker = row["Subj"].strip() or p.stem
        by_speaker.setdefault(speaker, []).append(
            VowelToken(
                speaker,
                row["FName"].strip(),
                _phone(row["PreLab"], where),
                vowel,
                _phone(row["NexLab"], where),
                duration,
                (0.0, 0.0, 0.0, 0.0),  # filled below, once the axes are oriented
            )
        )
        pellets.setdefault(speaker, []).append(values)
    if not by_speaker:
        raise ValueError(f"vowel-midpoint table {p}: no row with every pellet value")
    sets = []
    for speaker, tokens in by_speaker.items():
        v = np.array(pellets[speaker])  # (n, 8): UL, LL, MNI, T4 x y
        raw = lip_parameters(v[:, 0:2], v[:, 2:4], v[:, 4:6], v[:, 6:8], 0, 1)
        filled = tuple(
            VowelToken(
                t.speaker,
                t.recording,
                t.previous,
                t.vowel,
                t.following,
                t.duration,
                (float(r[0]), float(r[1]), float(r[2]), float(r[3])),
            )
            for t, r in zip(tokens, raw, strict=True)
        )
        sets.append(TokenSet(speaker, filled, p))
    notes = (
        [f"vowel-midpoint table {p}: {skipped} rows with missing values skipped"] if skipped else []
    )
    return sets, notes
