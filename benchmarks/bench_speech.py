"""``say --speech``: time to first motion, and what the alignment costs of it.

The voice is espeak-ng's English written as a 16 kHz WAV (a short sentence, about 2 s, and
five sentences, about 10 s); ``say`` runs on the simulated bus with the WAV sink (no sound
card here). Measured, each the median of ``RUNS`` runs:

- **library API**: ``talkinghead.stages.say.say(SayOptions(speech=WAV, text=T))`` from the call
  to the first servo frame (the report's ``time_to_first_motion_s``); the baseline in the
  same run is the same text synthesized by espeak-ng (``SayOptions(text=T)``), so
  ``speech_minus_text_s`` is what aligning the voice first adds;
- **command**: ``python -m talkinghead say --speech WAV --text T`` from the process's spawn to
  its first servo frame (the report's ``clock_s.first_motion``, on the monotonic clock the
  processes share), beside the same text synthesized;
- **alignment alone**: :func:`talkinghead.stages.speech.load_voice` (reading, aligning with the
  wrong-transcript check), as seconds and a real-time factor.

Prints the figures as one JSON line (the last line).
Run: ``.venv/bin/python benchmarks/bench_speech.py``
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit
from scipy.io import wavfile
from scipy.signal import resample_poly

from synthesis.frontend import get_backend
from talkinghead.stages.say import SayOptions, say
from talkinghead.stages.speech import load_voice

RUNS = 3
LANG = "en-us"
VOICES = {
    "short": "Please bring me a map.",
    "long": (
        "The birch canoe slid on the smooth planks. Glue the sheet to the dark blue "
        "background. It is easy to tell the depth of a well. These days a chicken leg is a "
        "rare dish. Rice is often served in round bowls."
    ),
}


def _voice(text: str, path: Path) -> tuple[Path, float]:
    """espeak-ng's ``text`` as a 16 kHz 16-bit WAV at ``path``; returns it and its length."""
    utt = get_backend("espeak").utterance(text, LANG)
    assert utt.audio is not None
    audio = resample_poly(utt.audio.astype(np.float64), 16_000, utt.sample_rate)
    wavfile.write(path, 16_000, np.round(np.clip(audio, -1, 1) * 32767).astype(np.int16))
    return path, audio.shape[0] / 16_000


def _library(text: str, wav: Path | None) -> float:
    result = say(SayOptions(text=text, speech=wav, language=LANG))
    assert result.error is None, result.error
    return float(result.report["time_to_first_motion_s"])


def _command(text: str, wav: Path | None, folder: Path) -> float:
    report = folder / "r.json"
    args = [sys.executable, "-m", "talkinghead", "say", "--text", text, "--lang", LANG]
    args += ["--report", str(report)] + (["--speech", str(wav)] if wav else [])
    t0 = time.monotonic()
    done = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    clock = json.loads(report.read_text(encoding="utf-8"))["clock_s"]
    return float(clock["first_motion"]) - t0


def main() -> None:
    out: dict[str, Any] = {"runs": RUNS}
    with tempfile.TemporaryDirectory(prefix="bench-speech-") as tmp:
        folder = Path(tmp)
        _library("Warm up.", None)  # espeak-ng and the models loaded once, as in a service
        for label, text in VOICES.items():
            wav, seconds = _voice(text, folder / f"{label}.wav")
            load_voice(wav, text, LANG)  # the cohort's speech synthesized once
            align = []
            for _ in range(RUNS):
                t0 = time.perf_counter()
                load_voice(wav, text, LANG)
                align.append(time.perf_counter() - t0)
            lib_speech = [_library(text, wav) for _ in range(RUNS)]
            lib_text = [_library(text, None) for _ in range(RUNS)]
            cmd_speech = [_command(text, wav, folder) for _ in range(RUNS)]
            cmd_text = [_command(text, None, folder) for _ in range(RUNS)]
            med = statistics.median
            out[label] = {
                "audio_s": round(seconds, 2),
                "align_s": round(med(align), 3),
                "align_rtf": round(med(align) / seconds, 3),
                "library_first_motion_s": round(med(lib_speech), 3),
                "library_text_first_motion_s": round(med(lib_text), 3),
                "library_speech_minus_text_s": round(med(lib_speech) - med(lib_text), 3),
                "command_first_motion_s": round(med(cmd_speech), 3),
                "command_text_first_motion_s": round(med(cmd_text), 3),
                "command_speech_minus_text_s": round(med(cmd_speech) - med(cmd_text), 3),
            }
    emit("speech", out)


if __name__ == "__main__":
    main()
