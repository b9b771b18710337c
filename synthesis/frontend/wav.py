"""Reading WAV files of any common kind, with memory bounded by the audio, not the header.

What is read: RIFF/WAVE with PCM samples of 8 (unsigned, offset 128), 16, 24 or 32 bits, or
IEEE float of 32 or 64 bits, in any number of channels (averaged to mono), at any rate;
``WAVE_FORMAT_EXTENSIBLE`` headers are unwrapped to their sub-format. The layout is the one
Microsoft's *Multimedia Programming Interface and Data Specifications 1.0* (1991) gives for
RIFF, with the extensible header of its later *WAVEFORMATEXTENSIBLE* note.

The header is checked before any sample is read: a file whose ``data`` chunk claims more bytes
than the file holds is refused (one line: it is cut short), and ``max_seconds`` refuses a
recording longer than the caller can take, so a 2-hour file costs a header read, not
gigabytes. The samples are then converted block by block into one float32 array, so the peak
memory is that array plus a block. A ``data`` size of 0 or 0xFFFFFFFF (what streaming
recorders leave when they are stopped before they patch the header) means "to the end of the
file".

Writing: :func:`write_wav` is the project's one WAV writer (mono 16-bit PCM, each sample
``round(clip(x, -1, 1) * 32767)``, ties to even).
"""

from __future__ import annotations

import struct
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from synthesis.frontend.base import FrontendError

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE
_UNKNOWN_SIZE = (0, 0xFFFFFFFF)
_BLOCK_FRAMES = 1 << 18
"""Frames converted at a time (a few MB of raw bytes whatever the file's length)."""
_NAMES = {6: "A-law", 7: "µ-law", 2: "ADPCM", 0x11: "IMA ADPCM", 0x55: "MP3"}


@dataclass(frozen=True)
class WavInfo:
    """What a WAV header says: sample rate, channels, bits and kind of each sample, where
    the samples start and how many frames (one sample per channel) there are."""

    sample_rate: int
    channels: int
    bits: int
    is_float: bool
    data_offset: int
    n_frames: int

    @property
    def seconds(self) -> float:
        """The recording's length in seconds."""
        return self.n_frames / self.sample_rate

    @property
    def frame_bytes(self) -> int:
        """Bytes per frame."""
        return self.channels * (self.bits // 8)


def _fail(path: Path, why: str) -> FrontendError:
    return FrontendError(f"cannot read WAV {path}: {why}")


def _chunks(f: BinaryIO, size: int, path: Path) -> dict[bytes, tuple[int, int]]:
    """Offsets and sizes of the chunks after the RIFF header, up to and with ``data``."""
    found: dict[bytes, tuple[int, int]] = {}
    pos = 12
    while pos + 8 <= size:
        f.seek(pos)
        head = f.read(8)
        cid, length = head[:4], struct.unpack("<I", head[4:])[0]
        found.setdefault(cid, (pos + 8, length))
        if cid == b"data":
            break
        pos += 8 + length + (length & 1)  # chunks are padded to an even length
    return found


def wav_info(path: str | Path) -> WavInfo:
    """Parse and check the header of the WAV file ``path`` (no sample is read).

    Raises :class:`FrontendError` naming the file and what is wrong with it.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        with p.open("rb") as f:
            riff = f.read(12)
            if len(riff) < 12 or riff[:4] not in (b"RIFF", b"RIFX", b"RF64") or riff[8:] != b"WAVE":
                raise _fail(p, "it is not a RIFF/WAVE file; give a .wav file")
            if riff[:4] != b"RIFF":
                raise _fail(
                    p, f"{riff[:4].decode()} WAV files are not supported; re-export as PCM WAV"
                )
            chunks = _chunks(f, size, p)
            if b"fmt " not in chunks:
                raise _fail(p, "it has no 'fmt ' chunk; the file is damaged, re-export it")
            fmt_at, fmt_len = chunks[b"fmt "]
            f.seek(fmt_at)
            fmt = f.read(min(fmt_len, 40))
    except OSError as exc:
        raise _fail(p, exc.strerror or str(exc)) from None
    tag, channels, rate, bits = _fmt_chunk(p, fmt)
    data_at, claimed = _data_chunk(p, chunks, size)
    frame = channels * (bits // 8)
    return WavInfo(int(rate), int(channels), int(bits), tag == _FLOAT, data_at, claimed // frame)


def _fmt_chunk(p: Path, fmt: bytes) -> tuple[int, int, int, int]:
    """(format tag, channels, rate, container bits) of a 'fmt ' chunk, checked."""
    if len(fmt) < 16:
        raise _fail(p, "its 'fmt ' chunk is too short; the file is damaged, re-export it")
    tag, channels, rate, _, block_align, valid_bits = struct.unpack("<HHIIHH", fmt[:16])
    # Samples sit in whole-byte containers (12-bit audio in 16 bits, 20 in 24): read those.
    bits = 8 * (block_align // channels) if channels and block_align % channels == 0 else 0
    bits = bits if valid_bits <= bits else valid_bits
    if tag == _EXTENSIBLE and len(fmt) >= 26:
        tag = struct.unpack("<H", fmt[24:26])[0]
    if tag not in (_PCM, _FLOAT):
        kind = _NAMES.get(tag, f"format code {tag}")
        raise _fail(p, f"its samples are {kind}, not PCM or float; re-export it as PCM WAV")
    supported = (32, 64) if tag == _FLOAT else (8, 16, 24, 32)
    if bits not in supported:
        raise _fail(p, f"{valid_bits}-bit samples are not supported; re-export as 16-bit PCM")
    if channels < 1 or rate < 1:
        raise _fail(p, f"its header says {channels} channels at {rate} Hz; the file is damaged")
    return tag, channels, rate, bits


def _data_chunk(p: Path, chunks: dict[bytes, tuple[int, int]], size: int) -> tuple[int, int]:
    """(offset, bytes) of the samples, checked against the file's ``size``."""
    if b"data" not in chunks:
        raise _fail(p, "it has no 'data' chunk (no samples); record it again")
    data_at, claimed = chunks[b"data"]
    available = max(size - data_at, 0)
    if claimed in _UNKNOWN_SIZE:
        claimed = available
    if claimed > available:
        raise _fail(
            p,
            f"its header says {claimed} bytes of samples but the file holds {available}: it "
            "is cut short or damaged; re-export it (e.g. ffmpeg -i IN.wav OUT.wav)",
        )
    return data_at, claimed


def _to_float(raw: bytes, info: WavInfo) -> NDArray[np.float32]:
    """Interleaved little-endian samples ``raw`` as float32 mono in [-1, 1]."""
    bits, ch = info.bits, info.channels
    if info.is_float:
        x = np.frombuffer(raw, dtype=f"<f{bits // 8}").astype(np.float32)
    elif bits == 8:  # unsigned: silence is 128
        x = (np.frombuffer(raw, dtype=np.uint8).astype(np.float32) - 128.0) / 128.0
    elif bits == 24:
        b = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        x = (np.where(v >= 1 << 23, v - (1 << 24), v)).astype(np.float32) / float(1 << 23)
    else:
        x = np.frombuffer(raw, dtype=f"<i{bits // 8}").astype(np.float32) / float(1 << (bits - 1))
    return x.reshape(-1, ch).mean(axis=1, dtype=np.float32) if ch > 1 else x


def read_wav_file(
    path: str | Path, max_seconds: float | None = None, what: str = "this"
) -> tuple[NDArray[np.float32], int]:
    """Mono float32 samples (n,) in [-1, 1] of the WAV file ``path`` and its sample rate.

    ``max_seconds`` refuses a longer recording from its header alone (``what`` names the use
    in that message). Raises :class:`FrontendError` naming the file for anything it cannot
    read. Float samples are taken as they are (a float WAV may exceed ±1).
    """
    p = Path(path)
    info = wav_info(p)
    if max_seconds is not None and info.seconds > max_seconds:
        raise FrontendError(
            f"WAV {p} is {info.seconds:.1f} s long, more than the {max_seconds:g} s {what} "
            "takes; cut it into shorter files (at pauses)"
        )
    out = np.empty(info.n_frames, dtype=np.float32)
    step = _BLOCK_FRAMES * info.frame_bytes
    try:
        with p.open("rb") as f:
            f.seek(info.data_offset)
            done = 0
            while done < info.n_frames:
                want = min(_BLOCK_FRAMES, info.n_frames - done)
                raw = f.read(min(step, want * info.frame_bytes))
                got = len(raw) // info.frame_bytes
                if got == 0:
                    raise _fail(p, "the file ended before its samples did; re-export it")
                out[done : done + got] = _to_float(raw[: got * info.frame_bytes], info)
                done += got
    except OSError as exc:
        raise _fail(p, exc.strerror or str(exc)) from None
    if info.is_float and not np.all(np.isfinite(out)):
        raise _fail(p, "it has NaN or infinite samples; re-export it as PCM WAV")
    return out, info.sample_rate


def write_wav(path: str | Path, audio: NDArray[np.floating], sample_rate: int) -> Path:
    """Write mono float audio in [-1, 1] (n,) as 16-bit PCM WAV (clipped, rounded to the
    nearest step); returns the path. ``ValueError`` for non-finite samples, another shape or
    a sample rate that is not a positive integer."""
    a = np.asarray(audio, dtype=np.float64)
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise ValueError(f"audio must be finite samples of shape (n,), got shape {a.shape}")
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer):
        raise ValueError(f"sample_rate must be a positive integer, got {sample_rate!r}")
    if sample_rate <= 0:
        raise ValueError(f"sample_rate must be a positive integer, got {sample_rate!r}")
    pcm = np.round(np.clip(a, -1.0, 1.0) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(sample_rate))
        w.writeframes(pcm.tobytes())
    return Path(path)
