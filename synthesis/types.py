"""Core types of the pipeline: timed phones, utterances and articulatory trajectories.

Units of the four standard articulatory parameters (the one place they are defined):

``lip_opening``
    0 = lips closed (bilabial closure) ... 1 = the speaker's widest opening.
``lip_protrusion``
    -1 = lips spread ... 0 = neutral ... 1 = most rounded / protruded.
``upper_lip_raise``
    0 = rest ... 1 = highest raise.
``jaw_rotation``
    0 = jaw closed ... 1 = widest jaw opening.

Tongue or other parameters may be added under their own names; their units are theirs.
Times are seconds, audio start is t = 0.

Optional expression parameters (:data:`EXPRESSIONS`), which the face adds on top of the
articulation (and an idle-motion source may drive):

``blink``
    0 = eyes open ... 1 = lids closed.
``gaze_x``
    -1 ... 0 = straight ahead ... 1: the eyes turn toward the head's left (+x; the viewer's
    right when facing it); ±1 is about ±15 degrees.
``gaze_y``
    -1 = down ... 0 = straight ahead ... 1 = up; ±1 is about ±10 degrees.
``brow_raise``
    0 = neutral ... 1 = brows fully raised.
``smile``
    0 = neutral ... 1 = full smile (mouth corners out and up).
``frown``
    0 = neutral ... 1 = full frown (corners down, brows lowered).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from synthesis.inputs import read_text

PARAMETERS: tuple[str, ...] = ("lip_opening", "lip_protrusion", "upper_lip_raise", "jaw_rotation")
"""The four standard articulatory parameters, in their canonical order."""

EXPRESSIONS: tuple[str, ...] = ("blink", "gaze_x", "gaze_y", "brow_raise", "smile", "frown")
"""Optional expression parameters, in this order; units in the module docstring."""

PARAMETER_RANGES: dict[str, tuple[float, float]] = {
    "lip_opening": (0.0, 1.0),
    "lip_protrusion": (-1.0, 1.0),
    "upper_lip_raise": (0.0, 1.0),
    "jaw_rotation": (0.0, 1.0),
}
"""Nominal range of each standard parameter in normalized units."""

PAUSE = "sil"
"""The one symbol a pause (silence) has inside the pipeline."""

PAUSE_ALIASES: frozenset[str] = frozenset({"sil", "sp", "pau", "_", "#", "spn", ""})
"""Pause spellings accepted from label files and other TTS systems."""

# Two boundaries closer than this are the same boundary (rounding in label files).
_TIME_EPS = 1e-6


@dataclass(frozen=True)
class Phone:
    """One timed phone: an IPA symbol (or :data:`PAUSE`) from ``start`` to ``end`` seconds."""

    symbol: str
    start: float
    end: float

    def __post_init__(self) -> None:
        if not isinstance(self.symbol, str) or not self.symbol.strip():
            raise ValueError(f"Phone symbol must be a non-empty string, got {self.symbol!r}")
        if self.symbol != self.symbol.strip():
            raise ValueError(f"Phone symbol {self.symbol!r} has surrounding whitespace")
        for name in ("start", "end"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(
                    f"Phone {self.symbol!r}: {name} must be a finite number, got {value!r}"
                )
        if self.start < 0:
            raise ValueError(f"Phone {self.symbol!r}: start {self.start} is negative")
        if self.end <= self.start:
            raise ValueError(
                f"Phone {self.symbol!r}: end {self.end} must be after start {self.start}"
            )

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.end - self.start

    @property
    def centre(self) -> float:
        """Midpoint in seconds."""
        return 0.5 * (self.start + self.end)

    @property
    def is_pause(self) -> bool:
        """True for the pause symbol."""
        return self.symbol == PAUSE


@dataclass(frozen=True)
class Word:
    """A word of the text placed in time: as written, ``start`` to ``end`` seconds, and where
    it was aligned to a recording, the aligner's ``confidence`` in [0, 1] (else ``None``)."""

    text: str
    start: float
    end: float
    confidence: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.text, str) or not self.text.strip():
            raise ValueError(f"Word text must be a non-empty string, got {self.text!r}")
        for name in ("start", "end"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(
                    f"Word {self.text!r}: {name} must be finite and >= 0, got {value!r}"
                )
        if self.end < self.start:
            raise ValueError(f"Word {self.text!r}: end {self.end} is before start {self.start}")
        c = self.confidence
        if c is not None and not (isinstance(c, int | float) and 0.0 <= c <= 1.0):
            raise ValueError(f"Word {self.text!r}: confidence must lie in [0, 1], got {c!r}")


def validate_phone_sequence(phones: Sequence[Phone], source: str = "phones") -> None:
    """Raise ``ValueError`` unless ``phones`` is non-empty, sorted and non-overlapping.

    ``source`` names the input (a file name, say) in the message.
    """
    if len(phones) == 0:
        raise ValueError(f"{source}: no phones")
    for i in range(1, len(phones)):
        prev, cur = phones[i - 1], phones[i]
        if cur.start < prev.start - _TIME_EPS:
            raise ValueError(
                f"{source}: phone {i} {cur.symbol!r} starts at {cur.start} before phone {i - 1} "
                f"{prev.symbol!r} at {prev.start}; times must be sorted"
            )
        if cur.start < prev.end - _TIME_EPS:
            raise ValueError(
                f"{source}: phone {i} {cur.symbol!r} starts at {cur.start}, overlapping phone "
                f"{i - 1} {prev.symbol!r} which ends at {prev.end}"
            )


@dataclass(frozen=True, eq=False)
class Utterance:
    """A sentence as timed phones, with its audio and per-phone energy where known.

    ``audio`` is float32 mono of shape (n_samples,) or ``None``; ``energy`` has one value per
    phone (RMS of the audio inside it) or is ``None``. ``words`` are the text's words in time,
    in order (with the aligner's confidence where the phones were aligned to a recording), or
    empty where the front end gives none.
    """

    text: str
    language: str
    phones: tuple[Phone, ...]
    audio: NDArray[np.float32] | None = None
    sample_rate: int = 22050
    energy: NDArray[np.float64] | None = field(default=None)
    words: tuple[Word, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "phones", tuple(self.phones))
        object.__setattr__(self, "words", tuple(self.words))
        for a, b in zip(self.words, self.words[1:], strict=False):
            if b.start < a.end - _TIME_EPS:
                raise ValueError(f"words {a.text!r} and {b.text!r} overlap or are out of order")
        if not isinstance(self.language, str) or not self.language:
            raise ValueError(
                f"Utterance language must be a non-empty string, got {self.language!r}"
            )
        validate_phone_sequence(self.phones, source=f"utterance {self.text[:40]!r}")
        if not isinstance(self.sample_rate, int) or self.sample_rate <= 0:
            raise ValueError(f"sample_rate must be a positive integer, got {self.sample_rate!r}")
        if self.audio is not None:
            audio = np.asarray(self.audio)
            if audio.ndim != 1:
                raise ValueError(f"audio must have shape (n_samples,), got {audio.shape}")
            if not np.all(np.isfinite(audio)):
                raise ValueError("audio contains NaN or inf samples")
            object.__setattr__(self, "audio", audio.astype(np.float32, copy=False))
        if self.energy is not None:
            energy = np.asarray(self.energy, dtype=np.float64)
            if energy.shape != (len(self.phones),):
                raise ValueError(
                    f"energy must have one value per phone, shape ({len(self.phones)},), "
                    f"got {energy.shape}"
                )
            if not np.all(np.isfinite(energy)) or np.any(energy < 0):
                raise ValueError(f"energy must be finite and non-negative, got {energy}")
            object.__setattr__(self, "energy", energy)

    @property
    def duration(self) -> float:
        """End of the last phone, in seconds (equals the audio length when audio is present)."""
        return self.phones[-1].end

    @property
    def symbols(self) -> tuple[str, ...]:
        """The phone symbols in order."""
        return tuple(p.symbol for p in self.phones)


MAX_ABS_VALUE = 1e6
"""Largest magnitude a trajectory value may have. The standard parameters live in [-1, 1];
raw corpus channels (millimetres, degrees) stay far below this. Larger values are input
errors, and near 1e308 interpolation and deformation overflow to inf and NaN."""


def _as_times(times: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(times, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"times must have shape (n,) with n >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"times must be finite, got {arr[~np.isfinite(arr)][:5]}")
    if arr.size > 1 and np.any(np.diff(arr) <= 0):
        bad = int(np.argmax(np.diff(arr) <= 0))
        raise ValueError(
            f"times must be strictly increasing; times[{bad}]={arr[bad]} >= "
            f"times[{bad + 1}]={arr[bad + 1]}"
        )
    return arr


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Articulatory parameters over time.

    ``times`` has shape (n,), strictly increasing seconds; ``values`` has shape (n, k), one
    column per name in ``names``. Between frames the trajectory is linear; outside
    [times[0], times[-1]] it holds the end values.
    """

    times: NDArray[np.float64]
    values: NDArray[np.float64]
    names: tuple[str, ...] = PARAMETERS

    def __post_init__(self) -> None:
        times = _as_times(self.times)
        values = np.asarray(self.values, dtype=np.float64)
        names = tuple(self.names)
        if values.ndim != 2:
            raise ValueError(f"values must have shape (n, k), got {values.shape}")
        if values.shape[0] != times.shape[0]:
            raise ValueError(
                f"values has {values.shape[0]} rows but times has {times.shape[0]} entries"
            )
        if values.shape[1] != len(names):
            raise ValueError(
                f"values has {values.shape[1]} columns but {len(names)} names were given: {names}"
            )
        if len(set(names)) != len(names) or any(not n or not isinstance(n, str) for n in names):
            raise ValueError(f"names must be unique non-empty strings, got {names}")
        if not np.all(np.isfinite(values)):
            row, col = np.argwhere(~np.isfinite(values))[0]
            raise ValueError(
                f"values must be finite; {names[col]} at t={times[row]} is {values[row, col]}"
            )
        if values.size and np.max(np.abs(values)) > MAX_ABS_VALUE:
            row, col = np.argwhere(np.abs(values) > MAX_ABS_VALUE)[0]
            raise ValueError(
                f"values must be within ±{MAX_ABS_VALUE:g}; {names[col]} at t={times[row]} is "
                f"{values[row, col]:g}"
            )
        times.setflags(write=False)
        values = values.copy() if values is self.values else values
        values.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "names", names)

    @property
    def duration(self) -> float:
        """Time of the last frame, in seconds."""
        return float(self.times[-1])

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def column(self, name: str) -> NDArray[np.float64]:
        """The values of one parameter, shape (n,)."""
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no parameter {name!r}; this trajectory has {self.names}") from None

    def at(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """Linearly interpolated values at time(s) ``t``.

        A scalar ``t`` gives shape (k,); an array of shape (m,) gives (m, k). Times outside
        the trajectory hold the first or last frame.
        """
        ts = np.asarray(t, dtype=np.float64)
        if not np.all(np.isfinite(ts)):
            raise ValueError(f"t must be finite, got {t!r}")
        flat = np.atleast_1d(ts)
        if flat.ndim != 1:
            raise ValueError(f"t must be a scalar or shape (m,), got {ts.shape}")
        if len(self) == 1:
            out = np.repeat(self.values, flat.size, axis=0)
        else:
            idx = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, len(self) - 2)
            t0, t1 = self.times[idx], self.times[idx + 1]
            frac = np.clip((flat - t0) / (t1 - t0), 0.0, 1.0)[:, None]
            out = self.values[idx] * (1.0 - frac) + self.values[idx + 1] * frac
        return out[0] if ts.ndim == 0 else out

    def sample(
        self, fps: float, start: float | None = None, end: float | None = None
    ) -> Trajectory:
        """Resample on a uniform grid of ``fps`` frames per second.

        The grid runs from ``start`` (default ``times[0]``) in steps of 1/fps up to and
        including ``end`` (default ``times[-1]``) where it falls on the grid.
        """
        if not isinstance(fps, int | float) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        t0 = float(self.times[0]) if start is None else float(start)
        t1 = float(self.times[-1]) if end is None else float(end)
        if t1 < t0:
            raise ValueError(f"end {t1} is before start {t0}")
        n = math.floor((t1 - t0) * fps + 1e-9) + 1
        grid = t0 + np.arange(n, dtype=np.float64) / fps
        return Trajectory(grid, self.at(grid), self.names)

    def select(self, names: Sequence[str]) -> Trajectory:
        """A trajectory with only the given parameters, in the given order."""
        cols = [self.column(n) for n in names]
        return Trajectory(self.times, np.stack(cols, axis=1), tuple(names))

    # --- CSV -------------------------------------------------------------------------------

    def to_csv(self, path: str | Path | None = None) -> str:
        """Write ``t,<name>,...``, one row a frame; return the text (and write ``path``)."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(("t", *self.names))
        for t, row in zip(self.times, self.values, strict=True):
            writer.writerow((f"{t:.6f}", *(f"{v:.6g}" for v in row)))
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    @classmethod
    def from_csv(cls, source: str | Path) -> Trajectory:
        """Read a CSV written by :meth:`to_csv` (a path, or the text itself if it has a newline)."""
        name, text = _csv_source(source)
        header, data = _csv_rows(name, text)
        if not data:
            raise ValueError(f"{name}: no frames after the header")
        arr = np.asarray(data, dtype=np.float64)
        if np.any(arr[:, 0] < 0):
            bad = int(np.argmax(arr[:, 0] < 0))
            raise ValueError(
                f"{name}: line {bad + 2} has t={arr[bad, 0]:g}; times start at 0 or later "
                "(t = 0 is the start of the audio)"
            )
        try:
            return cls(arr[:, 0], arr[:, 1:], tuple(header[1:]))
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None

    # --- TextGrid --------------------------------------------------------------------------

    def to_textgrid(self, path: str | Path, phones: Sequence[Phone] | None = None) -> None:
        """Write a Praat TextGrid: one point tier per parameter (value as the label).

        With ``phones`` an interval tier ``phones`` is added, so the alignment travels too.
        """
        from synthesis.textgrid import trajectory_to_textgrid

        trajectory_to_textgrid(self, path, phones)

    @classmethod
    def from_textgrid(cls, path: str | Path, names: Sequence[str] | None = None) -> Trajectory:
        """Read the point tiers written by :meth:`to_textgrid` (``names`` picks tiers)."""
        from synthesis.textgrid import trajectory_from_textgrid

        return trajectory_from_textgrid(path, names)


def _csv_source(source: str | Path) -> tuple[str, str]:
    """(name for messages, text) of a CSV given as a path or as the text itself."""
    if isinstance(source, Path) or "\n" not in str(source):
        name = str(source)
        try:
            text = read_text(source)  # a regular file only: a FIFO would hang
        except OSError as exc:
            raise ValueError(f"cannot read trajectory CSV {name}: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise ValueError(
                f"trajectory CSV {name} is not UTF-8 text (byte {exc.object[exc.start]:#04x} "
                f"at offset {exc.start}); save it as UTF-8 CSV"
            ) from None
    else:
        name, text = "<csv text>", str(source)
    return name, text


def _csv_rows(name: str, text: str) -> tuple[list[str], list[list[float]]]:
    """The header and the numeric rows of a trajectory CSV, checked line by line."""
    try:  # newline=None: any line ends, a lone CR included
        reader = csv.reader(io.StringIO(text, newline=None))
        rows = [r for r in reader if r and any(c.strip() for c in r)]
    except csv.Error as exc:
        raise ValueError(f"{name}: not CSV ({exc}); write one frame a line, t first") from None
    if not rows:
        raise ValueError(f"{name}: empty trajectory CSV; expected a header 't,<name>,...'")
    header = [h.strip() for h in rows[0]]
    if header[0] != "t" or len(header) < 2:
        raise ValueError(
            f"{name}: header must be 't,<name>,...' (e.g. t,{','.join(PARAMETERS)}), "
            f"got {','.join(header)}"
        )
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(
                f"{name}: line {lineno} has {len(row)} fields, the header has {len(header)}"
            )
        try:
            data.append([float(c) for c in row])
        except ValueError:
            raise ValueError(f"{name}: line {lineno} has a non-numeric field: {row}") from None
    return header, data
