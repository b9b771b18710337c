"""``say --server`` against something that is not the service, or a service whose utterance
fails (issue 20 item 9): one line on stderr naming the URL and what came back, exit 1, never
a traceback. What answers is a real TCP server on 127.0.0.1 in a thread of this process:
one that sends an SSH banner, and HTTP servers that fake the service's answers (a list
instead of an object, no utterance id, text that is not JSON, an utterance that fails)."""

from __future__ import annotations

import contextlib
import json
import socket
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from talkinghead.cli import main


@pytest.fixture
def ssh_banner() -> Iterator[str]:
    """A port that answers every connection as an SSH server does: its banner line first."""
    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            with conn:
                conn.sendall(b"SSH-2.0-OpenSSH_9.2p1 Debian-2+deb12u3\r\n")
                conn.settimeout(2.0)
                with contextlib.suppress(OSError):
                    conn.recv(65536)  # the HTTP request, ignored as sshd would

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    thread.join()
    server.close()


def fake_service(answers: dict[str, Any]) -> tuple[ThreadingHTTPServer, str]:
    """An HTTP server answering ``POST /say`` with ``answers["say"]`` (status, body bytes)
    and each ``GET /utterances/ID`` with the next of ``answers["polls"]``."""
    polls = list(answers.get("polls", []))

    class Handler(BaseHTTPRequestHandler):
        def _answer(self, status: int, body: bytes) -> None:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_POST(self) -> None:
            self.rfile.read(int(self.headers.get("Content-Length", 0)))
            self._answer(*answers["say"])

        def do_GET(self) -> None:
            report = polls.pop(0) if len(polls) > 1 else polls[0]
            self._answer(200, json.dumps(report).encode())

        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("talkinghead say: error: "), err
    return lines[0]


def test_a_port_that_speaks_ssh_is_one_line_and_exit_1(
    ssh_banner: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["say", "--server", ssh_banner, "Ahoj."]) == 1
    line = one_error_line(capsys)
    assert ssh_banner in line and "does not answer as talkinghead serve" in line
    assert "SSH-2.0-OpenSSH" in line  # what came back instead of HTTP


@pytest.mark.parametrize(
    ("body", "what"),
    [
        (b'["u1", "u2"]', "a JSON list, not an object"),
        (b'["ab"]', "a JSON list, not an object"),  # dict(["ab"]) would have made {"a": "b"}
        (b"<html>accepted</html>", "not JSON"),
        (b'{"id": 5}', "without an utterance id"),
        (b"{}", "without an utterance id"),
    ],
)
def test_a_202_that_is_not_the_services_answer_is_one_line_and_exit_1(
    body: bytes, what: str, capsys: pytest.CaptureFixture[str]
) -> None:
    server, url = fake_service({"say": (202, body)})
    try:
        assert main(["say", "--server", url, "Ahoj."]) == 1
    finally:
        server.shutdown()
    line = one_error_line(capsys)
    assert url in line and what in line, line


def test_a_failed_utterance_says_why_on_stderr(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    failed = {
        "id": "u1",
        "state": "failed",
        "error": "PortGone: port /dev/ttyUSB0 went away during sync write",
        "frames": {"sent": 12},
        "audio_duration_s": 1.5,
        "faults": {"counts": {"port_gone": 1}},
        "exit": {"ended": "failed"},
    }
    server, url = fake_service(
        {"say": (202, b'{"id": "u1"}'), "polls": [{"id": "u1", "state": "speaking"}, failed]}
    )
    report = tmp_path / "r.json"
    try:
        status = main(["say", "--server", url, "Ahoj.", "--report", str(report)])
    finally:
        server.shutdown()
    captured = capsys.readouterr()
    assert status == 1
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["id"] == "u1" and summary["frames_sent"] == 12
    assert summary["faults"] == {"port_gone": 1}
    assert "Traceback" not in captured.err
    assert "utterance u1 failed: PortGone: port /dev/ttyUSB0 went away" in captured.err
    assert f"report written to {report}" in captured.err
    assert json.loads(report.read_text(encoding="utf-8"))["state"] == "failed"


def test_a_service_that_answers_the_poll_with_a_list_is_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    server, url = fake_service({"say": (202, b'{"id": "u1"}'), "polls": [["done"]]})
    try:
        assert main(["say", "--server", url, "Ahoj."]) == 1
    finally:
        server.shutdown()
    assert "a JSON list, not an object" in one_error_line(capsys)


def test_nothing_listening_and_not_a_url_are_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]  # closed again: nothing listens there now
    assert main(["say", "--server", f"http://127.0.0.1:{port}", "Ahoj."]) == 1
    assert "cannot reach" in one_error_line(capsys)
    assert main(["say", "--server", "127.0.0.1:8765", "Ahoj."]) == 2  # no scheme
    assert "is not the URL of a service" in one_error_line(capsys)
