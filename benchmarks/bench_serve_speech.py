"""``POST /say`` with a recorded voice: how long the 202 takes (the voice is aligned before
it) and whether ``/status`` stays responsive meanwhile (the alignment runs in the body
parser's worker process, not on the event loop).

The voice is espeak-ng's Czech saying a sentence nine times (about 16 s), resampled to
16 kHz, sent as base64 JSON to the real ``talkinghead serve`` (simulated bus). Figures:
``voice_s``, ``post_to_202_s`` and its ratio to ``voice_s``; ``/status`` round trips while
the POST is in flight (``status_during_p50_ms``, ``..._max_ms``, how many) against the same
service idle just before (``status_idle_p50_ms``, the baseline) and the ratio of the p50s;
the utterance's final state and its word count (45 expected).

Run: ``.venv/bin/python benchmarks/bench_serve_speech.py``.
"""

from __future__ import annotations

import base64
import io
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit
from scipy.io import wavfile
from scipy.signal import resample_poly

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from synthesis.frontend import get_backend  # noqa: E402
from tests.harness.serve import http, serve, wait_report  # noqa: E402

TEXT = " ".join(["Dobrý den, jak se máte?"] * 9)
RATE = 16_000


def _voice() -> tuple[bytes, float]:
    utt = get_backend("espeak").utterance(TEXT, "cs")
    assert utt.audio is not None
    audio = resample_poly(utt.audio.astype(np.float64), RATE, utt.sample_rate)
    buf = io.BytesIO()
    wavfile.write(buf, RATE, np.round(np.clip(audio, -1, 1) * 32767).astype(np.int16))
    return buf.getvalue(), audio.shape[0] / RATE


def _round_trip(url: str) -> float:
    t = time.perf_counter()
    http(f"{url}/status")
    return time.perf_counter() - t


def main() -> None:
    wav, seconds = _voice()
    body = {"speech": base64.b64encode(wav).decode("ascii"), "text": TEXT}
    with serve("--idle", "off") as served:
        for _ in range(5):  # warm the connection path
            _round_trip(served.url)
        idle = [_round_trip(served.url) for _ in range(50)]
        out: dict[str, Any] = {}

        def post() -> None:
            t = time.perf_counter()
            out["answer"] = http(f"{served.url}/say", "POST", body, timeout=300)
            out["s"] = time.perf_counter() - t

        poster = threading.Thread(target=post)
        poster.start()
        during = []
        while poster.is_alive():
            during.append(_round_trip(served.url))
            time.sleep(0.02)
        poster.join()
        status, answer, _ = out["answer"]
        assert status == 202, answer
        report = wait_report(served.url, answer["id"], timeout=300)
    p50_idle, p50_during = float(np.median(idle)), float(np.median(during))
    emit(
        "serve_speech",
        {
            "voice_s": round(seconds, 2),
            "post_to_202_s": round(out["s"], 2),
            "post_to_202_per_voice_s": round(out["s"] / seconds, 3),
            "status_idle_p50_ms": round(1000 * p50_idle, 2),
            "status_during_p50_ms": round(1000 * p50_during, 2),
            "status_during_max_ms": round(1000 * max(during), 2),
            "status_during_n": len(during),
            "status_p50_ratio": round(p50_during / p50_idle, 2),
            "state": report["state"],
            "words": len(report["speech"]["words"]),
        },
    )


if __name__ == "__main__":
    main()
