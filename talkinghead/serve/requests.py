"""The body of ``POST /say``, validated before anything is queued.

A request is ``{"text": "...", "lang": "cs", "model": "..."}`` or ``{"trajectory": "<CSV>"}``,
or a recorded voice and its text: ``{"speech": "<base64 WAV>", "text": "...", "lang": ...}``,
or the same as ``multipart/form-data`` with the WAV as the file part ``speech`` beside a
``json`` part holding the other fields (or the fields ``text``, ``lang``, ``model``, ``plan``
as parts of their own; :mod:`talkinghead.serve.voice`). Any of them with an optional
``"plan": true|false`` (plan the goals within the servos' limits, as ``say --plan``;
default: the service's ``--plan``).
A streamed text is ``{"text": "...", "stream": ID, "final": false}``: the first request with
a new ``stream`` ID opens an utterance, later ones append to it, ``"final": true`` closes it
(:mod:`talkinghead.serve.stream`); its ``text`` is checked as it comes (a piece may be a few
words, or empty with ``final``), not with ``trajectory`` or ``speech``.
Every problem is a :class:`RequestError` with the HTTP status and one line naming the field
and the fix; nothing reaches the head until the request is whole.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from synthesis.types import PARAMETERS, Trajectory
from talkinghead.stages.producer import speakable
from talkinghead.validate import check_text, unplayable_columns

if TYPE_CHECKING:
    from talkinghead.stages.speech import Voice

MAX_TEXT_CHARS = 1000
"""Longest text one request may carry (about a minute of speech)."""

MAX_TRAJECTORY_S = 120.0
"""Longest trajectory one request may carry, in seconds."""

MAX_SPEECH_S = MAX_TRAJECTORY_S
"""Longest a text may take to say, by :attr:`talkinghead.validate.Reading.spoken_s` (an
estimate from espeak-ng's transcription, made before the 202)."""

MAX_BODY_BYTES = 1 << 20
"""Largest request body the service reads (but ``/say``'s, which may carry a voice)."""

MAX_SPEECH_BYTES = 16 << 20
"""Largest recorded voice (the WAV file's bytes) one request may carry: 16 MiB is 87 s of
48 kHz 16-bit stereo, or :data:`MAX_VOICE_S` of 16 kHz mono and more."""

MAX_VOICE_S = MAX_TRAJECTORY_S
"""Longest recorded voice one request may carry, in seconds. It is aligned whole before the
202, so the caller waits: 0.6 to 0.8 of its length on two busy cores
(``benchmarks/bench_serve_speech.py``), some 90 s for the longest."""

MAX_SAY_BODY_BYTES = 4 * (MAX_SPEECH_BYTES // 3 + 1) + MAX_BODY_BYTES
"""Largest ``/say`` body: a voice in base64 beside a text (bodies without a voice are still
refused past :data:`MAX_BODY_BYTES`)."""

FIELDS: tuple[str, ...] = (
    "text",
    "lang",
    "model",
    "trajectory",
    "plan",
    "speech",
    "stream",
    "final",
)

STREAM_ID = re.compile(r"[A-Za-z0-9_.:-]{1,64}")
"""What a ``stream`` ID may be: 1 to 64 letters, digits and ``_ . : -``."""


class RequestError(ValueError):
    """A refused request: ``status`` (4xx) and a message naming the input and the fix."""

    def __init__(
        self,
        status: int,
        message: str,
        field: str | None = None,
        details: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.field = field
        self.details = dict(details or {})

    def as_json(self) -> dict[str, Any]:
        """The error body: ``{"error": message, "field": name or null}`` and the
        ``details`` (a voice's ``match_score`` and ``match_threshold``)."""
        return {"error": str(self), "field": self.field, **self.details}

    def __reduce__(self) -> tuple[Any, ...]:
        # Whole across a process boundary (the body parser's worker process).
        return (RequestError, (self.status, str(self), self.field, self.details))


@dataclass(frozen=True)
class SayRequest:
    """One validated utterance request (``text`` xor ``trajectory``)."""

    text: str | None = None
    language: str = "cs"
    model: str | None = None
    trajectory: Trajectory | None = None
    plan: bool | None = None  # None: the service's default (serve --plan)
    voice: Voice | None = None  # a recorded voice saying ``text``, aligned to it
    stream: str | None = None  # a streamed utterance's ID: ``text`` is a piece of it
    final: bool = False  # the stream's last piece
    given: tuple[str, ...] = ()  # which of lang, model, plan a streamed piece named


def check_body_size(body: bytes, limit: int = MAX_BODY_BYTES) -> None:
    """A :class:`RequestError` (413) for a body over ``limit`` bytes, naming the limit."""
    if len(body) > limit:
        raise RequestError(413, f"body is {len(body)} bytes; the limit is {limit}")


def parse_json_body(body: bytes, limit: int = MAX_BODY_BYTES) -> dict[str, Any]:
    """The body as a JSON object, or a :class:`RequestError` (400; 413 past ``limit``)."""
    check_body_size(body, limit)
    if not body.strip():
        return {}
    try:
        data = json.loads(body)
    except RecursionError:
        raise RequestError(
            400, "body is JSON nested too deep to read; send a flat JSON object"
        ) from None
    except ValueError as exc:  # bad JSON, not UTF-8, or an integer of over 4300 digits
        raise RequestError(400, f"body is not valid JSON ({exc}); send a JSON object") from None
    if not isinstance(data, dict):
        raise RequestError(400, f"body must be a JSON object, got {type(data).__name__}")
    return data


def parse_say(
    body: bytes,
    languages: Collection[str],
    models: Collection[str],
    content_type: str = "application/json",
) -> SayRequest:
    """The ``/say`` body (JSON, or ``multipart/form-data`` as ``content_type`` says) as a
    validated request, a voice in it aligned to its text; a plain function of picklable
    arguments, so a worker process can run it."""
    from talkinghead.serve.voice import parse_voice_body

    return parse_voice_body(body, content_type, languages=languages, models=models)


def _string(data: Mapping[str, Any], key: str) -> str | None:
    value = data.get(key)
    if value is not None and not isinstance(value, str):
        raise RequestError(400, f"field '{key}' must be a string, got {type(value).__name__}", key)
    return value


def say_request(
    data: Mapping[str, Any],
    *,
    languages: Callable[[], Collection[str]],
    models: Collection[str],
) -> SayRequest:
    """Validate a ``/say`` body against the known ``languages`` and ``models``."""
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise RequestError(
            400, f"unknown field '{unknown[0]}'; use {', '.join(FIELDS)}", unknown[0]
        )
    plan = _flag(data, "plan")
    if "stream" in data or "final" in data:
        return _stream_request(data, languages=languages, models=models, plan=plan)
    text = _string(data, "text")
    csv_text = _string(data, "trajectory")
    if (text is None) == (csv_text is None):
        raise RequestError(400, "give either 'text' or 'trajectory', not both or neither", "text")
    if csv_text is not None:
        extra = [k for k in ("lang", "model") if k in data]
        if extra:
            raise RequestError(400, f"'{extra[0]}' goes with 'text', not 'trajectory'", extra[0])
        return SayRequest(trajectory=_trajectory(csv_text), plan=plan)
    assert text is not None
    if len(text) > MAX_TEXT_CHARS:
        raise RequestError(
            413,
            f"field 'text' has {len(text)} characters; the limit is {MAX_TEXT_CHARS}: "
            "split it into several requests",
            "text",
        )
    lang, model = _voice_fields(data, languages, models)
    try:  # the rule of ``say``: what it refuses with exit 2 is a 400 here, before the 202
        reading = check_text(text, "field 'text'", lang)
    except ValueError as exc:
        raise RequestError(400, str(exc), "text") from None
    assert reading is not None
    if reading.spoken_s > MAX_SPEECH_S:
        raise RequestError(
            413,
            f"field 'text' takes about {reading.spoken_s:.0f} s to say; the limit is "
            f"{MAX_SPEECH_S:.0f} s: split it into several requests",
            "text",
        )
    return SayRequest(text=text, language=lang, model=model, plan=plan)


def _flag(data: Mapping[str, Any], key: str) -> bool | None:
    value = data.get(key)
    if value is not None and not isinstance(value, bool):
        raise RequestError(
            400, f"field '{key}' must be true or false, got {json.dumps(value)}", key
        )
    return value


def _voice_fields(
    data: Mapping[str, Any], languages: Callable[[], Collection[str]], models: Collection[str]
) -> tuple[str, str | None]:
    """``lang`` (default cs) and ``model``, checked against what the service has."""
    lang = _string(data, "lang") or "cs"
    known = languages()
    if lang not in known:
        raise RequestError(
            400, f"unknown lang {lang!r}; espeak-ng has e.g. cs, en, de, sk ({len(known)})", "lang"
        )
    model = _string(data, "model")
    if model is not None and model not in models:
        raise RequestError(
            400, f"unknown model {model!r}; this service has {', '.join(sorted(models))}", "model"
        )
    return lang, model


def _stream_request(
    data: Mapping[str, Any],
    *,
    languages: Callable[[], Collection[str]],
    models: Collection[str],
    plan: bool | None,
) -> SayRequest:
    """A piece of a streamed text: ``stream`` (an ID), ``text`` (any string, white space or
    empty too: a writer's token may be a space), ``final``; ``lang``, ``model`` and ``plan``
    are the opening request's (a later piece may repeat them, not change them:
    :attr:`SayRequest.given` names those it gave)."""
    stream = _stream_id(data)
    for other in ("trajectory", "speech"):
        if other in data:
            raise RequestError(
                400,
                f"'stream' takes 'text', not '{other}': send the {other} in a /say of its own",
                other,
            )
    final = bool(_flag(data, "final"))
    lang, model = _voice_fields(data, languages, models)
    text = _stream_text(data, lang)
    given = tuple(k for k in ("lang", "model", "plan") if data.get(k) is not None)
    return SayRequest(
        text=text,
        language=lang,
        model=model,
        plan=plan,
        stream=stream,
        final=final,
        given=given,
    )


def _stream_id(data: Mapping[str, Any]) -> str:
    stream = data.get("stream")
    if stream is None:
        raise RequestError(
            400,
            "field 'final' goes with 'stream': add the stream's ID, e.g. \"stream\": \"a1\"",
            "stream",
        )
    if not isinstance(stream, str) or not STREAM_ID.fullmatch(stream):
        shown = json.dumps(stream)[:40]
        raise RequestError(
            400,
            f"field 'stream' must be an ID of 1 to 64 letters, digits and _ . : -, got {shown}",
            "stream",
        )
    return stream


def _stream_text(data: Mapping[str, Any], lang: str) -> str:
    """A streamed piece's ``text``: within :data:`MAX_TEXT_CHARS`, Unicode, and where it has
    letters or digits, what ``say`` would speak (the rule of :func:`check_text`)."""
    text = _string(data, "text")
    if text is None:
        raise RequestError(
            400,
            'a streamed /say needs \'text\' (the next words; "" with "final": true)',
            "text",
        )
    if len(text) > MAX_TEXT_CHARS:
        raise RequestError(
            413,
            f"field 'text' has {len(text)} characters; the limit is {MAX_TEXT_CHARS}: "
            "send it in smaller pieces",
            "text",
        )
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise RequestError(
            400, "field 'text' holds a lone surrogate, which is not text; send UTF-8 text", "text"
        ) from None
    if speakable(text):  # a piece of punctuation or a space is fine; words are checked
        try:
            check_text(text, "field 'text'", lang)
        except ValueError as exc:
            raise RequestError(400, str(exc), "text") from None
    return text


def _trajectory(csv_text: str) -> Trajectory:
    if len(csv_text.encode("utf-8")) > MAX_BODY_BYTES:
        raise RequestError(413, f"field 'trajectory' is over {MAX_BODY_BYTES} bytes", "trajectory")
    # Any line ends (CR LF, or a lone CR as old Mac exports write); a trailing newline marks
    # the text as CSV text for from_csv, which reads a path otherwise.
    csv_text = csv_text.replace("\r\n", "\n").replace("\r", "\n") + "\n"
    try:
        trajectory = Trajectory.from_csv(csv_text)
    except ValueError as exc:
        raise RequestError(400, f"field 'trajectory': {exc}", "trajectory") from None
    missing = [n for n in PARAMETERS if n not in trajectory.names]
    if missing:
        raise RequestError(
            400,
            f"field 'trajectory' lacks the column {missing[0]!r}; the header must be "
            f"t,{','.join(PARAMETERS)}[,blink,...]",
            "trajectory",
        )
    # The CLI names such columns on stderr and leaves them out; a request has no stderr, so
    # it is refused instead of the column vanishing silently.
    other = unplayable_columns(trajectory.names)
    if other:
        raise RequestError(
            400,
            f"field 'trajectory' has the column {other[0]!r}, which nothing plays; drop it "
            f"(columns: t,{','.join(PARAMETERS)} and optionally blink, gaze_x, ...)",
            "trajectory",
        )
    if trajectory.duration > MAX_TRAJECTORY_S:
        raise RequestError(
            413,
            f"field 'trajectory' lasts {trajectory.duration:.1f} s; the limit is "
            f"{MAX_TRAJECTORY_S:.0f} s",
            "trajectory",
        )
    return trajectory
