"""The live service against hostile and careless clients (issue 20, items 1-8 and 15): the real
``talkinghead serve`` in a subprocess (simulated bus, real espeak-ng, uvicorn), driven over
HTTP, WebSocket and raw sockets. Nothing here times the service: each test checks what it
answers, what it logs, what it holds and whether it exits; speed is in
``benchmarks/bench_serve_limits.py``."""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from websockets.sync.client import connect

from talkinghead.serve.server import ServerLimits
from talkinghead.validate import check_text
from tests.harness.serve import (
    Served,
    get,
    http,
    post,
    recording_sim,
    serve,
    wait_report,
    wait_until,
)
from tests.harness.serve_limits import (
    big_trajectory,
    hold_body_open,
    stream_body,
    torque_off_head,
    vm_hwm_mb,
)

pytestmark = pytest.mark.slow

LIMITS = ServerLimits()


@pytest.fixture(scope="module")
def service() -> Iterator[Served]:
    with serve("--idle", "off") as served:
        yield served


def _hostport(served: Served) -> tuple[str, int]:
    host, port = served.url.removeprefix("http://").rsplit(":", 1)
    return host, int(port)


def _raw(served: Served, request: bytes, timeout: float = 20.0) -> bytes:
    """Send ``request`` on a new connection; everything the service answers until it closes
    (or the answer's body is complete)."""
    sock = socket.create_connection(_hostport(served), timeout=timeout)
    sock.sendall(request)
    data = b""
    try:
        while chunk := sock.recv(65536):
            data += chunk
            head, sep, body = data.partition(b"\r\n\r\n")
            length = [ln for ln in head.split(b"\r\n") if ln.lower().startswith(b"content-length")]
            if sep and length and len(body) >= int(length[0].split(b":")[1]):
                break
    finally:
        sock.close()
    return data


def _json_body(answer: bytes) -> dict[str, object]:
    head, _, body = answer.partition(b"\r\n\r\n")
    assert b"content-type: application/json" in head.lower(), head
    return dict(json.loads(body))


def _stderr_lines(served: Served, needle: str) -> list[str]:
    return [line for line in list(served.stderr) if needle in line]


# --- 1: DNS rebinding ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["127.evil.example", "127.0.0.1.evil.example", "localhost.evil.example", "127.1.x"]
)
def test_a_rebound_name_is_refused_everywhere(service: Served, name: str) -> None:
    _, port = _hostport(service)
    host = f"{name}:{port}"
    done = get(f"{service.url}/status")["utterances_done"]
    code, answer, _ = http(
        f"{service.url}/say",
        "POST",
        {"text": "Ahoj."},
        headers={"Host": host, "Origin": f"http://{host}"},
    )
    assert code == 400 and "Host" in answer["error"]
    code, _, _ = http(f"{service.url}/status", headers={"Host": host})
    assert code == 400
    handshake = _raw(
        service,
        f"GET /live HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n".encode(),
    )
    assert handshake.startswith(b"HTTP/1.1 400")
    status = get(f"{service.url}/status")
    assert status["queue"] == [] and status["current"] is None
    assert status["utterances_done"] == done  # nothing was spoken


@pytest.mark.parametrize("name", ["localhost", "LOCALHOST", "127.0.0.2", "[::1]"])
def test_loopback_names_are_this_machine(service: Served, name: str) -> None:
    _, port = _hostport(service)
    host = f"{name}:{port}"
    code, _, _ = http(f"{service.url}/status", headers={"Host": host, "Origin": f"http://{host}"})
    assert code == 200


# --- 2: bodies -------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["content-length", "chunked"])
def test_a_huge_body_is_refused_without_being_held(service: Served, mode: str) -> None:
    host, port = _hostport(service)
    before = vm_hwm_mb(service.proc.pid)
    status, sent = stream_body(host, port, mode, seconds=10.0)
    assert status == 413
    assert vm_hwm_mb(service.proc.pid) - before < 50.0
    if mode == "content-length":  # refused on the header, before the body
        assert sent < 50 * 1024 * 1024
    assert get(f"{service.url}/status")["state"] == "idle"


# --- 3: SIGTERM never waits on a client; 15: SIGINT and SIGTERM exit alike ------------------


def test_sigterm_with_a_client_holding_its_body_open_runs_on_exit() -> None:
    head = torque_off_head()
    with (
        recording_sim(head) as (server, _rec),
        serve("--head", str(head), "--bus", str(server.path), "--idle", "off") as svc,
    ):
        host, port = _hostport(svc)
        assert all(
            s["torque_enable"] == 1
            for s in server.bus.stats()["servos"].values()  # type: ignore[union-attr]
        )
        with hold_body_open(host, port) as client:
            svc.proc.send_signal(signal.SIGTERM)
            code = svc.proc.wait(30)  # while the client still holds its body open
            answer = client.recv(4096)
        stats = server.stop()
    assert code == 130
    assert answer.startswith(b"HTTP/1.1 503") and b"shutting down" in answer
    torque = {s["name"]: s["torque_enable"] for s in stats["servos"].values()}  # type: ignore[union-attr]
    assert torque and set(torque.values()) == {0}  # on_exit = "torque_off" was carried out
    assert not any("Traceback" in line for line in svc.stderr)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_exit_130(sig: signal.Signals) -> None:
    with serve("--idle", "off") as svc:
        svc.proc.send_signal(sig)
        assert svc.proc.wait(30) == 130
    assert any(f"{sig.name}: stopped" in line for line in svc.stderr)
    assert not any("Traceback" in line for line in svc.stderr)


# --- 4: header timeout and the connection cap ----------------------------------------------


def test_a_half_open_connection_is_closed_after_the_header_timeout(service: Served) -> None:
    sock = socket.create_connection(_hostport(service), timeout=60)
    start = time.monotonic()
    sock.sendall(b"GET /status HT")
    answer = b""
    while chunk := sock.recv(4096):
        answer += chunk
    waited = time.monotonic() - start
    sock.close()
    assert waited >= LIMITS.header_timeout_s * 0.99  # never before the timeout
    assert answer.startswith(b"HTTP/1.1 408") and _json_body(answer)["error"]


def test_stop_answers_with_1100_half_open_connections_at_a_file_limit_of_1024() -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard != resource.RLIM_INFINITY and hard < 1300:
        pytest.skip(f"this process may open only {hard} files")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, 1300), hard))

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    with serve("--idle", "off", preexec_fn=limit) as svc:
        socks: list[socket.socket] = []
        lock = threading.Lock()

        def open_some(n: int) -> None:
            for _ in range(n):
                s = socket.create_connection(_hostport(svc), timeout=30)
                s.sendall(b"GET /status HT")
                with lock:
                    socks.append(s)

        workers = [threading.Thread(target=open_some, args=(110,)) for _ in range(10)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        try:
            code, answer = post(f"{svc.url}/stop")
            assert code == 200 and answer["stopped"] is None
            assert get(f"{svc.url}/status")["state"] == "idle"
        finally:
            for s in socks:
                s.close()
        assert len(socks) == 1100
        assert not any("Too many open files" in line for line in svc.stderr)


# --- 5: no 500s ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "status", "named"),
    [
        (b"[" * 5000 + b"]" * 5000, 400, "nested too deep"),
        (b'{"text": ' + b"7" * 5000 + b"}", 400, "not valid JSON"),
        (b'{"\\ud800": 1}', 400, "unknown field"),
        (b'{"text": "Ahoj \\ud800."}', 400, "lone surrogate U+D800"),
        (b'{"text": "\\u0661\\u0662\\u0663"}', 400, "nothing speakable"),
        (b'{"text": "\xff\xfe"}', 400, "not valid JSON"),
    ],
)
def test_hostile_json_is_a_named_4xx(service: Served, body: bytes, status: int, named: str) -> None:
    code, answer, _ = http(f"{service.url}/say", "POST", body, {"Content-Type": "application/json"})
    assert code == status and isinstance(answer, dict), answer
    assert named in answer["error"]


def test_a_lone_surrogate_key_comes_back_as_valid_json(service: Served) -> None:
    answer = _raw(
        service,
        b"POST /say HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b'Content-Length: 13\r\n\r\n{"\\ud800": 1}',
    )
    assert answer.startswith(b"HTTP/1.1 400")
    assert _json_body(answer)["field"] == "\ud800"


def test_a_csv_with_cr_line_ends_is_played(service: Served) -> None:
    csv = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\r0,0,0,0,0\r0.4,0.5,0,0,0.3\r"
    code, answer = post(f"{service.url}/say", {"trajectory": csv})
    assert code == 202, answer
    report = wait_report(service.url, answer["id"])
    assert report["state"] == "done" and report["frames"]["sent"] >= 20


def test_what_uvicorn_refuses_is_json_too(service: Served) -> None:
    answer = _raw(service, b"NOT HTTP AT ALL\r\n\r\n")
    assert answer.startswith(b"HTTP/1.1 400") and _json_body(answer)["error"]
    code, answer, _ = http(f"{service.url}/utterances/%ff%00")
    assert code == 404 and "no utterance" in answer["error"]


# --- 6: speakability before the 202, language switches ------------------------------------


@pytest.mark.parametrize("text", ["😀😀", "...", "\u200b\u200b", "!!!"])
def test_unspeakable_text_is_refused_before_the_202_as_say_refuses_it(
    service: Served, text: str
) -> None:
    code, answer = post(f"{service.url}/say", {"text": text})
    assert code == 400 and answer["field"] == "text"
    with pytest.raises(ValueError) as cli:  # the rule say applies (exit 2)
        check_text(text, "field 'text'", "cs")
    assert answer["error"] == str(cli.value)


def test_a_foreign_word_is_spoken_not_failed(service: Served) -> None:
    code, answer = post(f"{service.url}/say", {"text": "Programuji v C++."})
    assert code == 202
    report = wait_report(service.url, answer["id"])
    assert report["state"] == "done" and report["error"] is None
    phones = [p[0] for p in report["phones"]]
    assert "ʌ" in phones and not any(p.startswith("(") for p in phones)


# --- 7: trajectories parsed away from the event loop ----------------------------------------


def test_a_big_trajectory_is_parsed_in_the_parser_process(service: Served) -> None:
    code, answer = post(f"{service.url}/say", {"trajectory": big_trajectory(900_000)})
    assert code == 202, answer
    post(f"{service.url}/stop")
    children = Path(f"/proc/{service.proc.pid}/task/{service.proc.pid}/children").read_text()
    cmdlines = [
        Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ") for pid in children.split()
    ]
    assert any(b"multiprocessing" in c for c in cmdlines), cmdlines


# --- 8: /live keepalive, the token, Origin, the URL, aborted uploads, the text cap --------


def test_a_live_client_that_talks_keeps_its_keepalive(service: Served) -> None:
    with connect(service.url.replace("http://", "ws://") + "/live", open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        for i in range(3):
            ws.send(json.dumps({"hello": i}))
            time.sleep(0.3)  # each message read on its own, not in one segment with the ping
        # The service reads what it is sent, so it reads (and answers) a ping after it; a
        # server that stops reading misses the client's pongs too, and drops it at 40 s.
        assert ws.ping().wait(10)
        job = post(f"{service.url}/say", {"text": "Ahoj."})[1]["id"]
        while True:
            msg = json.loads(ws.recv(timeout=20))
            if msg["type"] == "utterance" and msg["id"] == job:
                break


def test_text_that_takes_over_the_cap_to_say_is_refused(service: Served) -> None:
    code, answer = post(f"{service.url}/say", {"text": "1234567890 " * 90})  # ~133 s spoken
    assert code == 413 and answer["field"] == "text" and "to say" in answer["error"]


def test_an_aborted_upload_is_one_log_line(service: Served) -> None:
    sock = socket.create_connection(_hostport(service), timeout=10)
    sock.sendall(
        b"POST /say HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b'Content-Length: 1000\r\n\r\n{"text": '
    )
    client_port = sock.getsockname()[1]
    time.sleep(0.5)
    sock.close()
    lines = wait_until(
        lambda: _stderr_lines(service, f":{client_port} POST /say"), 20, "the log line"
    )
    assert len(lines) == 1 and "went away" in lines[0]
    assert not any("Traceback" in line for line in service.stderr)


def test_every_post_say_is_a_log_line(service: Served) -> None:
    before = len(_stderr_lines(service, "POST /say 202"))
    ids = [post(f"{service.url}/say", {"text": t})[1]["id"] for t in ("Raz.", "Dva.", "Tři.")]
    for job in ids:
        wait_report(service.url, job)
    lines = wait_until(
        lambda: _stderr_lines(service, "POST /say 202")[before:] or None, 10, "request lines"
    )
    assert len(lines) == 3 and all(" ms" in line and "127.0.0.1:" in line for line in lines)


def test_quiet_serve_logs_no_request_lines() -> None:
    if not _has_quiet():  # the -q option itself is the CLI's (cli-hardening's -v/-q anywhere)
        pytest.skip("talkinghead has no -q option yet")
    with serve("--idle", "off", cli=("-q",)) as svc:
        assert post(f"{svc.url}/say", {"text": "!!!"})[0] == 400
        assert get(f"{svc.url}/status")["state"] == "idle"
    assert not _stderr_lines(svc, "/say") and not _stderr_lines(svc, "/status")


def _has_quiet() -> bool:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "--help"], capture_output=True, text=True
    )
    return "--quiet" in proc.stdout


TOKEN = "s3cret-hardening"


def test_the_token_comes_from_a_file_and_never_from_argv(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "serve", "--port", "0", "--token", TOKEN],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "TALKINGHEAD_TOKEN" in proc.stderr and "ps" in proc.stderr
    assert TOKEN not in proc.stderr
    path = tmp_path / "token"
    path.write_text(TOKEN + "\n", encoding="utf-8")
    path.chmod(0o600)
    env = {k: v for k, v in os.environ.items() if k != "TALKINGHEAD_TOKEN"}
    with serve("--idle", "off", "--host", "0.0.0.0", "--token-file", str(path), env=env) as svc:
        assert svc.url.startswith("http://127.0.0.1:")  # usable, not http://0.0.0.0
        assert TOKEN.encode() not in Path(f"/proc/{svc.proc.pid}/cmdline").read_bytes()
        assert http(f"{svc.url}/status")[0] == 401
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert http(f"{svc.url}/status", headers=auth)[0] == 200
        # A non-local bind checks Origin too: another site's page holding the token is refused.
        code, answer, _ = http(
            f"{svc.url}/say",
            "POST",
            {"text": "Ahoj."},
            headers={**auth, "Origin": "http://evil.example"},
        )
        assert code == 403 and "evil.example" in answer["error"]
