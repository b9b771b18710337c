"""The live service's pieces without a server: the Host rule, JSON that always encodes, the
access log, the logging levels, the late-frame warning, the server limits, the token file
and the body parser (its worker process is real)."""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import pickle
import resource
import threading
from pathlib import Path
from typing import Any

import pytest

from controller.player import Recording
from talkinghead.commands.serve import read_token
from talkinghead.serve import logs, parsing
from talkinghead.serve.middleware import AccessLog, JSONResponse, host_name, is_local
from talkinghead.serve.parsing import PROCESS_BYTES, BodyParser
from talkinghead.serve.requests import RequestError, SayRequest
from talkinghead.serve.server import SELECT_LIMIT, ServerLimits, connection_cap
from tests.harness.serve_limits import big_trajectory


@pytest.mark.parametrize(
    ("host", "local"),
    [
        ("127.0.0.1", True),
        ("127.9.8.7", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("LocalHost", True),
        ("127.evil.example", False),
        ("127.0.0.1.evil.example", False),
        ("localhost.evil.example", False),
        ("localhost.", False),
        ("127.1", False),
        ("0.0.0.0", False),
        ("10.0.0.1", False),
        ("", False),
    ],
)
def test_local_means_a_loopback_literal_or_exactly_localhost(host: str, local: bool) -> None:
    assert is_local(host) is local


@pytest.mark.parametrize(
    ("header", "name"),
    [
        ("127.0.0.1:8765", "127.0.0.1"),
        ("[::1]:80", "::1"),
        ("LOCALHOST", "localhost"),
        ("evil@127.0.0.1", None),  # userinfo is no part of a Host
        ("127.0.0.1:8765:1", None),
        ("a b", None),
    ],
)
def test_host_header_parsing(header: str, name: str | None) -> None:
    assert host_name(header) == name


def test_json_answers_encode_whatever_the_text_holds() -> None:
    content = {"error": "unknown field '\ud800'", "text": "Dobrý den"}
    body = JSONResponse(content).body
    assert json.loads(body) == content  # escaped, yet the same string
    assert json.loads(JSONResponse({"text": "Dobrý den"}).body.decode("utf-8"))["text"] == (
        "Dobrý den"
    )


def test_the_access_line_names_method_path_status_and_time_never_the_query(
    caplog: pytest.LogCaptureFixture,
) -> None:
    async def app(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 202, "headers": []})
        await send({"type": "http.response.body", "body": b"{}"})

    scope = {
        "type": "http",
        "method": "POST",
        "path": "/say",
        "query_string": b"token=s3cret",
        "headers": [],
        "client": ("127.0.0.1", 5555),
    }
    sent: list[Any] = []

    async def send(message: Any) -> None:
        sent.append(message)

    async def receive() -> Any:
        return {"type": "http.request", "body": b"", "more_body": False}

    with caplog.at_level(logging.INFO, logger="talkinghead.serve.access"):
        asyncio.run(AccessLog(app)(scope, receive, send))
    (line,) = [r.getMessage() for r in caplog.records]
    assert line.startswith("127.0.0.1:5555 POST /say 202 ") and line.endswith(" ms")
    assert "s3cret" not in line and len(sent) == 2


@pytest.fixture
def restore_logging() -> Any:
    names = ("", "talkinghead.serve", "uvicorn")
    levels = {n: logging.getLogger(n).level for n in names}
    handlers = list(logging.getLogger().handlers)
    yield
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    for h in handlers:
        root.addHandler(h)
    for n, level in levels.items():
        logging.getLogger(n).setLevel(level)


@pytest.mark.parametrize(
    ("verbosity", "requests", "warnings", "uvicorn_info", "library_info"),
    [
        (-2, False, False, False, False),
        (-1, False, True, False, False),
        (0, True, True, False, False),
        (1, True, True, True, True),
    ],
)
def test_verbosity_chooses_what_shows(
    restore_logging: Any,
    verbosity: int,
    requests: bool,
    warnings: bool,
    uvicorn_info: bool,
    library_info: bool,
) -> None:
    logs.configure(verbosity)
    assert logging.getLogger("talkinghead.serve.access").isEnabledFor(logging.INFO) is requests
    assert logging.getLogger("talkinghead.serve").isEnabledFor(logging.WARNING) is warnings
    assert logging.getLogger("controller.servo_bus").isEnabledFor(logging.WARNING) is warnings
    assert logging.getLogger("uvicorn.error").isEnabledFor(logging.INFO) is uvicorn_info
    assert logging.getLogger("synthesis.frontend").isEnabledFor(logging.INFO) is library_info
    assert logging.getLogger().handlers  # a handler, with the time on each line
    assert all("asctime" in (h.formatter._fmt or "") for h in logging.getLogger().handlers)  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("args", "verbosity"),
    [
        ({}, 0),
        ({"verbose": True}, 1),
        ({"verbose": 2}, 2),
        ({"quiet": True, "verbose": 0}, -1),
        ({"verbose": 1, "verbose_command": 1, "quiet": 0, "quiet_command": 0}, 2),
        ({"verbose": 0, "quiet": 1, "quiet_command": 1}, -2),
    ],
)
def test_verbosity_of_reads_the_flags_the_parser_has(args: dict[str, Any], verbosity: int) -> None:
    assert logs.verbosity_of(argparse.Namespace(**args)) == verbosity


def _recording(frames: int, late: int, skipped: int) -> Recording:
    rec = Recording(names=("a",), period=0.02)
    for i in range(frames):
        rec.times.append(i * 0.02)
    rec.late, rec.skipped = late, skipped
    return rec


@pytest.mark.parametrize(
    ("frames", "late", "skipped", "warned"),
    [
        (100, 0, 0, False),
        (100, 1, 0, False),
        (100, 2, 0, True),
        (100, 0, 5, True),
        (0, 0, 0, False),
    ],
)
def test_late_frames_are_a_warning_over_one_percent(
    caplog: pytest.LogCaptureFixture, frames: int, late: int, skipped: int, warned: bool
) -> None:
    with caplog.at_level(logging.WARNING, logger="talkinghead.serve"):
        logs.note_lateness("utterance x", _recording(frames, late, skipped))
    messages = [r.getMessage() for r in caplog.records]
    assert bool(messages) is warned
    if warned:
        assert f"{late + skipped} of {frames + skipped} frames" in messages[0]


def test_server_limits_are_checked() -> None:
    with pytest.raises(ValueError, match="header_timeout_s"):
        ServerLimits(header_timeout_s=0)
    with pytest.raises(ValueError, match="backlog"):
        ServerLimits(backlog=300, fd_reserve=256)


def test_the_connection_cap_stays_under_the_file_limit_and_select() -> None:
    limits = ServerLimits()
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    cap = connection_cap(limits)
    assert cap + limits.fd_reserve <= min(soft, SELECT_LIMIT)
    assert cap + limits.fd_reserve == min(soft, SELECT_LIMIT) or cap == 8


def _args(**kw: Any) -> argparse.Namespace:
    return argparse.Namespace(**{"token": None, "token_file": None, **kw})


def test_the_token_is_refused_on_the_command_line() -> None:
    with pytest.raises(ValueError, match="TALKINGHEAD_TOKEN") as err:
        read_token(_args(token="abc"))
    assert "abc" not in str(err.value)


def test_the_token_file(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "tok"
    path.write_text("  s3cret  \nignored\n", encoding="utf-8")
    path.chmod(0o600)
    assert read_token(_args(token_file=path)) == "s3cret"
    path.chmod(0o644)
    with caplog.at_level(logging.WARNING):
        assert read_token(_args(token_file=path)) == "s3cret"
    assert any("chmod 600" in r.getMessage() for r in caplog.records)
    path.write_text("\n", encoding="utf-8")
    with pytest.raises(ValueError, match="first line is empty"):
        read_token(_args(token_file=path))
    with pytest.raises(ValueError, match="no such file"):
        read_token(_args(token_file=tmp_path / "none"))


def test_a_request_error_crosses_a_process_whole() -> None:
    err = pickle.loads(pickle.dumps(RequestError(413, "too big", "trajectory")))
    assert (err.status, str(err), err.field) == (413, "too big", "trajectory")


def test_small_bodies_parse_in_a_thread_big_ones_in_the_worker(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    seen: list[int] = []
    real = parsing.parse_say

    def recorded(*args: Any) -> SayRequest:
        seen.append(threading.get_ident())
        return real(*args)

    parser = BodyParser(lambda: {"cs"}, lambda: ("cohen-massaro",))
    small_body = json.dumps({"trajectory": big_trajectory(2000)}).encode()
    csv = big_trajectory(900_000)
    big_body = json.dumps({"trajectory": csv}).encode()
    assert len(small_body) <= PROCESS_BYTES < len(big_body)

    async def parse(body: bytes) -> tuple[SayRequest, int]:
        return await parser.parse(body), threading.get_ident()

    try:
        with monkeypatch.context() as patch:  # a thread calls the module's parse_say
            patch.setattr(parsing, "parse_say", recorded)
            small, loop_thread = asyncio.run(parse(small_body))
        big, _ = asyncio.run(parse(big_body))  # the worker process (a patch cannot follow)
        with pytest.raises(RequestError) as err:  # its errors come back whole
            asyncio.run(parse(json.dumps({"trajectory": csv, "x": 1}).encode()))
    finally:
        parser.close()
    assert len(seen) == 1 and seen[0] != loop_thread
    assert small.trajectory is not None and big.trajectory is not None
    assert big.trajectory.duration == 100.0 and big.trajectory.times.shape[0] > 10_000
    assert err.value.status == 400 and err.value.field == "x"


def test_a_signal_relay_runs_its_action_in_its_own_thread_never_in_the_handler() -> None:
    # The handler interrupts the main thread while it holds a lock the action needs (as a
    # signal during a /say holds the job queue's lock for begin_close): run inside the
    # handler, the action would wait for the lock its own thread holds, for ever.
    import os
    import signal
    import time

    from talkinghead.serve.server import SignalRelay

    lock = threading.Lock()
    ran: list[str] = []
    done = threading.Event()

    def action() -> None:
        with lock:
            ran.append(threading.current_thread().name)
            done.set()

    with SignalRelay(action) as relay:
        old = signal.signal(signal.SIGUSR1, lambda *_: relay.fire())
        try:
            with lock:
                os.kill(os.getpid(), signal.SIGUSR1)  # the handler has run when this returns
                time.sleep(0.2)
                assert not done.is_set()  # the action waits for the lock, elsewhere
            assert done.wait(30)
        finally:
            signal.signal(signal.SIGUSR1, old)
    assert ran == ["signal-relay"]
