"""Corpus types: a recording (timed phones + measured parameters) and a corpus of them."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from synthesis.types import PARAMETERS, PAUSE, Phone, Trajectory, Utterance

if TYPE_CHECKING:
    from synthesis.corpora.midpoints import TokenSet


@dataclass(frozen=True, eq=False)
class Recording:
    """One utterance of a corpus: phones (canonical IPA) and the measured ``PARAMETERS``.

    ``measured`` is in normalized units once the corpus is normalized, in the loader's
    physical units (``raw_units``) before. ``unanchored`` names the parameters whose
    normalized scale has no physical anchor for this speaker (lip opening without a bilabial
    closure in the speaker's data): their values are right up to an affine map, and a fit
    uses them as such.
    """

    name: str
    speaker: str
    utterance: Utterance
    measured: Trajectory
    source: Path | None = None
    raw_units: str = "normalized"
    unanchored: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        missing = [p for p in PARAMETERS if p not in self.measured.names]
        if missing:
            raise ValueError(f"recording {self.name}: measured trajectory lacks {missing}")
        unknown = set(self.unanchored) - set(PARAMETERS)
        if unknown:
            raise ValueError(f"recording {self.name}: unanchored names unknown {sorted(unknown)}")


@dataclass(frozen=True, eq=False)
class Corpus:
    """Recordings in normalized units, with each speaker's normalization and load notes.

    ``token_sets`` holds vowel-midpoint tokens (targets in context, raw units, one set per
    speaker; :mod:`synthesis.corpora.midpoints`); ``len``, iteration and indexing are over the
    recordings only.
    """

    recordings: tuple[Recording, ...]
    normalization: dict[str, object] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    token_sets: tuple[TokenSet, ...] = ()

    def __len__(self) -> int:
        return len(self.recordings)

    def __iter__(self) -> Iterator[Recording]:
        return iter(self.recordings)

    def __getitem__(self, k: int) -> Recording:
        return self.recordings[k]

    @property
    def speakers(self) -> tuple[str, ...]:
        """Speaker ids of the recordings, then of the token sets, in first-seen order."""
        ids = [r.speaker for r in self.recordings] + [t.speaker for t in self.token_sets]
        return tuple(dict.fromkeys(ids))

    @property
    def training_items(self) -> tuple[object, ...]:
        """What ``fit`` takes: the recordings, then the token sets."""
        return (*self.recordings, *self.token_sets)


def speaker_of(path: Path) -> str:
    """The speaker id of a recording file: its stem up to the first underscore
    (``F01_B01_S01_R01_N`` -> ``F01``, ``jw11_tp005`` -> ``jw11``, ``fsew0_001`` -> ``fsew0``)."""
    return path.stem.split("_", 1)[0] or path.stem


def contiguous_phones(phones: Sequence[Phone], source: str) -> tuple[Phone, ...]:
    """Phones covering [0, end]: gaps (and a late start) become pauses, symbols are
    canonicalized and checked by the front end's :func:`canonical_phones` (which names an
    unknown phone and merges adjacent pauses)."""
    from synthesis.frontend.phones import canonical_phones

    filled: list[Phone] = []
    t = 0.0
    for p in phones:
        if p.start > t + 1e-6:
            filled.append(Phone(PAUSE, t, p.start))
        start = max(p.start, t)
        if p.end > start:
            filled.append(Phone(p.symbol, start, p.end))
            t = p.end
    if not filled:
        raise ValueError(f"{source}: no phone labels")
    return tuple(canonical_phones(filled, source))


def fill_gaps(
    times: NDArray[np.float64], values: NDArray[np.float64], source: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], str | None]:
    """Drop leading/trailing frames with missing (NaN) values, interpolate inner gaps linearly.

    ``values`` has shape (n, k). Returns the kept times, the filled values and a note for the
    corpus (``None`` if nothing was missing). Raises if no complete frame remains.
    """
    ok = np.all(np.isfinite(values), axis=1)
    if not ok.any():
        raise ValueError(f"{source}: every frame has a missing sensor value")
    first, last = int(np.argmax(ok)), int(len(ok) - 1 - np.argmax(ok[::-1]))
    t, v = times[first : last + 1], values[first : last + 1].copy()
    inner = ~np.all(np.isfinite(v), axis=1)
    for j in range(v.shape[1]):
        bad = ~np.isfinite(v[:, j])
        if bad.any():
            v[bad, j] = np.interp(t[bad], t[~bad], v[~bad, j])
    dropped = first + (len(ok) - 1 - last)
    if dropped == 0 and not inner.any():
        return t, v, None
    return (
        t,
        v,
        (
            f"{source}: {dropped} edge frames with missing values dropped, "
            f"{int(inner.sum())} inner frames interpolated"
        ),
    )


def axis_sign(front: NDArray[np.float64], back: NDArray[np.float64]) -> float:
    """+1 if ``front`` (n,) lies at larger values than ``back`` (n,) on average, else -1.

    Loaders use it to orient their axes from anatomy (the lips are anterior to the tongue
    back, the upper lip is above the lower lip) instead of trusting each corpus's convention.
    """
    return 1.0 if float(np.nanmean(front)) >= float(np.nanmean(back)) else -1.0


def lip_parameters(
    upper_lip: NDArray[np.float64],
    lower_lip: NDArray[np.float64],
    jaw: NDArray[np.float64],
    tongue_back: NDArray[np.float64],
    anterior: int,
    vertical: int,
) -> NDArray[np.float64]:
    """Raw PARAMETERS (n, 4) from sensor positions of shape (n, d).

    Aperture = |upper lip - lower lip|; protrusion = mean anterior position of the two lips;
    upper-lip raise = its vertical position; jaw = lowering of the jaw sensor. ``anterior``
    and ``vertical`` are coordinate indices; their signs are taken from anatomy
    (:func:`axis_sign`).
    """
    a_sign = axis_sign(upper_lip[:, anterior], tongue_back[:, anterior])
    v_sign = axis_sign(upper_lip[:, vertical], lower_lip[:, vertical])
    aperture = np.linalg.norm(upper_lip - lower_lip, axis=1)
    protrusion = a_sign * 0.5 * (upper_lip[:, anterior] + lower_lip[:, anterior])
    raise_ = v_sign * upper_lip[:, vertical]
    jaw_open = -v_sign * jaw[:, vertical]
    return np.stack([aperture, protrusion, raise_, jaw_open], axis=1)


def find_labels(path: Path) -> Path:
    """The label file beside a recording: same stem, ``.lab`` or ``.TextGrid``."""
    for suffix in (".lab", ".TextGrid", ".textgrid"):
        candidate = path.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    raise ValueError(
        f"recording {path} has no label file beside it; put the phones in "
        f"{path.with_suffix('.lab')} ('start end phone' lines) or {path.with_suffix('.TextGrid')}"
    )
