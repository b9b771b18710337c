"""The HTTP and WebSocket API of the live service (Starlette on uvicorn).

| method | path | what |
|---|---|---|
| POST | ``/say`` | ``{"text", "lang", "model", "plan"}``, ``{"trajectory", "plan"}``, a voice, |
| | | or a piece of a streamed text ``{"text", "stream", "final"}`` (:mod:`.stream`) |
| POST | ``/stop`` | barge-in → 200 ``{"stopped": id or null, "cleared": [ids]}`` |
| GET | ``/status`` | state, queue, per-servo telemetry, faults, lost servos, clamps |
| GET | ``/utterances/{id}`` | the utterance's report (:class:`talkinghead.report.ServiceReport`) |
| WS | ``/live`` | a JSON frame per servo frame and events (``word`` as each word starts), |
| | | ``?arkit=1`` adds ARKit weights |
| WS | ``/control`` | parameter frames in, the head follows (:mod:`talkinghead.serve.control`) |
| GET | ``/`` | the browser twin; ``/head.glb`` the head, ``/static/``, ``/three/`` its files |
| GET | ``/arkit`` | the head driven by ARKit weights (``/arkit.glb``: with ARKit targets) |

Every error is JSON ``{"error": "...", "field": ...}`` with a 4xx status naming the input
(a 500, for a bug, is JSON too). With a token (required for a non-local bind) every request
must carry it: header ``Authorization: Bearer TOKEN``, query ``?token=TOKEN`` (which also sets
a cookie, so the page's own files and its WebSocket follow), or that cookie; otherwise 401.
On a local bind, requests must name a local ``Host`` (a loopback address or ``localhost``:
no DNS rebinding); on any bind, an ``Origin`` must be the host the request went to (no other
site's page driving the head); POSTs must be ``application/json`` (no cross-site form posts;
``/say`` also takes ``multipart/form-data`` whose ``speech`` is a file part). A voice is
``{"speech": "<base64 WAV>", "text", ...}`` or a multipart upload (:mod:`.voice`).
The layers that check these, bound bodies and log each request are in
:mod:`talkinghead.serve.middleware`; the server's own limits in :mod:`talkinghead.serve.server`.
Request bodies are parsed and checked (JSON, CSV, espeak-ng's transcription) off the event
loop, a big one in a worker process (:mod:`talkinghead.serve.parsing`), so a 1 MB trajectory
does not hold up ``/status`` or ``/stop``.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, Response
from starlette.routing import BaseRoute, Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from talkinghead.serve.control import control_socket
from talkinghead.serve.live import NAMES
from talkinghead.serve.middleware import (
    AccessLog,
    BodyLimit,
    Guard,
    JSONResponse,
    error_response,
)
from talkinghead.serve.parsing import BodyParser
from talkinghead.serve.requests import (
    MAX_BODY_BYTES,
    MAX_SAY_BODY_BYTES,
    RequestError,
    parse_json_body,
)
from talkinghead.serve.server import ServerLimits
from talkinghead.serve.service import LiveService

WEB_DIR = Path(__file__).resolve().parents[1] / "web"
"""The browser twin's page and script."""

_FLAGS = {"0": False, "false": False, "1": True, "true": True}
"""The values ``/live?arkit=`` takes."""

MAX_STOP_BODY = 1024
"""``/stop`` takes ``{}``: a larger body is refused without parsing it on the event loop."""


def default_three_dir() -> Path:
    """Where ``tools/npm_deps.sh`` puts three.js: ``node_modules/three`` at the repository root."""
    return Path(__file__).resolve().parents[2] / "node_modules" / "three"


class GltfCache:
    """The head as glTF bytes: a file given on the command line, or exported once on demand."""

    def __init__(self, path: Path | None, arkit: bool = False) -> None:
        self.path = path
        self.arkit = arkit
        self._data: bytes | None = None
        self._lock = threading.Lock()

    def get(self) -> bytes:
        """The bytes (exporting the default head the first time; a few seconds)."""
        with self._lock:
            if self._data is None:
                if self.path is not None:
                    self._data = self.path.read_bytes()
                else:
                    from face import load_default_face
                    from face.gltf import gltf_bytes

                    self._data = gltf_bytes(load_default_face(), arkit=self.arkit)
            return self._data


class Routes:
    """The API's endpoints around one :class:`LiveService` (each method one route)."""

    def __init__(
        self, service: LiveService, parser: BodyParser, three: Path, head_glb: GltfCache
    ) -> None:
        self.service = service
        self.parser = parser
        self.three = three
        self.head_glb = head_glb
        self.arkit_glb = GltfCache(None, arkit=True)

    def table(self) -> list[BaseRoute]:
        """The routes, for :class:`Starlette`."""
        three = self.three
        return [
            Route("/", self.page),
            Route("/say", self.say, methods=["POST"]),
            Route("/stop", self.stop, methods=["POST"]),
            Route("/status", self.status),
            Route("/utterances/{id}", self.utterance),
            Route("/head.glb", self.glb),
            Route("/arkit", self.arkit_page),
            Route("/arkit.glb", self.glb),
            WebSocketRoute("/live", self.live),
            WebSocketRoute("/control", self.control),
            Mount("/static", StaticFiles(directory=WEB_DIR), name="static"),
            (
                Mount("/three", StaticFiles(directory=three), name="three")
                if three.is_dir()
                else Route("/three/{path:path}", self.three_missing)
            ),
        ]

    async def say(self, request: Request) -> Response:
        """``POST /say``: queue one utterance → 202 ``{"id", "state"}``."""
        received = self.service.clock()
        try:
            kind = _json_only(request, also=("multipart/form-data",))
            # JSON, the CSV, a voice's alignment, espeak-ng: off the event loop (parsing.py).
            content_type = request.headers["content-type"] if kind != JSON else JSON
            req = await self.parser.parse(await request.body(), content_type)
            job = self.service.say(req, received)
        except RequestError as exc:
            return JSONResponse(exc.as_json(), status_code=exc.status)
        return JSONResponse({"id": job.id, "state": job.state}, status_code=202)

    async def stop(self, request: Request) -> Response:
        """``POST /stop`` with ``{}``: barge-in."""
        received = self.service.clock()
        try:
            _json_only(request)
            body = await request.body()
            if len(body) > MAX_STOP_BODY:
                raise RequestError(413, f"body is {len(body)} bytes; /stop takes {{}}")
            data = parse_json_body(body)
        except RequestError as exc:
            return JSONResponse(exc.as_json(), status_code=exc.status)
        if data:
            field = sorted(data)[0]
            return error_response(
                400, f"unknown field '{field}'; /stop takes an empty object", field
            )
        return JSONResponse(self.service.stop(received))

    async def status(self, _request: Request) -> Response:
        """``GET /status``."""
        return JSONResponse(self.service.status())

    async def utterance(self, request: Request) -> Response:
        """``GET /utterances/{id}``: the utterance's report."""
        job_id = request.path_params["id"]
        report = self.service.report(job_id)
        if report is None:
            return error_response(
                404, f"no utterance {job_id!r} (unknown, or older than the kept ones)"
            )
        return JSONResponse(report)

    async def page(self, _request: Request) -> Response:
        """``GET /``: the browser twin."""
        return FileResponse(WEB_DIR / "index.html", media_type="text/html")

    async def glb(self, request: Request) -> Response:
        """``GET /head.glb``: the head as glTF (``/arkit.glb``: the default head, with ARKit)."""
        cache = self.arkit_glb if request.url.path == "/arkit.glb" else self.head_glb
        try:
            data = await asyncio.to_thread(cache.get)
        except OSError as exc:
            return error_response(404, f"cannot read the glTF file: {exc}")
        return Response(data, media_type="model/gltf-binary")

    async def arkit_page(self, _request: Request) -> Response:
        """``GET /arkit``: the head driven by ARKit weights (talkinghead/web/arkit.js)."""
        return FileResponse(WEB_DIR / "arkit.html", media_type="text/html")

    async def three_missing(self, _request: Request) -> Response:
        """``/three/…`` without three.js installed: how to install it."""
        return error_response(
            404,
            f"three.js is not installed at {self.three}; run: sh tools/npm_deps.sh (needs npm)",
        )

    def hello(self) -> dict[str, Any]:
        """The first ``/live`` message: the columns, the servos and their ranges, the state."""
        status = self.service.status()
        head = self.service.head
        return {
            "type": "hello",
            "names": list(NAMES),
            "servos": list(head.names),
            "ranges": {s.name: [s.min, s.max] for s in head.servos},
            "rate_hz": status["rate_hz"],
            "state": status["state"],
            "idle": status["idle"],
            "bus": status["bus"],
        }

    async def control(self, websocket: WebSocket) -> None:
        """``WS /control``: parameter frames in (speech has priority), errors out."""
        await control_socket(websocket, self.service.control)

    async def live(self, websocket: WebSocket) -> None:
        """``WS /live``: hello, then one message per servo frame and event."""
        await websocket.accept()
        hub = self.service.hub
        flag = websocket.query_params.get("arkit", "0")
        if flag not in _FLAGS:
            await websocket.send_json({"type": "error", "error": f"?arkit={flag!r}: use 1 or 0"})
            await websocket.close(1008)
            return
        arkit = _FLAGS[flag]
        if arkit:  # fitted once per process (about a second), off the event loop
            from face.arkit import default_arkit_map

            await asyncio.to_thread(default_arkit_map)
        client, queue = hub.subscribe(arkit)
        tasks: list[asyncio.Task[None]] = []
        try:
            await websocket.send_json(self.hello())
            # Frames out, and whatever the client sends read (and dropped): uvicorn stops
            # reading a socket whose messages nobody takes, and then misses its pongs.
            tasks = [
                asyncio.create_task(_send_frames(websocket, queue)),
                asyncio.create_task(_read_until_closed(websocket)),
            ]
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            hub.unsubscribe(client)


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, HTTPException)
    return error_response(exc.status_code, f"{request.method} {request.url.path}: {exc.detail}")


async def _server_error(request: Request, exc: Exception) -> Response:
    # A bug: JSON like every other answer; uvicorn logs the traceback.
    return error_response(
        500, f"{request.method} {request.url.path}: internal error ({type(exc).__name__})"
    )


def build_app(
    service: LiveService,
    *,
    token: str | None = None,
    local: bool = True,
    three_dir: Path | None = None,
    gltf: Path | None = None,
    on_startup: Callable[[], Awaitable[None]] | None = None,
    limits: ServerLimits | None = None,
) -> Starlette:
    """The Starlette app around a started :class:`LiveService`."""
    limits = limits or ServerLimits()
    parser = BodyParser(service.languages, lambda: service.model_names)
    routes = Routes(service, parser, three_dir or default_three_dir(), GltfCache(gltf))

    @contextlib.asynccontextmanager
    async def lifespan(_app: Starlette) -> AsyncIterator[None]:
        parser.start()
        if on_startup is not None:
            await on_startup()
        try:
            yield
        finally:
            parser.close()
            await asyncio.to_thread(service.close)

    app = Starlette(
        routes=routes.table(),
        exception_handlers={HTTPException: _http_error, Exception: _server_error},
        lifespan=lifespan,
    )
    # add_middleware wraps: the last added runs first (AccessLog, then Guard, then BodyLimit).
    app.add_middleware(
        BodyLimit,
        max_bytes=MAX_BODY_BYTES,
        timeout_s=limits.body_timeout_s,
        paths={"/say": MAX_SAY_BODY_BYTES},  # a voice; the parser refuses a big one without
    )
    app.add_middleware(Guard, token=token, local=local)
    app.add_middleware(AccessLog)
    return app


async def _send_frames(websocket: WebSocket, queue: asyncio.Queue[str]) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            await websocket.send_text(await queue.get())


async def _read_until_closed(websocket: WebSocket) -> None:
    """Read what a ``/live`` client sends until it closes; the stream is one-way."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return


JSON = "application/json"


def _json_only(request: Request, also: tuple[str, ...] = ()) -> str:
    """The request's media type if it is JSON (or one of ``also``); 415 otherwise."""
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind != JSON and kind not in also:
        raise RequestError(
            415,
            f"Content-Type {kind or 'none'!r}: send the body as {' or '.join((JSON, *also))}",
        )
    return kind
