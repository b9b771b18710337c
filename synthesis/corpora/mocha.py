"""MOCHA-TIMIT EMA: Edinburgh Speech Tools (EST) track files, binary or ASCII, with labels.

MOCHA-TIMIT (Wrench 2000, CSTR Edinburgh) records 2D midsagittal EMA at 500 Hz for the coils
ui li ul ll tt tb td v (upper and lower incisor, upper and lower lip, tongue tip, body and
dorsum, velum) and the reference bn (bridge of the nose). Files come in three forms:

- **EST binary** (``.ema`` as distributed): an ASCII header starting ``EST_File Track`` with
  ``DataType binary``, ``ByteOrder 10`` (little endian; ``01`` big endian), ``NumFrames``,
  ``NumChannels``, ``Channel_<k> <name>`` lines, then ``EST_Header_End`` and, per frame,
  float32 time, float32 presence flag (0 = break) and the channel values;
- **EST ASCII**: the same header with ``DataType ascii`` and one text row per frame;
- **plain ASCII** (as converted by ``ch_track -otype ascii``): no header, one row per frame
  with time, presence flag and the 20 channels in MOCHA's order (:data:`MOCHA_CHANNELS`).

Positions are in hundredths of a millimetre (divided by 100 here). Labels are the ``.lab``
(``start end phone``, TIMIT-style phones, ``breath`` and ``sil``) beside the ``.ema``; a
``.wav`` beside it becomes the audio.

The parameters: lip aperture = |ul - ll|, protrusion = mean x of ul and ll, upper lip raise
= ul y, jaw = lowering of li y (the lower incisor); the axes are oriented from anatomy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.corpora.base import Recording, fill_gaps, find_labels, lip_parameters, speaker_of
from synthesis.corpora.labels import read_labels
from synthesis.types import PARAMETERS, Trajectory, Utterance

MOCHA_CHANNELS: tuple[str, ...] = (
    "ui_x", "li_x", "ul_x", "ll_x", "tt_x", "ui_y", "li_y", "ul_y", "ll_y", "tt_y",
    "tb_x", "td_x", "v_x", "xx_x", "bn_x", "tb_y", "td_y", "v_y", "xx_y", "bn_y",
)  # fmt: skip
"""Channel order of MOCHA EMA tracks (``xx`` is the unused tenth coil)."""

UNITS_PER_MM = 100.0

_HEADER_END = b"EST_Header_End"


def read_est_track(path: str | Path) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Times (n,) and channels {name: (n,)} of an EST track, binary or ASCII, or of a
    headerless MOCHA ASCII table. Frames flagged as breaks are NaN."""
    p = Path(path)
    try:
        blob = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"EMA file {p} cannot be read: {exc.strerror}") from None
    if not blob.startswith(b"EST_File"):
        return _plain_ascii(p, blob)
    end = blob.find(_HEADER_END)
    if end < 0:
        raise ValueError(f"EMA file {p}: EST header has no EST_Header_End line")
    header, names = _header(blob[:end].decode("ascii", errors="replace"), p)
    body = blob[blob.index(b"\n", end) + 1 :]
    width = 2 + len(names)
    frames = int(header["NumFrames"])
    if header["DataType"] == "binary":
        order = header.get("ByteOrder", "10")
        dtype = np.dtype("<f4" if order in ("10", "LittleEndian", "little") else ">f4")
        data = np.frombuffer(body, dtype=dtype)
        if data.size < frames * width:
            raise ValueError(
                f"EMA file {p}: header says {frames} frames of {width} floats, the data holds "
                f"{data.size} floats; the file is truncated"
            )
        table = data[: frames * width].astype(np.float64).reshape(frames, width)
    elif header["DataType"] == "ascii":
        table = _numeric(body.decode("ascii", errors="replace"), p, width)[:frames]
    else:
        raise ValueError(f"EMA file {p}: unknown EST DataType {header['DataType']!r}")
    return _split(table, names)


def _header(text: str, path: Path) -> tuple[dict[str, str], list[str]]:
    """The header's fields and its channel names in channel order."""
    fields: dict[str, str] = {}
    channels: dict[int, str] = {}
    for line in text.splitlines()[1:]:
        parts = line.split(None, 1)
        if len(parts) != 2:
            continue
        key, value = parts[0], parts[1].strip()
        if key.startswith("Channel_"):
            channels[int(key.split("_", 1)[1])] = value
        else:
            fields[key] = value
    for key in ("DataType", "NumFrames", "NumChannels"):
        if key not in fields:
            raise ValueError(f"EMA file {path}: EST header lacks {key}")
    n = int(fields["NumChannels"])
    if sorted(channels) != list(range(n)):
        raise ValueError(
            f"EMA file {path}: EST header names channels {sorted(channels)}, not 0..{n - 1}"
        )
    return fields, [channels[k] for k in range(n)]


def _numeric(text: str, path: Path, width: int) -> NDArray[np.float64]:
    rows = [line.split() for line in text.splitlines() if line.strip()]
    if not rows or any(len(r) != width for r in rows):
        bad = next((len(r) for r in rows if len(r) != width), 0)
        raise ValueError(f"EMA file {path}: expected {width} numbers a row, found a row of {bad}")
    try:
        return np.array(rows, dtype=np.float64)
    except ValueError:
        raise ValueError(f"EMA file {path}: non-numeric value in the data") from None


def _plain_ascii(
    path: Path, blob: bytes
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    try:
        text = blob.decode("ascii")
    except UnicodeDecodeError:
        raise ValueError(
            f"EMA file {path} is neither an EST track (no 'EST_File' header) nor an ASCII table"
        ) from None
    table = _numeric(text, path, 2 + len(MOCHA_CHANNELS))
    return _split(table, list(MOCHA_CHANNELS))


def _split(
    table: NDArray[np.float64], names: list[str]
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    present = table[:, 1] != 0
    values = np.where(present[:, None], table[:, 2:], np.nan)
    return table[:, 0], {name: values[:, k] for k, name in enumerate(names)}


def load_mocha(
    path: str | Path, labels: str | Path | None = None, alphabet: str = "auto"
) -> tuple[list[Recording], list[str]]:
    """One raw recording (mm) from a MOCHA ``.ema`` and its labels (default: beside it)."""
    from synthesis.frontend.audio import phone_energy, read_wav

    p = Path(path)
    times, ch = read_est_track(p)
    needed = ("ul_x", "ul_y", "ll_x", "ll_y", "li_x", "li_y", "td_x", "td_y")
    missing = [c for c in needed if c not in ch]
    if missing:
        raise ValueError(f"EMA file {p} lacks channels {missing}; it has {sorted(ch)}")

    def coil(name: str) -> NDArray[np.float64]:
        return np.stack([ch[f"{name}_x"], ch[f"{name}_y"]], axis=1) / UNITS_PER_MM

    raw = lip_parameters(coil("ul"), coil("ll"), coil("li"), coil("td"), 0, 1)
    times, values, note = fill_gaps(times, raw, f"EMA file {p}")
    phones = read_labels(Path(labels) if labels is not None else find_labels(p), alphabet)
    wav = p.with_suffix(".wav")
    if wav.is_file():
        audio, rate = read_wav(wav)
        utt = Utterance(p.stem, "en", phones, audio, rate, phone_energy(audio, phones, rate))
    else:
        utt = Utterance(p.stem, "en", phones)
    rec = Recording(p.stem, speaker_of(p), utt, Trajectory(times, values, PARAMETERS), p, "mm")
    return [rec], [note] if note else []
