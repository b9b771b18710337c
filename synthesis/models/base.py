"""What every articulatory model shares: the protocol, the frame grid, phone look-up."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.inventory import PhoneInfo, UnknownPhoneError
from synthesis.types import Trajectory, Utterance

PAUSE_HOLD: float = 0.08
"""Long pauses are held: a pause longer than 2·PAUSE_HOLD keeps its target from PAUSE_HOLD
after its start to PAUSE_HOLD before its end (every model treats pauses this way)."""


@runtime_checkable
class ArticulatoryModel(Protocol):
    """Anything that turns an utterance into the four articulatory trajectories."""

    def trajectory(self, utterance: Utterance, fps: float = 25.0) -> Trajectory:
        """Frames at k/fps for k = 0 .. ceil(duration·fps); names == PARAMETERS."""
        ...  # pragma: no cover


def check_fps(fps: float) -> float:
    """``fps`` as a float; raises ``ValueError`` unless it is a positive finite number."""
    if not isinstance(fps, int | float) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a positive number of frames per second, got {fps!r}")
    return float(fps)


def frame_times(duration: float, fps: float) -> NDArray[np.float64]:
    """Frame times k/fps for k = 0 .. ceil(duration·fps), shape (n,): they cover the utterance."""
    fps = check_fps(fps)
    n = math.ceil(duration * fps - 1e-9) + 1
    return np.arange(n, dtype=np.float64) / fps


@dataclass(frozen=True)
class PhoneTimes:
    """The phones of an utterance as arrays: ``infos`` (n,) and times of shape (n,)."""

    infos: tuple[PhoneInfo, ...]
    starts: NDArray[np.float64]
    ends: NDArray[np.float64]

    @property
    def symbols(self) -> tuple[str, ...]:
        """Canonical symbols."""
        return tuple(i.symbol for i in self.infos)

    @property
    def centres(self) -> NDArray[np.float64]:
        """Segment midpoints, shape (n,)."""
        return 0.5 * (self.starts + self.ends)

    @property
    def durations(self) -> NDArray[np.float64]:
        """Segment lengths, shape (n,)."""
        return self.ends - self.starts

    def __len__(self) -> int:
        return len(self.infos)


def phone_times(utterance: Utterance) -> PhoneTimes:
    """Look every phone up in the inventory; an unknown one raises naming it and its time."""
    infos = []
    for i, p in enumerate(utterance.phones):
        try:
            infos.append(inventory.get(p.symbol))
        except UnknownPhoneError as exc:
            raise UnknownPhoneError(
                exc.symbol, p.symbol, where=f"phone {i + 1} at {p.start:.3f}-{p.end:.3f} s"
            ) from None
    starts = np.array([p.start for p in utterance.phones], dtype=np.float64)
    ends = np.array([p.end for p in utterance.phones], dtype=np.float64)
    return PhoneTimes(tuple(infos), starts, ends)


def split_diphthongs(phones: PhoneTimes) -> PhoneTimes:
    """``phones`` with every diphthong (and triphthong) replaced by its parts, each taking an
    equal share of its time: a diphthong is a glide from its first part to its last (Czech
    *ou* rounds as it goes, English *now* opens wide and then rounds), which one target at
    the centre would average away."""
    if not any(i.components and i.has("diphthong") for i in phones.infos):
        return phones
    infos: list[PhoneInfo] = []
    starts: list[float] = []
    ends: list[float] = []
    for info, a, b in zip(phones.infos, phones.starts, phones.ends, strict=True):
        parts = info.components if info.components and info.has("diphthong") else ()
        if not parts:
            infos.append(info)
            starts.append(float(a))
            ends.append(float(b))
            continue
        edges = np.linspace(float(a), float(b), len(parts) + 1)
        infos += [inventory.get(part) for part in parts]
        starts += [float(e) for e in edges[:-1]]
        ends += [float(e) for e in edges[1:]]
    return PhoneTimes(tuple(infos), np.array(starts), np.array(ends))


def as_utterances(items: Sequence[object], what: str = "X") -> list[Utterance]:
    """``items`` as utterances: each an :class:`Utterance` or has an ``utterance`` attribute."""
    out: list[Utterance] = []
    for k, item in enumerate(items):
        utt = item if isinstance(item, Utterance) else getattr(item, "utterance", None)
        if not isinstance(utt, Utterance):
            raise ValueError(
                f"{what}[{k}] is a {type(item).__name__}; expected an Utterance or a corpus "
                f"Recording"
            )
        out.append(utt)
    return out


def training_pairs(
    X: Sequence[object], y: Sequence[Trajectory] | None
) -> list[tuple[Utterance, Trajectory]]:
    """(utterance, measured trajectory) pairs from ``fit(X, y)`` arguments.

    ``X`` is a sequence of corpus recordings (with ``utterance`` and ``measured``) and ``y``
    is ``None``, or ``X`` holds utterances and ``y`` the matching measured trajectories.
    """
    utts = as_utterances(X)
    if y is None:
        measured = [getattr(item, "measured", None) for item in X]
        if not all(isinstance(m, Trajectory) for m in measured):
            raise ValueError("fit(X) without y needs corpus Recordings (with .measured) in X")
        trajs = [m for m in measured if isinstance(m, Trajectory)]
    else:
        trajs = list(y)
        if len(trajs) != len(utts):
            raise ValueError(f"fit got {len(utts)} utterances but {len(trajs)} trajectories")
    if not utts:
        raise ValueError("fit needs at least one recording; the corpus is empty")
    return list(zip(utts, trajs, strict=True))


@dataclass(frozen=True, eq=False)
class Series:
    """One measured utterance for fitting: ``unanchored`` parameters are right only up to an
    affine map per ``speaker`` (see :class:`synthesis.corpora.Recording`)."""

    utterance: Utterance
    measured: Trajectory
    speaker: str = ""
    unanchored: frozenset[str] = frozenset()


def split_training(
    X: Sequence[object], y: Sequence[Trajectory] | None = None
) -> tuple[list[Series], list[Any]]:
    """``fit(X, y)`` arguments as measured series and vowel-midpoint token sets.

    Token sets (:class:`synthesis.corpora.midpoints.TokenSet`) may be mixed into ``X``; the
    rest is what :func:`training_pairs` takes. Raises if there is neither.
    """
    from synthesis.corpora.midpoints import TokenSet

    tokens = [item for item in X if isinstance(item, TokenSet)]
    rest = [item for item in X if not isinstance(item, TokenSet)]
    if not rest and tokens:
        if y is not None:
            raise ValueError("fit got trajectories in y but only token sets in X")
        return [], tokens
    series = [
        Series(
            u,
            m,
            str(getattr(item, "speaker", "")),
            frozenset(getattr(item, "unanchored", frozenset())),
        )
        for item, (u, m) in zip(rest, training_pairs(rest, y), strict=True)
    ]
    return series, tokens


BACKOFF_GROUPS: tuple[tuple[str, str], ...] = (
    ("pause", "pause"),
    ("bilabial_stop", "bilabial"),
    ("labiodental", "labiodental"),
    ("post_alveolar", "post_alveolar"),
    ("sibilant", "sibilant"),
    ("rounded", "rounded"),
    ("low", "open_vowel"),
    ("front", "front_vowel"),
    ("vowel", "other_vowel"),
    ("velar", "velar_glottal"),
    ("glottal", "velar_glottal"),
    ("consonant", "other_consonant"),
)
"""(class, group): the first class a phone has names the group a rare phone backs off to."""


def backoff_group(info: PhoneInfo) -> str:
    """The phone-class group of ``info`` (see :data:`BACKOFF_GROUPS`)."""
    for cls, group in BACKOFF_GROUPS:
        if info.has(cls):
            return group
    return "other_consonant"  # pragma: no cover  (every phone is a vowel, consonant or pause)


def centre_values(
    phones: PhoneTimes, measured: Trajectory
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Measured PARAMETERS at each phone centre: (inside (n,), values (n, 4)).

    ``inside`` marks the phones whose centre lies within the measured time range; the values
    of the others are undefined (filled by holding the end frames).
    """
    from synthesis.types import PARAMETERS

    centres = phones.centres
    inside = (centres >= measured.times[0]) & (centres <= measured.times[-1])
    return inside, measured.select(PARAMETERS).at(centres)
