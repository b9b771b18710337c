"""The live service under hostile load (issue 20, items 2, 3, 4 and 7): each figure beside a
baseline measured in the same run.

The real ``talkinghead serve --idle off`` runs in a subprocess (its own simulated bus), driven
over raw sockets and HTTP from this process.

1. *Half-open connections*: the service runs at a file limit of 1,024 (soft and hard); 1,100
   connections send half a request line and stay; then ``POST /stop`` on a new connection:
   its latency (p50, max of 20) beside the same ``/stop`` on the idle service.
2. *Big trajectories*: four clients each POST a 1 MB trajectory CSV in a loop; ``GET
   /status`` latency meanwhile (p50, p99, max of 100) beside ``/status`` on the idle service.
3. *Bodies*: a 1 GB ``Content-Length`` and a chunked body sent flat out for up to 10 s: the
   answer and the service's peak RSS growth (VmHWM, MB).
4. *SIGTERM with a client holding its body open*: seconds from the signal to the process
   gone, and the simulator's torque read-back (``on_exit = "torque_off"``).

Run: ``.venv/bin/python benchmarks/bench_serve_limits.py``; the last line is JSON.
"""

from __future__ import annotations

import os
import resource
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.harness.serve import http, recording_sim, serve  # noqa: E402
from tests.harness.serve_limits import (  # noqa: E402
    big_trajectory,
    hold_body_open,
    stream_body,
    torque_off_head,
    vm_hwm_mb,
)


def file_limit(n: int) -> Any:
    """A ``preexec_fn`` that sets the child's file limit (soft and hard) to ``n``."""
    return lambda: resource.setrlimit(resource.RLIMIT_NOFILE, (n, n))


def latency(url: str, method: str = "GET", body: dict | None = None, n: int = 20) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        code, answer, _ = http(url, method, body, timeout=30)
        out.append(time.perf_counter() - t)
        assert code == 200, answer
    return out


def half_open(host: str, port: int, n: int, threads: int = 8) -> list[socket.socket]:
    """``n`` connections that each send half a request line, opened from ``threads`` threads
    (faster than the header timeout reaps them, so the connection cap is what holds)."""
    socks: list[socket.socket] = []
    lock = threading.Lock()

    def open_some(k: int) -> None:
        for _ in range(k):
            s = socket.create_connection((host, port), timeout=10)
            s.sendall(b"GET /status HT")
            with lock:
                socks.append(s)

    workers = [threading.Thread(target=open_some, args=(n // threads,)) for _ in range(threads)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return socks


def bench_half_open() -> dict[str, Any]:
    with serve("--idle", "off", preexec_fn=file_limit(1024)) as svc:
        host, port = svc.url.removeprefix("http://").split(":")
        base = latency(f"{svc.url}/stop", "POST", {})
        t = time.monotonic()
        socks = half_open(host, int(port), 1100)
        opened_s = time.monotonic() - t
        try:
            fds_during = len(os.listdir(f"/proc/{svc.proc.pid}/fd"))
            loaded = latency(f"{svc.url}/stop", "POST", {})
        finally:
            for s in socks:
                s.close()
        fds = len(os.listdir(f"/proc/{svc.proc.pid}/fd"))
    return {
        "half_open": 1100,
        "file_limit": 1024,
        "stop_idle_p50_ms": float(np.median(base) * 1e3),
        "stop_half_open_p50_ms": float(np.median(loaded) * 1e3),
        "stop_half_open_max_ms": float(max(loaded) * 1e3),
        "ratio_p50": float(np.median(loaded) / np.median(base)),
        "opened_in_s": opened_s,
        "service_fds_during": fds_during,
        "service_fds_after": fds,
    }


def bench_big_csv(plan: bool = True) -> dict[str, Any]:
    body = {"trajectory": big_trajectory(1_000_000), "plan": plan}  # 1 MB, under 1 MiB
    with serve("--idle", "off") as svc:
        base = latency(f"{svc.url}/status", n=100)
        stop = threading.Event()
        posted: list[int] = []

        def client() -> None:
            while not stop.is_set():
                code, _, _ = http(f"{svc.url}/say", "POST", body, timeout=60)
                posted.append(code)
                http(f"{svc.url}/stop", "POST", {}, timeout=60)

        threads = [threading.Thread(target=client, daemon=True) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(1.0)
        loaded = latency(f"{svc.url}/status", n=100)
        stops = latency(f"{svc.url}/stop", "POST", {}, n=50)
        stop.set()
        for t in threads:
            t.join(60)
    return {
        "status_idle_p50_ms": float(np.median(base) * 1e3),
        "status_loaded_p50_ms": float(np.median(loaded) * 1e3),
        "status_loaded_p99_ms": float(np.percentile(loaded, 99) * 1e3),
        "status_loaded_max_ms": float(max(loaded) * 1e3),
        "ratio_p50": float(np.median(loaded) / np.median(base)),
        "stop_loaded_p50_ms": float(np.median(stops) * 1e3),
        "stop_loaded_max_ms": float(max(stops) * 1e3),
        "posts": len(posted),
        "posts_202": posted.count(202),
    }


def bench_bodies() -> dict[str, Any]:
    out: dict[str, Any] = {}
    with serve("--idle", "off") as svc:
        host, port = svc.url.removeprefix("http://").split(":")
        for mode in ("content-length", "chunked"):
            before = vm_hwm_mb(svc.proc.pid)
            status, sent = stream_body(host, int(port), mode, seconds=10.0)
            out[mode] = {
                "status": status,
                "sent_mb": sent / 1e6,
                "vm_hwm_growth_mb": vm_hwm_mb(svc.proc.pid) - before,
            }
    return out


def bench_sigterm() -> dict[str, Any]:
    head = torque_off_head()
    with (
        recording_sim(head) as (server, _rec),
        serve("--head", str(head), "--bus", str(server.path), "--idle", "off") as svc,
    ):
        host, port = svc.url.removeprefix("http://").split(":")
        with hold_body_open(host, int(port)):
            t = time.monotonic()
            svc.proc.send_signal(signal.SIGTERM)
            code = svc.proc.wait(30)
            seconds = time.monotonic() - t
        stats = server.stop()
    torque = [s["torque_enable"] for s in stats["servos"].values()]  # type: ignore[union-attr]
    return {"exit_s": seconds, "exit_code": code, "torque_after": torque}


def main() -> None:
    figures: dict[str, Any] = {}
    figures["half_open"] = h = bench_half_open()
    print(
        f"/stop with 1100 half-open connections at a file limit of 1024: p50 "
        f"{h['stop_half_open_p50_ms']:.1f} ms (max {h['stop_half_open_max_ms']:.1f}), idle "
        f"{h['stop_idle_p50_ms']:.1f} ms"
    )
    figures["big_csv"] = c = bench_big_csv()
    print(
        f"/status while 4 clients POST 1 MB trajectories: p50 {c['status_loaded_p50_ms']:.1f} "
        f"ms, p99 {c['status_loaded_p99_ms']:.1f}, max {c['status_loaded_max_ms']:.1f} (idle "
        f"p50 {c['status_idle_p50_ms']:.1f} ms)"
    )
    figures["bodies"] = b = bench_bodies()
    for mode, row in b.items():
        print(
            f"{mode} body: {row['status']} after {row['sent_mb']:.1f} MB sent; VmHWM "
            f"+{row['vm_hwm_growth_mb']:.1f} MB"
        )
    figures["sigterm"] = s = bench_sigterm()
    print(
        f"SIGTERM with a client holding its body open: gone in {s['exit_s']:.2f} s "
        f"(exit {s['exit_code']}), torque after {s['torque_after']}"
    )
    emit("serve_limits", figures)


if __name__ == "__main__":
    main()
