"""The ASGI layers every request of the live service passes, outermost first.

- :class:`AccessLog`: one log line per request (method, path, status, milliseconds; never
  the query string, which may hold the token); a client that leaves while sending its body is
  one line too, not a traceback; a request still running at the shutdown deadline is answered
  503 and logged, so the shutdown goes on without it.
- :class:`Guard`: the token, the ``Host`` and the ``Origin`` checks. A ``Host`` is local only
  when it is a literal loopback address or exactly ``localhost`` (a name that merely starts
  like one, ``127.0.0.1.evil.example``, is what a DNS-rebinding page sends). Any ``Origin``
  must name the ``Host`` the request went to, on a non-local bind too.
- :class:`BodyLimit`: a ``Content-Length`` over the limit is refused (413) before a byte of
  the body is read; a body without one is counted as it streams and refused the moment it
  passes the limit; the whole body must arrive within a deadline (408). Both answers close
  the connection, so the rest of the body is never read.

Every answer these give is JSON ``{"error": ..., "field": null}`` (:class:`JSONResponse`).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import logging
import re
import time
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

from starlette.requests import ClientDisconnect
from starlette.responses import JSONResponse as StarletteJSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

access_log = logging.getLogger("talkinghead.serve.access")

COOKIE = "talkinghead_token"

_HOST = re.compile(r"(\[[0-9A-Fa-f:.]+\]|[^\[\]:@/\s]+)(?::(\d{1,5}))?")


class JSONResponse(StarletteJSONResponse):
    """Starlette's JSON answer that never fails to encode: a lone surrogate (a client's
    ``"\\ud800"`` echoed in a message, a report's text) is written as its JSON escape."""

    def render(self, content: Any) -> bytes:
        """UTF-8 JSON; ASCII with escapes where the content is not valid Unicode."""
        text = json.dumps(content, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
        try:
            return text.encode("utf-8")
        except UnicodeEncodeError:
            return json.dumps(content, allow_nan=False, separators=(",", ":")).encode("ascii")


def error_response(
    status: int, message: str, field: str | None = None, *, close: bool = False
) -> JSONResponse:
    """The service's error body ``{"error", "field"}``; ``close``: end the connection after
    it (a body was left unread)."""
    response = JSONResponse({"error": message, "field": field}, status_code=status)
    if close:
        response.headers["Connection"] = "close"
    return response


def host_name(host: str) -> str | None:
    """The name part of a ``Host`` header (``[::1]:80`` -> ``::1``), or None if malformed."""
    match = _HOST.fullmatch(host.strip())
    if match is None:
        return None
    return match.group(1).strip("[]").lower()


def is_local(host: str) -> bool:
    """True for a literal loopback address (``127.0.0.0/8``, ``::1``) or exactly
    ``localhost``; a name that only starts like one is not."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}


def _request_line(scope: Scope) -> str:
    method = "WS" if scope["type"] == "websocket" else scope.get("method", "?")
    return f"{method} {scope.get('path', '?')}"


class AccessLog:
    """ASGI middleware: one line per request on ``talkinghead.serve.access`` (INFO; WARNING
    for a 5xx): ``CLIENT METHOD PATH STATUS TIME``."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status: list[int] = []

        async def watched(message: Message) -> None:
            kind = message["type"]
            if kind in ("http.response.start", "websocket.http.response.start"):
                status.append(int(message["status"]))
            elif kind == "websocket.accept":
                status.append(101)
            await send(message)

        note = ""
        try:
            await self.app(scope, receive, watched)
        except ClientDisconnect:
            note = "the client went away while sending its body"
        except asyncio.CancelledError:
            # The shutdown deadline passed with this request still running (a client holding
            # its body open): answer it if nothing was sent yet, and let the shutdown go on.
            note = "cut short by the shutdown"
            if scope["type"] == "http" and not status:
                with contextlib.suppress(Exception):
                    await error_response(503, "the service is shutting down", close=True)(
                        scope, receive, watched
                    )
        except Exception:
            if not status:
                status.append(500)
            raise
        finally:
            code = status[0] if status else None
            ms = (time.perf_counter() - start) * 1e3
            client = scope.get("client")
            who = f"{client[0]}:{client[1]}" if client else "-"
            line = f"{who} {_request_line(scope)} {code if code else '-'} {ms:.1f} ms"
            level = logging.WARNING if (code or 0) >= 500 else logging.INFO
            access_log.log(level, "%s%s", line, f" ({note})" if note else "")


class Guard:
    """ASGI middleware: the token, the Host and Origin checks (see the module docstring)."""

    def __init__(self, app: ASGIApp, *, token: str | None, local: bool) -> None:
        self.app = app
        self.token = token
        self.local = local

    def _token_of(self, scope: Scope) -> tuple[str | None, bool]:
        headers = _headers(scope)
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip(), False
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        if "token" in query:
            return query["token"][0], True
        cookie: SimpleCookie = SimpleCookie()
        with contextlib.suppress(Exception):
            cookie.load(headers.get("cookie", ""))
        if COOKIE in cookie:
            return cookie[COOKIE].value, False
        return None, False

    def _refusal(self, scope: Scope) -> tuple[int, str] | None:
        headers = _headers(scope)
        host = headers.get("host", "")
        name = host_name(host)
        if name is None:
            return 400, f"Host {host!r} is not a host name; send Host: 127.0.0.1:PORT"
        if self.local and not is_local(name):
            return 400, f"Host {host!r} is not this machine; use http://127.0.0.1:PORT"
        origin = headers.get("origin")
        if origin is not None and _netloc(origin) != host.strip().lower():
            return 403, f"requests from the page at {origin!r} are refused"
        if self.token is not None:
            given, _ = self._token_of(scope)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                return 401, (
                    "missing or wrong token; send 'Authorization: Bearer TOKEN' or add "
                    "?token=TOKEN (serve --token-file or TALKINGHEAD_TOKEN)"
                )
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self._refusal(scope)
        if refusal is not None:
            status, message = refusal
            await self._refuse(scope, receive, send, status, message)
            return
        given, from_query = self._token_of(scope) if self.token else (None, False)
        if not (from_query and scope["type"] == "http"):
            await self.app(scope, receive, send)
            return

        async def with_cookie(message: Message) -> None:
            if message["type"] == "http.response.start":
                value = f"{COOKIE}={given}; HttpOnly; SameSite=Strict; Path=/"
                message.setdefault("headers", []).append((b"set-cookie", value.encode()))
            await send(message)

        await self.app(scope, receive, with_cookie)

    @staticmethod
    async def _refuse(
        scope: Scope, receive: Receive, send: Send, status: int, message: str
    ) -> None:
        response = error_response(status, message)
        if status == 401:
            response.headers["WWW-Authenticate"] = "Bearer"
        if scope["type"] == "http":
            await response(scope, receive, send)
            return
        # A WebSocket handshake: answer with the HTTP status where the server allows it.
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await send(
                {
                    "type": "websocket.http.response.start",
                    "status": status,
                    "headers": response.raw_headers,
                }
            )
            await send({"type": "websocket.http.response.body", "body": response.body})
        else:
            await send({"type": "websocket.close", "code": 1008})


def _netloc(origin: str) -> str:
    try:
        return urlsplit(origin.strip()).netloc.lower()
    except ValueError:
        return ""


class BodyTooLarge(Exception):
    """The body passed the limit while it streamed in."""


class BodyTimeout(Exception):
    """The body did not arrive within the deadline."""


class BodyLimit:
    """ASGI middleware: bodies bounded in size (``max_bytes``, or ``paths``' own limit for
    a path) and time (``timeout_s``)."""

    def __init__(
        self,
        app: ASGIApp,
        *,
        max_bytes: int,
        timeout_s: float,
        paths: dict[str, int] | None = None,
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.timeout_s = timeout_s
        self.paths = dict(paths or {})

    def _too_large(self, size: str, limit: int) -> JSONResponse:
        return error_response(413, f"body is {size}; the limit is {limit} bytes", close=True)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.paths.get(scope.get("path", ""), self.max_bytes)
        length = _headers(scope).get("content-length")
        if length is not None and length.strip().isdigit() and int(length) > limit:
            too_large = self._too_large(f"{int(length)} bytes (Content-Length)", limit)
            await too_large(scope, receive, send)
            return
        deadline = asyncio.get_running_loop().time() + self.timeout_s
        body = _BoundedBody(receive, limit, deadline)
        watched = _StartWatch(send)
        try:
            await self.app(scope, body, watched)
        except BodyTooLarge:
            if not watched.started:
                await self._too_large(f"over {limit} bytes so far", limit)(scope, receive, send)
        except BodyTimeout:
            if not watched.started:
                await error_response(
                    408,
                    f"the body took over {self.timeout_s:g} s to arrive ({body.got} bytes); "
                    "send it whole",
                    close=True,
                )(scope, receive, send)


class _BoundedBody:
    """An ASGI ``receive`` that raises :class:`BodyTooLarge` past ``max_bytes`` and
    :class:`BodyTimeout` past ``deadline`` (on the event loop's clock) until the body is in."""

    def __init__(self, receive: Receive, max_bytes: int, deadline: float) -> None:
        self._receive = receive
        self.max_bytes = max_bytes
        self.deadline = deadline
        self.got = 0
        self.done = False

    async def __call__(self) -> Message:
        if self.done:  # the body is in: later reads wait for the disconnect, unbounded
            return await self._receive()
        remaining = self.deadline - asyncio.get_running_loop().time()
        try:
            async with asyncio.timeout(max(remaining, 0.0)):
                message = await self._receive()
        except TimeoutError:
            raise BodyTimeout from None
        if message["type"] == "http.request":
            self.got += len(message.get("body", b""))
            if self.got > self.max_bytes:
                raise BodyTooLarge
            self.done = not message.get("more_body", False)
        return message


class _StartWatch:
    """An ASGI ``send`` that notes whether the response has started (then no error answer
    can replace it)."""

    def __init__(self, send: Send) -> None:
        self._send = send
        self.started = False

    async def __call__(self, message: Message) -> None:
        if message["type"] == "http.response.start":
            self.started = True
        await self._send(message)
