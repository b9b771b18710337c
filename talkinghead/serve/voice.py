"""``POST /say`` bodies that carry a recorded voice: base64 in JSON, or a multipart upload.

``{"speech": "<base64 WAV>", "text": "...", ...}`` (a ``data:audio/wav;base64,`` prefix is
taken too), or ``multipart/form-data`` with the WAV as the part ``speech`` beside a part
``json`` (the other fields as a JSON object) or the parts ``text``, ``lang``, ``model`` and
``plan`` (``true``/``false``). The voice is checked and aligned to its text here, in the body
parser's worker process (:mod:`talkinghead.serve.parsing`), exactly as ``say --speech``
does it (:func:`talkinghead.stages.speech.load_voice`), so everything wrong with it is a 4xx
before the 202: not a WAV, empty (400), over :data:`~talkinghead.serve.requests.MAX_SPEECH_BYTES`
or :data:`~talkinghead.serve.requests.MAX_VOICE_S` (413), no speech in it or a text it does
not say (422, the latter with its ``match_score``). A body without a voice goes on to
:func:`~talkinghead.serve.requests.say_request` as before.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import tempfile
from collections.abc import Collection
from email.message import Message
from pathlib import Path
from typing import Any

from talkinghead.serve.requests import (
    MAX_BODY_BYTES,
    MAX_SAY_BODY_BYTES,
    MAX_SPEECH_BYTES,
    MAX_VOICE_S,
    RequestError,
    SayRequest,
    check_body_size,
    parse_json_body,
    say_request,
)

LABEL = "field 'speech'"
"""How messages name the voice (the CLI says ``--speech PATH``)."""

FORM_FIELDS = ("speech", "json", "text", "lang", "model", "plan")
"""The parts a multipart ``/say`` may have."""


def parse_voice_body(
    body: bytes, content_type: str, *, languages: Collection[str], models: Collection[str]
) -> SayRequest:
    """The ``/say`` body as a validated request (see the module docstring)."""
    check_body_size(body, MAX_SAY_BODY_BYTES)
    if _media_type(content_type) == "multipart/form-data":
        data, wav, filename = _form(body, content_type)
    else:
        data = parse_json_body(body, MAX_SAY_BODY_BYTES)
        if "speech" not in data:  # only a voice may make a body this big
            check_body_size(body)
            return say_request(data, languages=lambda: languages, models=models)
        wav, filename = _base64(data.pop("speech")), None
    return voice_request(wav, data, languages=languages, models=models, filename=filename)


def _media_type(content_type: str) -> str:
    return content_type.split(";")[0].strip().lower()


def _base64(value: Any) -> bytes:
    if not isinstance(value, str):
        raise RequestError(
            400,
            f"{LABEL} must be a base64 string of a WAV file, got {type(value).__name__}",
            "speech",
        )
    if value.startswith("data:") and "," in value[:100]:  # a data: URL, as browsers make them
        value = value.split(",", 1)[1]
    try:
        return base64.b64decode("".join(value.split()), validate=True)
    except (binascii.Error, ValueError) as exc:
        raise RequestError(
            400,
            f"{LABEL} is not valid base64 ({exc}); send the WAV file's bytes in base64",
            "speech",
        ) from None


def voice_request(
    wav: bytes,
    data: dict[str, Any],
    *,
    languages: Collection[str],
    models: Collection[str],
    filename: str | None = None,
) -> SayRequest:
    """The request of ``data`` (``text`` and its options) with the voice ``wav`` (a WAV
    file's bytes) aligned to its text; a :class:`RequestError` for anything wrong."""
    if "trajectory" in data:
        raise RequestError(400, "'speech' goes with 'text', not 'trajectory'", "trajectory")
    if "stream" in data or "final" in data:
        raise RequestError(
            400,
            "'stream' takes 'text', not 'speech': send the speech in a /say of its own",
            "speech",
        )
    if data.get("text") is None:
        raise RequestError(
            400, f"{LABEL} needs 'text': what the recording says (in 'lang')", "text"
        )
    if len(wav) > MAX_SPEECH_BYTES:
        raise RequestError(
            413,
            f"{LABEL} is {len(wav)} bytes; the limit is {MAX_SPEECH_BYTES} (MAX_SPEECH_BYTES): "
            "send a shorter recording, or mono / 16 kHz",
            "speech",
        )
    if not wav:
        raise RequestError(400, f"{LABEL} is empty (0 bytes); send a WAV recording", "speech")
    request = say_request(data, languages=lambda: languages, models=models)
    assert request.text is not None
    with tempfile.TemporaryDirectory(prefix="talkinghead-voice-") as folder:
        path = Path(folder) / "speech.wav"
        path.write_bytes(wav)
        voice = _aligned(path, request.text, request.language)
    source = Path(filename) if filename else Path("(base64 in the request)")
    return dataclasses.replace(request, voice=dataclasses.replace(voice, path=source))


def _aligned(path: Path, text: str, language: str) -> Any:
    """``path`` checked (400 not a WAV, 413 too long) and aligned to ``text`` (422)."""
    from synthesis.align.match import MATCH_Z_MIN
    from synthesis.frontend.base import FrontendError
    from synthesis.frontend.wav import wav_info
    from talkinghead.stages.speech import VoiceMismatch, load_voice

    try:
        info = wav_info(path)
    except FrontendError as exc:
        raise RequestError(400, str(exc).replace(str(path), LABEL), "speech") from None
    if info.seconds > MAX_VOICE_S:
        raise RequestError(
            413,
            f"{LABEL} lasts {info.seconds:.1f} s; the limit is {MAX_VOICE_S:g} s "
            "(MAX_VOICE_S): cut it into several requests (at pauses)",
            "speech",
        )
    try:
        return load_voice(
            path, text, language, label=LABEL, max_seconds=MAX_VOICE_S, limit="MAX_VOICE_S"
        )
    except VoiceMismatch as exc:
        details = {"match_score": round(exc.match, 3), "match_threshold": MATCH_Z_MIN}
        raise RequestError(422, str(exc), "text", details) from None
    except ValueError as exc:  # a WAV with no speech in it, or none the aligner can use
        raise RequestError(422, str(exc), "speech") from None


def _form(body: bytes, content_type: str) -> tuple[dict[str, Any], bytes, str | None]:
    """A multipart body's fields, the ``speech`` part's bytes and its file name."""
    parts = split_multipart(body, content_type)
    unknown = sorted(set(parts) - set(FORM_FIELDS))
    if unknown:
        raise RequestError(
            400, f"unknown part '{unknown[0]}'; use {', '.join(FORM_FIELDS)}", unknown[0]
        )
    if "speech" not in parts:
        raise RequestError(400, "a multipart /say needs the part 'speech' (the WAV file)", "speech")
    wav, filename = parts.pop("speech")
    if filename is None:  # a form's text field: what a cross-site form could fill in
        raise RequestError(
            400, "the part 'speech' must be a file (curl -F speech=@voice.wav)", "speech"
        )
    data: dict[str, Any] = {}
    if "json" in parts:
        raw, _ = parts.pop("json")
        data = parse_json_body(raw, MAX_BODY_BYTES)
        if "speech" in data:
            raise RequestError(400, "give the voice once: the part 'speech', not in 'json'")
    for name, (raw, _) in parts.items():
        if name in data:
            raise RequestError(400, f"'{name}' is given twice: in 'json' and as a part", name)
        data[name] = _text_part(name, raw)
    return data, wav, filename


def _text_part(name: str, raw: bytes) -> Any:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RequestError(400, f"part '{name}' is not UTF-8 text", name) from None
    if name != "plan":
        return text
    if text.strip().lower() not in ("true", "false"):
        raise RequestError(400, f"part 'plan' must be true or false, got {text!r}", "plan")
    return text.strip().lower() == "true"


def split_multipart(body: bytes, content_type: str) -> dict[str, tuple[bytes, str | None]]:
    """The parts of a ``multipart/form-data`` body (RFC 7578): name -> (bytes, file name).

    Split on the boundary by hand, not by :mod:`email`'s parser, which may rewrite line ends
    in a binary part; the headers only are read with :class:`email.message.Message`. What
    ``say --server --speech`` sends is :func:`talkinghead.client.voice_form`."""
    header = Message()
    header["content-type"] = content_type
    boundary = header.get_param("boundary")
    if not isinstance(boundary, str) or not boundary:
        raise RequestError(400, "Content-Type multipart/form-data without a boundary")
    delimiter = b"\r\n--" + boundary.encode("latin-1")
    chunks = (b"\r\n" + body).split(delimiter)
    if len(chunks) < 2 or not chunks[-1].startswith(b"--"):
        raise RequestError(400, "the multipart body ends before its closing boundary")
    parts: dict[str, tuple[bytes, str | None]] = {}
    for chunk in chunks[1:-1]:
        head, sep, content = chunk.partition(b"\r\n\r\n")
        if not sep:
            raise RequestError(400, "a multipart part has no blank line after its headers")
        disposition = Message()
        for line in head.decode("latin-1").split("\r\n")[1:]:
            key, _, value = line.partition(":")
            if key.strip().lower() == "content-disposition":
                disposition["content-disposition"] = value.strip()
        name = disposition.get_param("name", header="content-disposition")
        if not isinstance(name, str) or not name:
            raise RequestError(400, "a multipart part has no Content-Disposition name")
        if name in parts:
            raise RequestError(400, f"the part '{name}' is given twice", name)
        filename = disposition.get_filename()
        parts[name] = (content, filename)
    return parts
