"""Streamed text: ``POST /say {"text", "stream": ID, "final"}`` as a dialogue system writes.

The first request with a new ``stream`` ID opens an utterance (202, its job id): a job like
any other ``/say``'s, whose producer reads a :class:`~talkinghead.stages.textsource.TextSource`
instead of a fixed text. Later requests with that ID append to it (202, the same job id);
``"final": true`` closes it; a stream that gets no text for
:data:`~talkinghead.limits.STREAM_IDLE_S` closes itself. Appending to a stream that has
closed (final sent, timed out, stopped) or whose utterance has ended is a 409 naming the ID
and the fix; a stream that would gather more than :data:`~talkinghead.limits.MAX_STREAM_CHARS`
is a 413, and a later piece that names another ``lang``, ``model`` or ``plan`` than the
opening one a 400.

Plain ``POST`` requests rather than a WebSocket: each piece goes through the same checks as
any ``/say`` (auth, Origin and Host, body limits, the field checks of
:mod:`talkinghead.serve.requests`) and gets its own status code, so a refused piece is
refused on its own and a client needs nothing but HTTP.
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from talkinghead.limits import MAX_STREAM_CHARS
from talkinghead.serve.jobs import KEEP_REPORTS, Job
from talkinghead.serve.requests import RequestError, SayRequest
from talkinghead.stages.textsource import TextSource


class Streams:
    """The open streams by ID, and the closed ones (the last :data:`KEEP_REPORTS`), whose
    IDs may not be reused. ``open_job(request, source, received)`` queues a new utterance
    reading ``source``. Thread safe."""

    def __init__(
        self,
        open_job: Callable[[SayRequest, TextSource, float], Job],
        source: Callable[[], TextSource] = TextSource,
    ) -> None:
        self._open_job = open_job
        self._source = source
        self._lock = threading.Lock()
        self._open: dict[str, Job] = {}
        self._closed: OrderedDict[str, Job] = OrderedDict()

    def say(self, request: SayRequest, received: float) -> Job:
        """Open the stream ``request.stream`` (received at ``received``) or append its
        ``text`` to it."""
        sid = request.stream
        text = request.text or ""
        assert sid is not None
        with self._lock:
            self._sweep()
            job = self._open.get(sid)
            if job is None:
                if sid in self._closed:
                    raise _closed(sid, self._closed[sid])
                source = self._source()
                source.append(text, request.final)
                job = self._open_job(request, source, received)  # may refuse (429, 503)
                self._open[sid] = job
            else:
                source = _source_of(job)
                _same_options(sid, job.request, request)
                if source.chars + len(text) > MAX_STREAM_CHARS:
                    raise RequestError(
                        413,
                        f"stream {sid!r} would hold {source.chars + len(text)} characters; "
                        f"the limit is {MAX_STREAM_CHARS} (MAX_STREAM_CHARS): send "
                        '"final": true and open a new stream',
                        "text",
                    )
                try:
                    source.append(text, request.final)
                except RuntimeError:
                    self._retire(sid)
                    raise _closed(sid, job) from None
            if source.closed:
                self._retire(sid)
            return job

    def close_all(self, why: str) -> None:
        """Close every open stream (``why``: e.g. ``shutdown``)."""
        with self._lock:
            for sid in list(self._open):
                _source_of(self._open[sid]).close(why)
                self._retire(sid)

    def _sweep(self) -> None:
        """Retire streams that closed on their own (timeout, stop) or whose job ended."""
        for sid, job in list(self._open.items()):
            if _source_of(job).closed or job.report is not None:
                self._retire(sid)

    def _retire(self, sid: str) -> None:
        job = self._open.pop(sid, None)
        if job is None:
            return
        self._closed[sid] = job
        while len(self._closed) > KEEP_REPORTS:
            self._closed.popitem(last=False)


def _options(request: SayRequest) -> dict[str, Any]:
    return {"lang": request.language, "model": request.model, "plan": request.plan}


def _same_options(sid: str, opening: SayRequest, piece: SayRequest) -> None:
    """A 400 for a later piece that names a ``lang``, ``model`` or ``plan`` other than the
    opening request's (the utterance is already being spoken with those)."""
    first, now = _options(opening), _options(piece)
    for key in piece.given:
        if now[key] != first[key]:
            raise RequestError(
                400,
                f"field '{key}' is {json.dumps(now[key])}, but stream {sid!r} was opened with "
                f"{json.dumps(first[key])}; leave '{key}' out after the first piece or give "
                "the same",
                key,
            )


def _source_of(job: Job) -> TextSource:
    assert job.source is not None
    return job.source


def _closed(sid: str, job: Job) -> RequestError:
    source = _source_of(job)
    why = source.closed_by or f"its utterance {job.state}"
    return RequestError(
        409,
        f"stream {sid!r} is closed ({why}; utterance {job.id}); open a new stream with a new "
        "'stream' ID",
        "stream",
    )


def stream_report(job: Job) -> dict[str, Any] | None:
    """The report's ``stream`` block of a streamed job (``None`` for any other)."""
    source = job.source
    if source is None or job.request.stream is None:
        return None
    return {
        "id": job.request.stream,
        "closed_by": source.closed_by,
        "chunks": source.chunks,
        "chars": source.chars,
        "idle_timeout_s": source.idle_s,
    }
