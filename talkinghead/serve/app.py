"""The HTTP and WebSocket API of the live service (Starlette on uvicorn).

| method | path | what |
|---|---|---|
| POST | ``/say`` | ``{"text", "lang", "model", "plan"}`` or ``{"trajectory", "plan"}`` → 202 |
| POST | ``/stop`` | barge-in → 200 ``{"stopped": id or null, "cleared": [ids]}`` |
| GET | ``/status`` | state, queue, per-servo telemetry, faults, lost servos, clamps |
| GET | ``/utterances/{id}`` | the utterance's report (``say --report`` schema) |
| WS | ``/live`` | one JSON frame per servo frame (and state, fault, utterance events) |
| GET | ``/`` | the browser twin; ``/head.glb`` the head, ``/static/``, ``/three/`` its files |

Every error is JSON ``{"error": "...", "field": ...}`` with a 4xx status naming the input.
With a token (required for a non-local bind) every request must carry it: header
``Authorization: Bearer TOKEN``, query ``?token=TOKEN`` (which also sets a cookie, so the page's
own files and its WebSocket follow), or that cookie; otherwise 401. On a local bind, requests
must name a local ``Host`` and any ``Origin`` must be that host (no DNS rebinding, no other
site's page driving the head); POSTs must be ``application/json`` (no cross-site form posts).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import socket
import threading
from collections.abc import AsyncIterator, Awaitable, Callable
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect

from talkinghead.serve.requests import RequestError, parse_json_body, say_request
from talkinghead.serve.service import NAMES, HeadService

WEB_DIR = Path(__file__).resolve().parents[1] / "web"
"""The browser twin's page and script."""

COOKIE = "talkinghead_token"
LOCAL_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})


def is_local(host: str) -> bool:
    """True for a loopback bind address."""
    return host.strip("[]") in LOCAL_HOSTS or host.startswith("127.")


def default_three_dir() -> Path:
    """Where ``tools/npm_deps.sh`` puts three.js: ``node_modules/three`` at the repository root."""
    return Path(__file__).resolve().parents[2] / "node_modules" / "three"


def _error(status: int, message: str, field: str | None = None) -> JSONResponse:
    return JSONResponse({"error": message, "field": field}, status_code=status)


class Guard:
    """ASGI middleware: the token, the Host and Origin checks (see the module docstring)."""

    def __init__(self, app: ASGIApp, *, token: str | None, local: bool) -> None:
        self.app = app
        self.token = token
        self.local = local

    def _token_of(self, scope: Scope) -> tuple[str | None, bool]:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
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
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if self.local:
            name = urlsplit(f"//{host}").hostname or ""
            if not is_local(name):
                return 400, f"Host {host!r} is not this machine; use http://127.0.0.1:PORT"
            origin = headers.get("origin")
            if origin and urlsplit(origin).netloc != host:
                return 403, f"requests from the page at {origin!r} are refused"
        if self.token is not None:
            given, _ = self._token_of(scope)
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                return 401, (
                    "missing or wrong token; send 'Authorization: Bearer TOKEN' or add "
                    "?token=TOKEN (serve --token or TALKINGHEAD_TOKEN)"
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
        response = _error(status, message)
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


class GltfCache:
    """The head as glTF bytes: a file given on the command line, or exported once on demand."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._data: bytes | None = None
        self._lock = threading.Lock()

    def get(self) -> bytes:
        """The bytes (exporting the default head the first time; a few seconds)."""
        with self._lock:
            if self._data is None:
                if self.path is not None:
                    self._data = self.path.read_bytes()
                else:
                    from face import load_default_head
                    from face.gltf import gltf_bytes

                    self._data = gltf_bytes(load_default_head())
            return self._data


def build_app(
    service: HeadService,
    *,
    token: str | None = None,
    local: bool = True,
    three_dir: Path | None = None,
    gltf: Path | None = None,
    on_startup: Callable[[], Awaitable[None]] | None = None,
) -> Starlette:
    """The Starlette app around a started :class:`HeadService`."""
    three = three_dir or default_three_dir()
    head_glb = GltfCache(gltf)

    async def say(request: Request) -> Response:
        received = service.clock()
        try:
            _json_only(request)
            data = parse_json_body(await request.body())
            req = say_request(data, languages=service.languages, models=service.model_names)
            job = service.say(req, received)
        except RequestError as exc:
            return JSONResponse(exc.as_json(), status_code=exc.status)
        return JSONResponse({"id": job.id, "state": job.state}, status_code=202)

    async def stop(request: Request) -> Response:
        received = service.clock()
        try:
            _json_only(request)
            data = parse_json_body(await request.body())
        except RequestError as exc:
            return JSONResponse(exc.as_json(), status_code=exc.status)
        if data:
            field = sorted(data)[0]
            return _error(400, f"unknown field '{field}'; /stop takes an empty object", field)
        return JSONResponse(service.stop(received))

    async def status(_request: Request) -> Response:
        return JSONResponse(service.status())

    async def utterance(request: Request) -> Response:
        job_id = request.path_params["id"]
        report = service.report(job_id)
        if report is None:
            return _error(404, f"no utterance {job_id!r} (unknown, or older than the kept ones)")
        return JSONResponse(report)

    async def page(_request: Request) -> Response:
        return FileResponse(WEB_DIR / "index.html", media_type="text/html")

    async def glb(_request: Request) -> Response:
        try:
            data = await asyncio.to_thread(head_glb.get)
        except OSError as exc:
            return _error(404, f"cannot read the glTF file: {exc}")
        return Response(data, media_type="model/gltf-binary")

    async def three_missing(request: Request) -> Response:
        return _error(
            404,
            f"three.js is not installed at {three}; run: sh tools/npm_deps.sh (needs npm)",
        )

    async def live(websocket: WebSocket) -> None:
        await websocket.accept()
        client, queue = service.hub.subscribe()
        try:
            status = service.status()
            await websocket.send_json(
                {
                    "type": "hello",
                    "names": list(NAMES),
                    "servos": list(service.head.names),
                    "ranges": {s.name: [s.min, s.max] for s in service.head.servos},
                    "rate_hz": status["rate_hz"],
                    "state": status["state"],
                    "idle": status["idle"],
                    "bus": status["bus"],
                }
            )
            while True:
                await websocket.send_text(await queue.get())
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass
        finally:
            service.hub.unsubscribe(client)

    async def not_found(request: Request, exc: Exception) -> Response:
        code = exc.status_code if isinstance(exc, HTTPException) else 500
        detail = exc.detail if isinstance(exc, HTTPException) else "internal error"
        return _error(code, f"{request.method} {request.url.path}: {detail}")

    routes = [
        Route("/", page),
        Route("/say", say, methods=["POST"]),
        Route("/stop", stop, methods=["POST"]),
        Route("/status", status),
        Route("/utterances/{id}", utterance),
        Route("/head.glb", glb),
        WebSocketRoute("/live", live),
        Mount("/static", StaticFiles(directory=WEB_DIR), name="static"),
        (
            Mount("/three", StaticFiles(directory=three), name="three")
            if three.is_dir()
            else Route("/three/{path:path}", three_missing)
        ),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(_app: Starlette) -> AsyncIterator[None]:
        if on_startup is not None:
            await on_startup()
        try:
            yield
        finally:
            await asyncio.to_thread(service.close)

    app = Starlette(
        routes=routes,
        exception_handlers={HTTPException: not_found},
        lifespan=lifespan,
    )
    app.add_middleware(Guard, token=token, local=local)
    return app


def _json_only(request: Request) -> None:
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind != "application/json":
        raise RequestError(
            415, f"Content-Type {kind or 'none'!r}: send the body as application/json"
        )


def bind(host: str, port: int) -> socket.socket:
    """A listening-ready TCP socket on ``host:port`` (port 0: any free one); OSError if taken."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return sock


def url_of(sock: socket.socket) -> str:
    """``http://HOST:PORT`` of a bound socket."""
    host, port = sock.getsockname()[:2]
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def serve_forever(
    app: Starlette, sock: socket.socket, announce: Callable[[str], Any], log_level: str = "warning"
) -> None:
    """Run ``app`` on the bound ``sock`` until SIGINT/SIGTERM; ``announce(url)`` once listening."""
    import uvicorn

    url = url_of(sock)

    class _Server(uvicorn.Server):
        async def startup(self, sockets: list[socket.socket] | None = None) -> None:
            await super().startup(sockets)
            if self.started:
                announce(url)

    config = uvicorn.Config(app, log_level=log_level, ws="websockets-sansio", lifespan="on")
    _Server(config).run(sockets=[sock])
