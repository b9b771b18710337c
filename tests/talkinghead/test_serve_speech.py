"""``POST /say`` with a recorded voice: base64 in JSON and a multipart upload, on the real
``talkinghead serve`` (simulated bus on a pty, real dynamixel-sdk, real espeak-ng, the
project's aligner, uvicorn). No sound card here: the service's audio goes to the WAV sink
without a file, so what "plays" is read from the report's timeline.

The "recorded voice" is espeak-ng's Czech, resampled to 16 kHz and written as a WAV after
0.4 s of silence, so its words are known; every bad input must be a 4xx naming it, decided
before any 202 (the queue never sees it).
"""

from __future__ import annotations

import base64
import io
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.io import wavfile
from scipy.signal import resample_poly

from synthesis.frontend import get_backend
from talkinghead import client
from talkinghead.serve.requests import MAX_SPEECH_BYTES, MAX_VOICE_S, RequestError
from talkinghead.serve.voice import split_multipart
from tests.harness.serve import REPORT_KEYS, ROOT, Served, get, http, post, serve, wait_report

TEXT = "Dobrý den, jak se máte?"
WORDS = ["Dobrý", "den", "jak", "se", "máte"]
LANG = "cs"
RATE = 16_000
SAY = (sys.executable, "-m", "talkinghead", "say")
LEAD_S = 0.4
VOICE_WAIT_S = 300.0
"""How long a voice's POST /say may take to answer: it is aligned before the 202 (0.6-0.8 of
its length here, longer on a loaded machine and for the worker's first alignment)."""


def _wav(samples: np.ndarray, rate: int = RATE) -> bytes:
    buf = io.BytesIO()
    wavfile.write(buf, rate, samples)
    return buf.getvalue()


@pytest.fixture(scope="module")
def voice() -> bytes:
    """espeak-ng saying TEXT, 16 kHz 16-bit mono, with silence around it."""
    utt = get_backend("espeak").utterance(TEXT, LANG)
    assert utt.audio is not None
    audio = resample_poly(utt.audio.astype(np.float64), RATE, utt.sample_rate)
    audio = np.concatenate([np.zeros(int(LEAD_S * RATE)), audio, np.zeros(int(0.3 * RATE))])
    return _wav(np.round(np.clip(audio, -1, 1) * 32767).astype(np.int16))


def _seconds(wav: bytes) -> float:
    rate, samples = wavfile.read(io.BytesIO(wav))
    return samples.shape[0] / rate


@pytest.fixture(scope="module")
def service() -> Iterator[Served]:
    with serve("--idle", "off") as served:
        yield served


def _b64(wav: bytes) -> str:
    return base64.b64encode(wav).decode("ascii")


def _assert_played(report: dict[str, Any], wav: bytes, file: str) -> None:
    assert set(report) >= REPORT_KEYS | {"speech"}
    assert report["state"] == "done" and report["error"] is None, report["error"]
    speech = report["speech"]
    assert [w["text"] for w in speech["words"]] == WORDS
    assert speech["file"] == file and speech["language"] == LANG
    assert speech["match_score"] >= speech["match_threshold"]
    # The recording's own samples are what played: the utterance's audio is the WAV's length,
    # the timeline that played it that length rounded up to a whole servo frame, and the
    # phones are where the recording has them (silence for its first LEAD_S, which espeak-ng
    # synthesizing the text would not have).
    seconds = _seconds(wav)
    assert speech["duration_s"] == pytest.approx(seconds, abs=1e-3)
    period = 1.0 / report["frames"]["rate_hz"]
    assert 0.0 <= report["timelines"]["audio_s"] - seconds < period + 1e-6
    first = report["phones"][0]
    assert first[0] == "sil" and abs(first[2] - LEAD_S) < 0.1
    assert speech["words"][0]["start"] >= LEAD_S - 0.1
    assert report["frames"]["sent"] > 0


@pytest.mark.slow
def test_a_base64_voice_plays_with_its_words(service: Served, voice: bytes) -> None:
    status, answer = post(f"{service.url}/say", {"speech": _b64(voice), "text": TEXT}, VOICE_WAIT_S)
    assert status == 202, answer
    _assert_played(wait_report(service.url, answer["id"]), voice, "(base64 in the request)")


@pytest.mark.slow
def test_a_multipart_voice_plays_and_say_server_sends_one(service: Served, voice: bytes) -> None:
    # Hand-made: the WAV as a file part, the text and language as parts of their own.
    boundary = "XyZ-boundary"
    body = b"".join(
        [
            f'--{boundary}\r\nContent-Disposition: form-data; name="text"\r\n\r\n'.encode(),
            TEXT.encode(),
            f'\r\n--{boundary}\r\nContent-Disposition: form-data; name="lang"\r\n\r\ncs'.encode(),
            f'\r\n--{boundary}\r\nContent-Disposition: form-data; name="speech"; '
            'filename="take.wav"\r\nContent-Type: audio/wav\r\n\r\n'.encode(),
            voice,
            f"\r\n--{boundary}--\r\n".encode(),
        ]
    )
    headers = {"Content-Type": f"multipart/form-data; boundary={boundary}"}
    status, answer, _ = http(f"{service.url}/say", "POST", body, headers, timeout=VOICE_WAIT_S)
    assert status == 202, answer
    assert isinstance(answer, dict)
    _assert_played(wait_report(service.url, answer["id"]), voice, "take.wav")
    # The client (what ``say --server --speech`` uses): a JSON part beside the file part.
    report = client.say(service.url, TEXT, lang=LANG, speech=voice, timeout=60)
    _assert_played(report, voice, "speech.wav")


@pytest.mark.slow
def test_say_server_speech_sends_the_file(service: Served, voice: bytes, tmp_path: Path) -> None:
    wav = tmp_path / "take.wav"
    wav.write_bytes(voice)
    done = subprocess.run(
        [*SAY, "--server", service.url, "--speech", str(wav), "--text", TEXT, "--lang", LANG],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    job_id = json.loads(done.stdout.strip().splitlines()[-1])["id"]
    _assert_played(get(f"{service.url}/utterances/{job_id}"), voice, "speech.wav")


def _long_wav() -> bytes:
    return _wav(np.full(int((MAX_VOICE_S + 1) * 8000), 128, np.uint8), 8000)


BAD: dict[str, tuple[dict[str, Any], int, str, str]] = {
    "not a WAV": ({"speech": _b64(b"hello, not audio"), "text": TEXT}, 400, "speech", "RIFF"),
    "empty": ({"speech": "", "text": TEXT}, 400, "speech", "empty"),
    "bad base64": ({"speech": "not*base64!", "text": TEXT}, 400, "speech", "base64"),
    "not a string": ({"speech": 12, "text": TEXT}, 400, "speech", "base64 string"),
    "too long": ({"speech": _b64(_long_wav()), "text": TEXT}, 413, "speech", "MAX_VOICE_S"),
    "no speech": (
        {"speech": _b64(_wav(np.zeros(RATE, np.int16))), "text": TEXT},
        422,
        "speech",
        "no speech",
    ),
    "too many bytes": (
        {"speech": _b64(bytes(MAX_SPEECH_BYTES + 1)), "text": TEXT},
        413,
        "speech",
        "MAX_SPEECH_BYTES",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_voice_gets_a_4xx_naming_it_before_any_202(service: Served, case: str) -> None:
    body, code, field, says = BAD[case]
    done = get(f"{service.url}/status")["utterances_done"]
    status, answer = post(f"{service.url}/say", body, VOICE_WAIT_S)
    assert status == code and answer["field"] == field and says in answer["error"], answer
    assert "'speech'" in answer["error"]
    after = get(f"{service.url}/status")
    assert after["queue"] == [] and after["current"] is None
    assert after["utterances_done"] == done  # nothing was queued to fail later


@pytest.mark.slow
def test_text_the_voice_does_not_say_is_422_with_its_score(service: Served, voice: bytes) -> None:
    status, answer = post(
        f"{service.url}/say",
        {"speech": _b64(voice), "text": "Přines mi prosím tu starou mapu."},
        VOICE_WAIT_S,
    )
    assert status == 422 and answer["field"] == "text", answer
    assert answer["match_score"] < answer["match_threshold"]
    assert f"{answer['match_score']:.2f}" in answer["error"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("body", "field", "says"),
    [
        ({"speech": "UklGRg=="}, "text", "needs 'text'"),
        ({"speech": "UklGRg==", "trajectory": "t,jaw\n0,0"}, "trajectory", "not 'trajectory'"),
    ],
)
def test_a_voice_needs_its_text(
    service: Served, body: dict[str, Any], field: str, says: str
) -> None:
    status, answer = post(f"{service.url}/say", body, VOICE_WAIT_S)
    assert status == 400 and answer["field"] == field and says in answer["error"], answer


@pytest.mark.slow
@pytest.mark.parametrize(
    ("parts", "content_type", "says"),
    [
        ([("json", None, json.dumps({"text": TEXT}).encode())], None, "part 'speech'"),
        ([("speech", None, b"RIFF....")], None, "must be a file"),
        ([("speech", "a.wav", b"RIFF"), ("speed", None, b"2")], None, "unknown part 'speed'"),
        ([("speech", "a.wav", b"RIFF")], "multipart/form-data", "boundary"),
    ],
)
def test_a_bad_multipart_body_gets_a_400_naming_it(
    service: Served, parts: list[tuple[str, str | None, bytes]], content_type: str | None, says: str
) -> None:
    boundary = "b0und"
    chunks = []
    for name, filename, data in parts:
        extra = f'; filename="{filename}"' if filename else ""
        chunks.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"{extra}\r\n\r\n'.encode()
            + data
            + b"\r\n"
        )
    body = b"".join(chunks) + f"--{boundary}--\r\n".encode()
    ctype = content_type or f"multipart/form-data; boundary={boundary}"
    status, answer, _ = http(
        f"{service.url}/say", "POST", body, {"Content-Type": ctype}, timeout=VOICE_WAIT_S
    )
    assert status == 400 and isinstance(answer, dict) and says in answer["error"], answer


def test_multipart_parts_keep_their_bytes_exactly() -> None:
    # A binary part holding CR LF, "--" and a near-boundary comes back byte for byte.
    wav = b"RIFF\r\n--b0un\r\n\r\n\x00\xff" + bytes(range(256))
    body, ctype = client.voice_form({"text": TEXT, "lang": LANG}, wav, 'we"ird\r\n.wav')
    parts = split_multipart(body, ctype)
    assert parts["speech"] == (wav, "weird.wav")
    assert json.loads(parts["json"][0]) == {"text": TEXT, "lang": LANG}
    with pytest.raises(RequestError, match="closing boundary"):
        split_multipart(body[:-10], ctype)
