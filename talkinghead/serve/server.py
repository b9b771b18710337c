"""The live service on uvicorn, with the limits a service anyone local can reach needs.

uvicorn (with h11) gives a keep-alive timeout and a graceful-shutdown deadline; this module
adds what it lacks, in :class:`GuardedH11Protocol`:

- **a header timeout**: a connection must finish its request's headers within
  :attr:`ServerLimits.header_timeout_s` of opening (or of its last response); a client that
  trickles half a request line is answered 408 and closed. uvicorn's keep-alive timer is
  cancelled by any byte, so without this a connection holding half a header stays forever;
- **a connection cap** under the file limit: at most :func:`connection_cap` connections are
  open; the next one closes the oldest connection that has not sent a whole request (one
  that is half-open, or idle between requests), so 1,100 half-open sockets at a file limit
  of 1,024 cannot starve ``/stop`` of a descriptor. The cap stays under 1,024 whatever the
  limit: pyserial waits on the bus with ``select()``, which cannot take a higher
  descriptor, and a reconnecting bus opens its port anew;
- **JSON** for the answers uvicorn itself gives (a malformed request's 400).

The body limits are the app's (:class:`talkinghead.serve.middleware.BodyLimit`).
SIGINT and SIGTERM both stop the server the same way: the head stops speaking and starts
its ``on_exit`` at once (``on_signal``), no new connection is taken, in-flight requests get
:attr:`ServerLimits.graceful_shutdown_s` to finish (then they are cancelled and answered
503), and the app's shutdown waits for ``on_exit`` to be done, whatever the clients do.
:func:`serve_forever` returns the signal instead of raising it again as uvicorn does, so the
command exits with its documented status after ``on_exit`` ran.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import resource
import signal
import socket
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import h11
from starlette.types import ASGIApp
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("talkinghead.serve.server")

SELECT_LIMIT = 1024
"""``FD_SETSIZE``: the first descriptor ``select()`` cannot wait on (pyserial uses it)."""


@dataclass(frozen=True)
class ServerLimits:
    """Timeouts and sizes of the HTTP server (see the module docstring)."""

    header_timeout_s: float = 5.0
    body_timeout_s: float = 10.0
    keep_alive_s: int = 5
    graceful_shutdown_s: int = 2
    max_header_bytes: int = 16 * 1024
    max_ws_message_bytes: int = 64 * 1024
    fd_reserve: int = 256
    backlog: int = 64

    def __post_init__(self) -> None:
        for name in ("header_timeout_s", "body_timeout_s", "keep_alive_s", "graceful_shutdown_s"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"ServerLimits.{name} = {value!r}: give a positive time")
        if self.backlog >= self.fd_reserve:
            # One accept burst takes up to ``backlog`` descriptors before any is closed.
            raise ValueError(
                f"ServerLimits.backlog {self.backlog} must be under fd_reserve {self.fd_reserve}"
            )


def connection_cap(limits: ServerLimits) -> int:
    """Connections open at most: the soft file limit (never over :data:`SELECT_LIMIT`) less
    the reserve for the service's own files and one accept burst."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    ceiling = SELECT_LIMIT if soft == resource.RLIM_INFINITY else min(soft, SELECT_LIMIT)
    return max(8, ceiling - limits.fd_reserve)


def _raw_json(status: int, reason: str, message: str) -> bytes:
    """A whole HTTP/1.1 response with the service's JSON error body, closing the connection."""
    body = json.dumps({"error": message, "field": None}).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\ncontent-type: application/json\r\n"
        f"content-length: {len(body)}\r\nconnection: close\r\n\r\n"
    )
    return head.encode("ascii") + body


class ConnectionTable:
    """The connections waiting for a request's headers, oldest first, and the cap."""

    def __init__(self, cap: int) -> None:
        self.cap = cap
        self.waiting: OrderedDict[GuardedH11Protocol, None] = OrderedDict()
        self.closing: set[GuardedH11Protocol] = set()
        self.evicted = 0
        self._logged = 0.0

    def make_room(self, open_now: int) -> bool:
        """Close the oldest waiting connections while ``open_now`` (less those closing) is
        over the cap; False if none could be closed (every connection is busy)."""
        while open_now - len(self.closing) > self.cap:
            if not self.waiting:
                return False
            victim, _ = self.waiting.popitem(last=False)
            self.closing.add(victim)
            victim.transport.close()
            self.evicted += 1
            now = time.monotonic()
            if now - self._logged > 10.0:
                self._logged = now
                log.warning(
                    "%d connections open, the cap is %d: closing the oldest that have not "
                    "sent a request (%d so far)",
                    open_now,
                    self.cap,
                    self.evicted,
                )
        return True


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with a header timeout, the connection cap and JSON errors."""

    limits: ServerLimits = ServerLimits()
    table: ConnectionTable = ConnectionTable(SELECT_LIMIT)

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        self._header_timer: asyncio.TimerHandle | None = None
        self._partial = False
        self._seen_cycle: object | None = None
        super().connection_made(transport)
        if not self.table.make_room(len(self.connections)):
            self.transport.write(
                _raw_json(503, "Service Unavailable", "too many connections; try again")
            )
            self.transport.close()
            return
        self._await_headers()

    def _await_headers(self) -> None:
        self._cancel_header_timer()
        self._partial = False
        self.table.waiting[self] = None
        self._header_timer = self.loop.call_later(
            self.limits.header_timeout_s, self._header_timeout
        )

    def _cancel_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _header_timeout(self) -> None:
        self._header_timer = None
        self.table.waiting.pop(self, None)
        if self.transport.is_closing():
            return
        if self._partial:
            self.transport.write(
                _raw_json(
                    408,
                    "Request Timeout",
                    f"the request's headers took over {self.limits.header_timeout_s:g} s",
                )
            )
        self.transport.close()

    def _check_request_started(self) -> None:
        """A new request/response cycle means its headers are complete."""
        if self.cycle is not None and self.cycle is not self._seen_cycle:
            self._seen_cycle = self.cycle
            self._cancel_header_timer()
            self.table.waiting.pop(self, None)

    def data_received(self, data: bytes) -> None:
        if self._header_timer is not None:
            self._partial = True
        super().data_received(data)
        self._check_request_started()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if self.transport.is_closing():
            return
        self._check_request_started()  # a pipelined request may have begun already
        if self.cycle is None or self.cycle.response_complete:
            self._await_headers()

    def handle_websocket_upgrade(self, event: h11.Request) -> None:
        self._cancel_header_timer()
        self.table.waiting.pop(self, None)
        super().handle_websocket_upgrade(event)

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_header_timer()
        self.table.waiting.pop(self, None)
        self.table.closing.discard(self)
        super().connection_lost(exc)

    def send_400_response(self, msg: str) -> None:
        self._cancel_header_timer()
        self.table.waiting.pop(self, None)
        self.transport.write(
            _raw_json(400, "Bad Request", f"{msg} (not HTTP/1.1, or headers over the limit)")
        )
        self.transport.close()


def protocol_class(limits: ServerLimits) -> type[GuardedH11Protocol]:
    """A :class:`GuardedH11Protocol` with ``limits`` and a connection table of its own."""
    return type(
        "ServeH11Protocol",
        (GuardedH11Protocol,),
        {"limits": limits, "table": ConnectionTable(connection_cap(limits))},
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
    """A URL that reaches the bound ``sock`` from this machine: ``http://HOST:PORT``, with
    a wildcard bind (``0.0.0.0``, ``::``) named by its loopback address."""
    host, port = sock.getsockname()[:2]
    if host == "0.0.0.0":
        host = "127.0.0.1"
    elif host == "::":
        host = "::1"
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


@contextlib.contextmanager
def _handled_signals(handle: Callable[[int, Any], None]) -> Iterator[None]:
    """SIGINT and SIGTERM call ``handle`` inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class SignalRelay:
    """Runs ``action`` in a thread of its own each time :meth:`fire` is called.

    A Python signal handler runs between two bytecodes of the main thread, whatever that
    thread holds: ``action`` run there (the service's ``begin_close`` takes the job queue's
    and the streams' locks) deadlocks when the signal interrupts code holding one of them.
    :meth:`fire` only writes a byte to a pipe, which is safe from a handler; the thread,
    started beforehand, does the work. ``action`` None: :meth:`fire` does nothing.
    """

    def __init__(self, action: Callable[[], Any] | None) -> None:
        self.action = action
        self._read, self._write = os.pipe()
        self._thread = threading.Thread(target=self._run, name="signal-relay", daemon=True)
        self._thread.start()

    def fire(self) -> None:
        """Ask for ``action`` (from a signal handler, or anywhere)."""
        with contextlib.suppress(OSError):
            os.write(self._write, b"s")

    def _run(self) -> None:
        while os.read(self._read, 1) == b"s":
            if self.action is not None:
                try:
                    self.action()
                except Exception:  # the server still stops; say why the early close failed
                    log.exception("the signal's early close failed")

    def close(self) -> None:
        """End the thread (after any action already asked for) and close the pipe."""
        with contextlib.suppress(OSError):
            os.write(self._write, b"q")
        self._thread.join(timeout=10.0)
        for fd in (self._read, self._write):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> SignalRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_server(
    app: ASGIApp,
    sock: socket.socket,
    announce: Callable[[str], Any],
    limits: ServerLimits | None = None,
    on_signal: Callable[[], Any] | None = None,
) -> Any:
    """The uvicorn server for ``app`` on the bound ``sock`` (``server.run(sockets=[sock])``
    serves; ``server.should_exit = True`` stops it). ``announce(url)`` is called once it
    listens; ``on_signal()`` at the first SIGINT or SIGTERM (in the main thread), while
    in-flight requests still get the graceful-shutdown time. The signals received are in
    ``server.signals``."""
    import uvicorn

    limits = limits or ServerLimits()
    url = url_of(sock)

    class _Server(uvicorn.Server):
        signals: list[int]

        async def startup(self, sockets: list[socket.socket] | None = None) -> None:
            await super().startup(sockets)
            if self.started:
                announce(url)

        relay: SignalRelay | None = None

        def handle_exit(self, sig: int, frame: Any) -> None:
            first = not self.signals
            self.signals.append(sig)
            super().handle_exit(sig, frame)
            if first and self.relay is not None:
                self.relay.fire()

        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            # uvicorn raises a caught signal again once it has stopped; the command returns
            # its exit status instead (after on_exit, which the lifespan shutdown ran).
            with SignalRelay(on_signal) as self.relay, _handled_signals(self.handle_exit):
                yield

    config = uvicorn.Config(
        app,
        http=protocol_class(limits),
        ws="websockets-sansio",
        ws_max_size=limits.max_ws_message_bytes,
        lifespan="on",
        log_config=None,  # the service's logging (talkinghead.serve.logs) is left alone
        access_log=False,  # AccessLog writes one line per request
        timeout_keep_alive=limits.keep_alive_s,
        timeout_graceful_shutdown=limits.graceful_shutdown_s,
        h11_max_incomplete_event_size=limits.max_header_bytes,
        backlog=limits.backlog,
    )
    server = _Server(config)
    server.signals = []
    return server


def serve_forever(
    app: ASGIApp,
    sock: socket.socket,
    announce: Callable[[str], Any],
    limits: ServerLimits | None = None,
    on_signal: Callable[[], Any] | None = None,
) -> int | None:
    """Run ``app`` on the bound ``sock`` until SIGINT or SIGTERM (see :func:`make_server`).
    Returns the first signal that stopped it (None if the server stopped by itself)."""
    server = make_server(app, sock, announce, limits, on_signal)
    server.run(sockets=[sock])
    return server.signals[0] if server.signals else None
