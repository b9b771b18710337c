"""A small client of ``talkinghead serve`` for programs (standard library only).

    from talkinghead.client import say, stop, status
    report = say("http://127.0.0.1:8765", "Dobrý den.")     # waits for the end; the report
    job = say(url, "Ahoj.", wait=False)                       # {"id": ..., "state": "queued"}
    stop(url)                                                 # barge-in
    status(url)["state"]                                      # "idle" | "speaking" | ...

A token (a non-local service) comes from ``token=`` or ``$TALKINGHEAD_TOKEN``. A refused
request raises :class:`ServiceError` with the service's status and message; a service that
cannot be reached raises :class:`ServiceUnreachable`, and something at the URL that does not
answer as the service does (not HTTP, not a JSON object, no utterance id: another program on
that port) :class:`NotAService`, one of them.
"""

from __future__ import annotations

import http.client
import json
import os
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable
from typing import Any

MAX_ANSWER_BYTES = 64 * 1024 * 1024
"""Longest answer read (an utterance's report of hours of speech is a few MB)."""

VOICE_TIMEOUT_S = 300.0
"""How long a ``/say`` with a voice may take to answer (the service aligns it first)."""

FINAL_STATES = frozenset({"done", "stopped", "failed", "cancelled"})
"""States an utterance does not leave."""


class ServiceError(RuntimeError):
    """The service refused a request: ``status`` and its JSON error ``body``."""

    def __init__(self, status: int, body: dict[str, Any]) -> None:
        super().__init__(f"{status}: {body.get('error', body)}")
        self.status = status
        self.body = body


class ServiceUnreachable(ConnectionError):
    """Nothing answers at the URL."""


class NotAService(ServiceUnreachable):
    """Something answers at the URL, but not as ``talkinghead serve`` does."""


def _not_a_service(url: str, what: str) -> NotAService:
    return NotAService(
        f"{url} does not answer as talkinghead serve does ({what}); check the URL and its "
        "port (serve prints its URL as its first line)"
    )


def _json_object(url: str, raw: bytes) -> dict[str, Any]:
    """The JSON object of a 2xx answer; :class:`NotAService` for anything else."""
    try:
        value = json.loads(raw or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
        raise _not_a_service(url, f"its answer is not JSON: {raw[:40]!r}") from None
    if not isinstance(value, dict):
        raise _not_a_service(url, f"its answer is a JSON {type(value).__name__}, not an object")
    return value


def voice_form(
    fields: dict[str, Any], wav: bytes, filename: str = "speech.wav"
) -> tuple[bytes, str]:
    """A ``/say`` ``multipart/form-data`` body: the WAV file's bytes ``wav`` as the file part
    ``speech``, ``fields`` (text, lang, ...) as the JSON part ``json``; the body and its
    Content-Type."""
    boundary = "talkinghead-" + os.urandom(12).hex()
    while boundary.encode() in wav:  # 96 random bits: only to be sure
        boundary += os.urandom(4).hex()
    filename = "".join(c for c in filename if c not in '"\\\r\n') or "speech.wav"
    out = [
        f'--{boundary}\r\nContent-Disposition: form-data; name="json"\r\n'
        "Content-Type: application/json\r\n\r\n".encode(),
        json.dumps(fields).encode("utf-8"),
        f'\r\n--{boundary}\r\nContent-Disposition: form-data; name="speech"; '
        f'filename="{filename}"\r\nContent-Type: audio/wav\r\n\r\n'.encode(),
        wav,
        f"\r\n--{boundary}--\r\n".encode(),
    ]
    return b"".join(out), f"multipart/form-data; boundary={boundary}"


def request(
    url: str,
    method: str,
    path: str,
    body: dict[str, Any] | None = None,
    *,
    token: str | None = None,
    timeout: float = 10.0,
    form: tuple[bytes, str] | None = None,
) -> dict[str, Any]:
    """One JSON request (or, with ``form``, a body and its Content-Type); the decoded answer
    (raises :class:`ServiceError` for 4xx/5xx)."""
    token = token or os.environ.get("TALKINGHEAD_TOKEN")
    headers = {"Accept": "application/json"}
    data = None
    if body is not None:
        data = json.dumps(body).encode("utf-8")
        headers["Content-Type"] = "application/json"
    elif form is not None:
        data, headers["Content-Type"] = form
    if token:
        headers["Authorization"] = f"Bearer {token}"
    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(
            f"{url!r} is not the URL of a service; give it as serve prints it, e.g. "
            "http://127.0.0.1:8765"
        )
    req = urllib.request.Request(url.rstrip("/") + path, data, headers, method=method)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as response:
            raw = response.read(MAX_ANSWER_BYTES + 1)
    except urllib.error.HTTPError as exc:
        try:
            payload = json.loads(exc.read() or b"{}")
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError, OSError):
            payload = {"error": exc.reason}
        if not isinstance(payload, dict):
            payload = {"error": exc.reason}
        raise ServiceError(exc.code, payload) from None
    except http.client.HTTPException as exc:  # an SSH banner; an answer broken off
        line = exc.args[0] if exc.args and isinstance(exc.args[0], str) else type(exc).__name__
        raise _not_a_service(url, f"not an HTTP answer: {line.strip()[:60]!r}") from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise ServiceUnreachable(
            f"cannot reach {url} ({reason}); start it with: talkinghead serve"
        ) from None
    if len(raw) > MAX_ANSWER_BYTES:
        raise _not_a_service(url, f"its answer is over {MAX_ANSWER_BYTES} bytes")
    return _json_object(url, raw)


def say(
    url: str,
    text: str | None = None,
    *,
    lang: str = "cs",
    model: str | None = None,
    trajectory: str | None = None,
    plan: bool | None = None,
    speech: bytes | None = None,
    token: str | None = None,
    wait: bool = True,
    timeout: float = 300.0,
    on_poll: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Queue ``text`` (or a ``trajectory`` CSV text); with ``wait`` return its final report.

    ``plan`` asks for planned goals (True) or the limiter alone (False); ``None`` leaves it
    to the service's ``--plan``. ``speech`` (a WAV file's bytes) is a recorded voice saying
    ``text``, sent as a multipart upload (:func:`voice_form`) and aligned by the service
    before it answers. ``on_poll`` sees each report while it is waited for."""
    if trajectory is not None:
        body: dict[str, Any] = {"trajectory": trajectory}
    else:
        body = {"text": text, "lang": lang}
        if model is not None:
            body["model"] = model
    if plan is not None:
        body["plan"] = plan
    if speech is None:
        job = request(url, "POST", "/say", body, token=token)
    else:  # the service aligns the voice before its 202: about a third of its length
        job = request(
            url, "POST", "/say", token=token, timeout=VOICE_TIMEOUT_S, form=voice_form(body, speech)
        )
    job_id = job.get("id")
    if not isinstance(job_id, str) or not job_id:
        raise _not_a_service(url, f"POST /say answered without an utterance id: {job!r:.60}")
    if not wait:
        return job
    return wait_for(url, job_id, token=token, timeout=timeout, on_poll=on_poll)


def wait_for(
    url: str,
    job_id: str,
    *,
    token: str | None = None,
    timeout: float = 300.0,
    poll: float = 0.1,
    on_poll: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Poll ``/utterances/{id}`` until it is done, stopped, failed or cancelled (each report
    seen goes to ``on_poll``); ``TimeoutError`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        report = request(url, "GET", f"/utterances/{job_id}", token=token)
        if on_poll is not None:
            on_poll(report)
        if report.get("state") in FINAL_STATES:
            return report
        if time.monotonic() > deadline:
            raise TimeoutError(f"utterance {job_id} still {report.get('state')} after {timeout} s")
        time.sleep(poll)


def stop(url: str, *, token: str | None = None) -> dict[str, Any]:
    """Barge-in: ``{"stopped": id or None, "cleared": [ids]}``."""
    return request(url, "POST", "/stop", {}, token=token)


def status(url: str, *, token: str | None = None) -> dict[str, Any]:
    """``GET /status``."""
    return request(url, "GET", "/status", token=token)
