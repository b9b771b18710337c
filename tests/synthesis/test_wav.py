"""Reading WAV files (synthesis/frontend/wav.py): every common sample kind, checked headers,
memory bounded by the audio; and ``align`` on such files (#20 items 10 and 12)."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.io import wavfile

from synthesis.frontend.audio import read_wav
from synthesis.frontend.base import FrontendError
from synthesis.frontend.wav import wav_info

RATE = 16_000


def _tone(n: int = 1600) -> np.ndarray:
    t = np.arange(n) / RATE
    return (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float64)


def _header(rate: int, channels: int, bits: int, n_bytes: int, tag: int = 1) -> bytes:
    block = channels * bits // 8
    fmt = struct.pack("<HHIIHH", tag, channels, rate, rate * block, block, bits)
    return (
        b"RIFF"
        + struct.pack("<I", min(4 + 8 + len(fmt) + 8 + n_bytes, 0xFFFFFFFF))
        + b"WAVE"
        + b"fmt "
        + struct.pack("<I", len(fmt))
        + fmt
        + b"data"
        + struct.pack("<I", n_bytes)
    )


@pytest.mark.parametrize(
    ("dtype", "scale", "offset"),
    [
        (np.uint8, 127, 128),  # 8-bit WAV is unsigned: silence is 128
        (np.int16, 32767, 0),
        (np.int32, 2**31 - 1, 0),
        (np.float32, 1.0, 0),
        (np.float64, 1.0, 0),
    ],
)
def test_pcm_and_float_kinds_read_back_the_signal(
    tmp_path: Path, dtype: type, scale: float, offset: int
) -> None:
    x = _tone()
    path = tmp_path / "x.wav"
    wavfile.write(
        path,
        RATE,
        (np.round(x * scale) + offset).astype(dtype) if offset or scale > 1 else x.astype(dtype),
    )
    got, rate = read_wav(path)
    assert rate == RATE and got.dtype == np.float32 and got.shape == x.shape
    # within one quantization step of the kind (8-bit: 1/128)
    assert np.max(np.abs(got - x)) <= 1.0 / scale + 1e-6
    assert abs(float(np.mean(got))) < 0.01  # the 8-bit offset is removed


def test_24_bit_and_stereo(tmp_path: Path) -> None:
    x = _tone()
    v = np.round(x * (2**23 - 1)).astype(np.int64)
    left = (v & 0xFFFFFF).astype(np.uint32)
    right = ((-v) & 0xFFFFFF).astype(np.uint32)  # the other channel inverted: the mean is 0
    frames = np.stack([left, right], axis=1).reshape(-1)
    raw = np.stack([frames & 0xFF, (frames >> 8) & 0xFF, (frames >> 16) & 0xFF], axis=1)
    data = raw.astype(np.uint8).tobytes()
    path = tmp_path / "s24.wav"
    path.write_bytes(_header(RATE, 2, 24, len(data)) + data)
    got, rate = read_wav(path)
    assert rate == RATE and got.shape == x.shape
    assert np.max(np.abs(got)) < 1e-6  # left + right = 0
    mono = tmp_path / "m24.wav"
    one = np.stack([left & 0xFF, (left >> 8) & 0xFF, (left >> 16) & 0xFF], axis=1)
    mono.write_bytes(_header(RATE, 1, 24, x.size * 3) + one.astype(np.uint8).tobytes())
    got, _ = read_wav(mono)
    assert np.max(np.abs(got - x)) < 2.0 / 2**23


def test_header_claiming_more_than_the_file_holds_is_one_error(tmp_path: Path) -> None:
    path = tmp_path / "liar.wav"
    path.write_bytes(_header(44_100, 1, 16, 4_000_000_000) + bytes(960))  # about 1 KB
    with pytest.raises(FrontendError, match=r"liar\.wav.*4000000000 bytes.*holds 960"):
        read_wav(path)


def test_unknown_data_size_reads_to_the_end(tmp_path: Path) -> None:
    x = (_tone() * 32767).astype(np.int16)
    path = tmp_path / "stream.wav"
    path.write_bytes(_header(RATE, 1, 16, 0xFFFFFFFF) + x.tobytes())
    got, _ = read_wav(path)
    assert got.shape == x.shape


def test_a_long_file_is_refused_from_its_header(tmp_path: Path) -> None:
    path = tmp_path / "two_hours.wav"
    n_bytes = 2 * 3600 * 44_100 * 2
    with path.open("wb") as f:  # sparse: the 635 MB of zeros take no disk
        f.write(_header(44_100, 1, 16, n_bytes))
        f.truncate(len(_header(44_100, 1, 16, n_bytes)) + n_bytes)
    assert wav_info(path).seconds == pytest.approx(7200.0)
    with pytest.raises(FrontendError, match="7200.0 s long, more than the 60 s"):
        read_wav(path, max_seconds=60)


@pytest.mark.parametrize(
    ("payload", "needle"),
    [
        (b"RIFX" + bytes(8), "not a RIFF/WAVE"),
        (b"RIFF\x00\x00\x00\x00WAVEjunk\x00\x00\x00\x00", "no 'fmt ' chunk"),
        (_header(8000, 1, 8, 10, tag=7) + bytes(10), "µ-law"),
        (_header(8000, 1, 16, 10)[:-8], "no 'data' chunk"),
    ],
)
def test_bad_headers_name_the_problem(tmp_path: Path, payload: bytes, needle: str) -> None:
    path = tmp_path / "bad.wav"
    path.write_bytes(payload)
    with pytest.raises(FrontendError, match=needle):
        read_wav(path)


# --- align on such files: one line, exit 2, bounded memory --------------------------------


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", *args], capture_output=True, text=True, timeout=120
    )


def test_align_an_8_bit_wav_of_speech(tmp_path: Path) -> None:
    from synthesis.frontend import get_backend

    utt = get_backend("espeak").utterance("Dobrý den, jak se máte?")
    assert utt.audio is not None
    path = tmp_path / "eight.wav"
    pcm = np.clip(np.round(utt.audio * 127) + 128, 0, 255).astype(np.uint8)
    wavfile.write(path, utt.sample_rate, pcm)
    out = _cli("align", str(path), "--text", "Dobrý den, jak se máte?", "--json")
    assert out.returncode == 0, out.stderr
    assert "máte" in out.stdout


def test_align_refuses_a_lying_header_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "liar.wav"
    path.write_bytes(_header(44_100, 1, 16, 4_000_000_000) + bytes(960))
    out = _cli("align", str(path), "--text", "Dobrý den")
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert "liar.wav" in lines[0] and "cut short" in lines[0]


def test_align_refuses_two_hours_without_reading_them(tmp_path: Path) -> None:
    path = tmp_path / "two_hours.wav"
    n_bytes = 2 * 3600 * 44_100 * 2
    with path.open("wb") as f:
        f.write(_header(44_100, 1, 16, n_bytes))
        f.truncate(44 + n_bytes)
    # Peak memory of the whole command: reading the samples would take 1.3 GB as float32.
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss over exec from the forking process
    # (pytest, hundreds of MB), while VmHWM belongs to this process's own memory.
    code = (
        "import re, sys\n"
        "from talkinghead.cli import main\n"
        "rc = main(['align', sys.argv[1], '--text', 'Dobrý den'])\n"
        "status = open('/proc/self/status').read()\n"
        "print(int(re.search(r'VmHWM:\\s+(\\d+)', status).group(1)) // 1024)\n"
        "sys.exit(rc)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2, out.stderr
    assert "7200.0 s long" in out.stderr and "Traceback" not in out.stderr
    assert int(out.stdout.split()[-1]) < 400  # MB: the libraries, no samples
