"""Label files and TextGrids as a front end: any TTS that gives phones with times plugs in here.

A label file has one ``start end phone`` line a phone (seconds, whitespace separated, IPA or
a pause spelled ``sil``, ``sp`` or ``pau``); blank lines and ``#`` comments are skipped. A
``.TextGrid`` file is read through praatio (the tier named ``phones``, else the first interval
tier). Gaps between labels become pauses, so the phones always cover the timeline from 0.
If a WAV file with the same stem lies beside the labels, it is loaded as the audio and the
per-phone energy is computed from it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from synthesis.frontend.audio import phone_energy, read_wav
from synthesis.frontend.base import Backend, FrontendError
from synthesis.frontend.phones import canonical_phones
from synthesis.inputs import problem, read_bytes, read_text
from synthesis.textgrid import read_phones_textgrid, write_phones_textgrid
from synthesis.types import PAUSE, PAUSE_ALIASES, Phone, Utterance

_EPS = 1e-6

MAX_LABEL_SECONDS = 3 * 3600.0
"""Latest time a label file may reach (3 hours): longer timelines would need gigabytes of
frames downstream. Split longer recordings into several files."""


def _parse_lines(path: Path) -> list[Phone]:
    try:
        text = read_text(path)
    except OSError as exc:
        raise FrontendError(f"label file {path} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise FrontendError(f"label file {path} is not UTF-8 text; save it as UTF-8") from None
    phones: list[Phone] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        fields = raw.split()
        # A comment is a field that starts with '#' where no label can stand: first on the
        # line, or after the three fields. TIMIT's 'h#' label survives.
        if not fields or fields[0].startswith("#"):
            continue
        if len(fields) > 3 and fields[3].startswith("#"):
            fields = fields[:3]
        where = f"label file {path}, line {lineno}"
        if len(fields) != 3:
            raise FrontendError(f"{where}: expected 'start end phone', got {raw.strip()!r}")
        try:
            start, end = float(fields[0]), float(fields[1])
        except ValueError:
            raise FrontendError(
                f"{where}: times must be numbers in seconds, got {raw.strip()!r}"
            ) from None
        if not (math.isfinite(start) and math.isfinite(end)):
            raise FrontendError(f"{where}: times must be finite, got {raw.strip()!r}")
        if start < 0 or end < 0:
            raise FrontendError(f"{where}: negative time in {raw.strip()!r}; times start at 0")
        _check_bound(max(start, end), where)
        if end <= start:
            raise FrontendError(f"{where}: end {end} is not after start {start}")
        symbol = PAUSE if fields[2].lower() in PAUSE_ALIASES else fields[2]
        phones.append(Phone(symbol, start, end))
    if not phones:
        raise FrontendError(f"label file {path} has no labels; expected 'start end phone' lines")
    return phones


def _check_bound(t: float, where: str) -> None:
    if t > MAX_LABEL_SECONDS:
        raise FrontendError(
            f"{where}: time {t:g} s is past the limit of {MAX_LABEL_SECONDS:g} s "
            f"({MAX_LABEL_SECONDS / 3600:g} hours) for one label file; split the recording"
        )


def _check_textgrid_encoding(path: Path) -> None:
    """Praat writes UTF-8 or UTF-16 (with a byte-order mark); anything else names the file."""
    try:
        data = read_bytes(path)
    except OSError as exc:
        raise FrontendError(f"TextGrid {path} cannot be read: {exc.strerror}") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FrontendError(
            f"TextGrid {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start}); save it from Praat as UTF-8 or UTF-16"
        ) from None


def read_raw_labels(path: str | Path) -> list[Phone]:
    """The labels of a label file or TextGrid as written: symbols not yet checked against the
    inventory (pause spellings become :data:`PAUSE`), times validated per label but not yet
    for order or gaps. Corpus loaders use it to map another alphabet (ARPAbet) first."""
    p = Path(path)
    why = problem(p)
    if why is not None:
        raise FrontendError(f"label file {p} {why}")
    if p.suffix.lower() != ".textgrid":
        return _parse_lines(p)
    _check_textgrid_encoding(p)
    try:
        raw = read_phones_textgrid(p)
    except ValueError as exc:
        raise FrontendError(str(exc)) from None
    if not raw:
        raise FrontendError(f"TextGrid {p} has an empty phone tier")
    for i, ph in enumerate(raw, start=1):
        _check_bound(ph.end, f"TextGrid {p}, interval {i}")
    return raw


def _check_order(phones: Sequence[Phone], path: Path) -> list[Phone]:
    """Reject unsorted or overlapping labels; fill gaps (and a late start) with pauses."""
    out: list[Phone] = []
    t = 0.0
    for i, p in enumerate(phones):
        if i and p.start < phones[i - 1].start - _EPS:
            raise FrontendError(
                f"label file {path}: label {i + 1} ({p.symbol} at {p.start}) comes before label "
                f"{i} ({phones[i - 1].symbol} at {phones[i - 1].start}); sort the labels by time"
            )
        if p.start < t - _EPS:
            raise FrontendError(
                f"label file {path}: label {i + 1} ({p.symbol} {p.start}-{p.end}) overlaps the "
                f"previous label, which ends at {t}; labels must not overlap"
            )
        if p.start > t + _EPS:
            out.append(Phone(PAUSE, t, p.start))
        # Within rounding of the previous end: snap, so the phones stay contiguous.
        start = t if abs(p.start - t) <= _EPS else p.start
        if p.end <= start:
            raise FrontendError(f"label file {path}: label {i + 1} ({p.symbol}) has no duration")
        out.append(Phone(p.symbol, start, p.end))
        t = p.end
    return out


def read_label_file(path: str | Path) -> list[Phone]:
    """Read a label file or TextGrid into phones covering ``[0, last end]``, symbols canonical."""
    p = Path(path)
    return canonical_phones(_check_order(read_raw_labels(p), p), source=f"label file {p}")


def write_label_file(phones: Sequence[Phone], path: str | Path) -> None:
    """Write ``start end phone`` lines, or a TextGrid when ``path`` ends in ``.TextGrid``."""
    p = Path(path)
    if p.suffix.lower() == ".textgrid":
        write_phones_textgrid(phones, p)
        return
    lines = [f"{ph.start:.6f} {ph.end:.6f} {ph.symbol}" for ph in phones]
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")


class LabelBackend(Backend):
    """Phones and times from a label file or TextGrid (the text argument is its path)."""

    name = "labels"

    @classmethod
    def is_available(cls) -> bool:
        return True

    def supported_languages(self) -> tuple[str, ...]:
        return ("cs", "en")

    def utterance(self, text: str, language: str = "cs") -> Utterance:
        """Read the labels at path ``text``; a same-stem WAV beside it becomes the audio."""
        self.check_language(language)
        path = Path(text)
        phones = read_label_file(path)
        wav = path.with_suffix(".wav")
        if not wav.is_file():
            return Utterance(text=str(path), language=language, phones=tuple(phones))
        audio, rate = read_wav(wav)
        duration = audio.shape[0] / rate
        if phones[-1].end > duration + 0.05:
            raise FrontendError(
                f"label file {path} ends at {phones[-1].end:.3f} s but {wav} is only "
                f"{duration:.3f} s long; the labels do not belong to this audio"
            )
        if phones[-1].end < duration - _EPS:
            # Trailing audio past the last label is silence, so the phones cover the audio.
            if phones[-1].symbol == PAUSE:
                phones[-1] = Phone(PAUSE, phones[-1].start, duration)
            else:
                phones.append(Phone(PAUSE, phones[-1].end, duration))

        return Utterance(
            text=str(path),
            language=language,
            phones=tuple(phones),
            audio=audio,
            sample_rate=rate,
            energy=phone_energy(audio, phones, rate),
        )
