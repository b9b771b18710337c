"""Hostile clients of the live service, shared by its tests and ``bench_serve_limits``: raw
sockets that stream a body without end, hold one open, or never finish their headers, and
the service's peak memory as the kernel counts it."""

from __future__ import annotations

import contextlib
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from controller.config import default_head_path
from synthesis.types import PARAMETERS, Trajectory


def vm_hwm_mb(pid: int) -> float:
    """Peak resident memory (VmHWM) of process ``pid``, in MB."""
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    return kb / 1024.0


def torque_off_head() -> Path:
    """A copy of the default head with ``on_exit = "torque_off"`` (in a temporary folder)."""
    text = default_head_path().read_text(encoding="utf-8")
    assert 'on_exit = "neutral"' in text
    path = Path(tempfile.mkdtemp(prefix="th-head-")) / "head.toml"
    path.write_text(text.replace('on_exit = "neutral"', 'on_exit = "torque_off"'), "utf-8")
    return path


def big_trajectory(size: int) -> str:
    """A valid trajectory CSV of about ``size`` bytes (at most; 100 s long)."""
    header = f"t,{','.join(PARAMETERS)}"
    row = len("100.00000") + len(PARAMETERS) * len(",0.000000") + 1
    n = max(2, (size - len(header)) // row)
    t = np.linspace(0.0, 100.0, n)
    values = np.random.default_rng(0).uniform(0, 1, (n, len(PARAMETERS)))
    lines = [header] + [
        f"{ti:09.5f}," + ",".join(f"{v:.6f}" for v in vals)
        for ti, vals in zip(t, values, strict=True)
    ]
    text = "\n".join(lines) + "\n"
    assert len(text) <= size and Trajectory.from_csv(text).duration == 100.0
    return text


def _headers(host: str, port: int, mode: str, length: int = 1_000_000_000) -> bytes:
    framing = (
        f"Content-Length: {length}" if mode == "content-length" else "Transfer-Encoding: chunked"
    )
    return (
        f"POST /say HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
        f"{framing}\r\n\r\n"
    ).encode()


def stream_body(host: str, port: int, mode: str, seconds: float) -> tuple[int | None, int]:
    """POST /say with a 1 GB ``Content-Length`` (``mode="content-length"``) or a chunked body
    (``"chunked"``), sending as fast as the service reads for up to ``seconds`` or until it
    answers. Returns the answer's status (None if none came) and the bytes sent."""
    sock = socket.create_connection((host, port), timeout=30)
    answer: list[bytes] = []

    def read() -> None:
        with contextlib.suppress(OSError):
            while data := sock.recv(65536):
                answer.append(data)
                if b"\r\n\r\n" in b"".join(answer):
                    return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    chunk = b" " * 65536
    sent = 0
    end = time.monotonic() + seconds
    try:
        sock.sendall(_headers(host, port, mode))
        while time.monotonic() < end and reader.is_alive():
            frame = chunk if mode == "content-length" else b"%x\r\n%s\r\n" % (len(chunk), chunk)
            sock.sendall(frame)
            sent += len(chunk)
    except OSError:
        pass  # the service answered and closed: the rest of the body was refused
    reader.join(10)
    sock.close()
    head = b"".join(answer).split(b"\r\n", 1)[0].split()
    return (int(head[1]) if len(head) > 1 else None), sent


@contextlib.contextmanager
def hold_body_open(host: str, port: int) -> Iterator[socket.socket]:
    """A client that sends a POST's headers and a few bytes of its 1000-byte body, and then
    holds the connection open (sending nothing more) for the length of the block."""
    sock = socket.create_connection((host, port), timeout=30)
    try:
        sock.sendall(_headers(host, port, "content-length", 1000) + b'{"text": ')
        time.sleep(0.3)  # the request is in the service's hands
        yield sock
    finally:
        sock.close()
