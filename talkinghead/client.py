"""A small client of ``talkinghead serve`` for programs (standard library only).

    from talkinghead.client import say, stop, status
    report = say("http://127.0.0.1:8765", "Dobrý den.")     # waits for the end; the report
    job = say(url, "Ahoj.", wait=False)                       # {"id": ..., "state": "queued"}
    stop(url)                                                 # barge-in
    status(url)["state"]                                      # "idle" | "speaking" | ...

A token (a non-local service) comes from ``token=`` or ``$TALKINGHEAD_TOKEN``. A refused
request raises :class:`ServiceError` with the service's status and message; a service that
cannot be reached raises :class:`ServiceUnreachable`.
"""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.request
from typing import Any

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


def request(
    url: str,
    method: str,
    path: str,
    body: dict[str, Any] | None = None,
    *,
    token: str | None = None,
    timeout: float = 10.0,
) -> dict[str, Any]:
    """One JSON request; the decoded answer (raises :class:`ServiceError` for 4xx/5xx)."""
    token = token or os.environ.get("TALKINGHEAD_TOKEN")
    headers = {"Accept": "application/json"}
    data = None
    if body is not None:
        data = json.dumps(body).encode("utf-8")
        headers["Content-Type"] = "application/json"
    if token:
        headers["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(url.rstrip("/") + path, data, headers, method=method)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as response:
            return dict(json.loads(response.read() or b"{}"))
    except urllib.error.HTTPError as exc:
        try:
            payload = json.loads(exc.read() or b"{}")
        except json.JSONDecodeError:
            payload = {"error": exc.reason}
        raise ServiceError(exc.code, payload if isinstance(payload, dict) else {}) from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise ServiceUnreachable(
            f"cannot reach {url} ({reason}); start it with: talkinghead serve"
        ) from None


def say(
    url: str,
    text: str | None = None,
    *,
    lang: str = "cs",
    model: str | None = None,
    trajectory: str | None = None,
    plan: bool | None = None,
    token: str | None = None,
    wait: bool = True,
    timeout: float = 300.0,
) -> dict[str, Any]:
    """Queue ``text`` (or a ``trajectory`` CSV text); with ``wait`` return its final report.

    ``plan`` asks for planned goals (True) or the limiter alone (False); ``None`` leaves it
    to the service's ``--plan``."""
    if trajectory is not None:
        body: dict[str, Any] = {"trajectory": trajectory}
    else:
        body = {"text": text, "lang": lang}
        if model is not None:
            body["model"] = model
    if plan is not None:
        body["plan"] = plan
    job = request(url, "POST", "/say", body, token=token)
    if not wait:
        return job
    return wait_for(url, str(job["id"]), token=token, timeout=timeout)


def wait_for(
    url: str, job_id: str, *, token: str | None = None, timeout: float = 300.0, poll: float = 0.1
) -> dict[str, Any]:
    """Poll ``/utterances/{id}`` until it is done, stopped, failed or cancelled."""
    deadline = time.monotonic() + timeout
    while True:
        report = request(url, "GET", f"/utterances/{job_id}", token=token)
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
