"""Test harness of the live service: the real ``talkinghead serve`` in a subprocess, and a
simulator in the test process whose servos record every Goal Position they are sent.

The recording is taken on the device side (the simulated servo's own write hook, with the
machine's monotonic clock, which the service process shares), so a test sees what reached
the wire, not what the service says it sent.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.config import load_head
from sim import PtyServer, SimServo
from talkinghead.report import Report
from talkinghead.stages.simulator import server_for_head

ROOT = Path(__file__).resolve().parents[2]

REPORT_KEYS = set(Report.__required_keys__)
"""The keys of a ``say --report`` (:class:`talkinghead.report.Report`, its schema)."""


@dataclass
class Served:
    """A running service: its URL and process."""

    url: str
    proc: subprocess.Popen[str]
    stderr: list[str] = field(default_factory=list)
    stderr_reader: threading.Thread | None = None  # ends when every writer (a guardian too) has


@contextlib.contextmanager
def serve(
    *args: str,
    env: dict[str, str] | None = None,
    timeout: float = 90.0,
    preexec_fn: Any = None,
    cli: tuple[str, ...] = (),
) -> Iterator[Served]:
    """Run ``talkinghead CLI serve --port 0 ARGS``; yields once its URL line is out."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "talkinghead", *cli, "serve", "--port", "0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, **(env or {})},
        preexec_fn=preexec_fn,
    )
    assert proc.stdout is not None and proc.stderr is not None
    errors: list[str] = []
    stderr_reader = threading.Thread(target=lambda: errors.extend(proc.stderr), daemon=True)
    stderr_reader.start()
    line: list[str] = []
    reader = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if not line or not line[0].startswith("http://"):
        proc.kill()
        proc.wait(10)
        raise AssertionError(f"serve printed no URL: {line!r}; stderr: {''.join(errors)}")
    served = Served(line[0].strip(), proc, errors, stderr_reader)
    try:
        yield served
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)


def http(
    url: str,
    method: str = "GET",
    body: bytes | str | dict[str, Any] | None = None,
    headers: dict[str, str] | None = None,
    timeout: float = 10.0,
) -> tuple[int, dict[str, Any] | str, dict[str, str]]:
    """One request: status, JSON (or text) body, headers. Never raises for 4xx/5xx."""
    import urllib.error
    import urllib.request

    hdrs = dict(headers or {})
    data: bytes | None
    if isinstance(body, dict):
        data = json.dumps(body).encode()
        hdrs.setdefault("Content-Type", "application/json")
    else:
        data = body.encode() if isinstance(body, str) else body
    req = urllib.request.Request(url, data, hdrs, method=method)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            status, raw, got = r.status, r.read(), {k.lower(): v for k, v in r.headers.items()}
    except urllib.error.HTTPError as exc:
        status, raw, got = exc.code, exc.read(), {k.lower(): v for k, v in exc.headers.items()}
    try:
        return status, json.loads(raw), got
    except (json.JSONDecodeError, UnicodeDecodeError):
        return status, raw.decode("latin-1"), got


def post(url: str, body: dict[str, Any] | None = None, timeout: float = 10.0) -> tuple[int, Any]:
    """POST a JSON body; status and JSON answer."""
    status, answer, _ = http(url, "POST", body if body is not None else {}, timeout=timeout)
    return status, answer


def get(url: str) -> Any:
    """GET a JSON document, asserting 200."""
    status, answer, _ = http(url)
    assert status == 200, answer
    return answer


def wait_until(cond: Any, timeout: float, what: str, poll: float = 0.05) -> Any:
    """Poll ``cond()`` until truthy; its value, or an AssertionError naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(poll)


def wait_report(url: str, job_id: str, timeout: float = 60.0) -> dict[str, Any]:
    """The utterance's report once it is final."""

    def final() -> dict[str, Any] | None:
        rep = get(f"{url}/utterances/{job_id}")
        return rep if rep["state"] in ("done", "stopped", "failed", "cancelled") else None

    return dict(wait_until(final, timeout, f"utterance {job_id} to finish", poll=0.1))


def frames_spanned(times: np.ndarray, period: float) -> np.ndarray:
    """How many frame periods each step between goals received at ``times`` (n,) may span
    (n - 1, 1): the most the limiter allows a step is its rate over that many periods.

    A frame goes out anywhere in its slot (late, not skipped, up to a period), so two sent
    ``g`` seconds apart are at most ``floor(g / period) + 1`` frames apart; the simulator
    stamps a goal when it handles it, a few milliseconds late on a loaded machine.
    """
    receipt_slack = 0.005
    gaps = np.diff(np.asarray(times, dtype=np.float64))
    return (np.floor((gaps + receipt_slack) / period) + 1.0)[:, None]


class GoalRecorder:
    """Every Goal Position written to the simulated servos: (monotonic time, id, ticks)."""

    def __init__(self, server: PtyServer) -> None:
        self.rows: list[tuple[float, int, int]] = []
        self._lock = threading.Lock()
        for servo in server.servos.values():
            self._wrap(servo)

    def _wrap(self, servo: SimServo) -> None:
        original = servo.on_write

        def on_write(fields: list[Any]) -> None:
            original(fields)
            if any(f.name == "goal_position" for f in fields):
                goal = servo.table.get("goal_position")
                with self._lock:
                    self.rows.append((time.monotonic(), servo.id, int(goal)))

        servo.on_write = on_write  # type: ignore[method-assign]

    def series(self, servo_id: int, since: float = -np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Times (n,) and goals (n,) of one servo after ``since``."""
        with self._lock:
            rows = [(t, g) for t, i, g in self.rows if i == servo_id and t >= since]
        if not rows:
            return np.zeros(0), np.zeros(0)
        arr = np.array(rows, dtype=np.float64)
        return arr[:, 0], arr[:, 1]


@contextlib.contextmanager
def recording_sim(
    head: Path | None = None, **faults: Any
) -> Iterator[tuple[PtyServer, GoalRecorder]]:
    """The head's servos on a pty in this process, recording the goals they receive."""
    kwargs: dict[str, Any] = {"client_in_process": False}
    if faults:
        from sim import BusFaults, FaultConfig

        kwargs["faults"] = FaultConfig(bus=BusFaults(**faults))
    server = server_for_head(head, **kwargs)
    recorder = GoalRecorder(server)
    server.start()
    try:
        yield server, recorder
    finally:
        server.stop()


def wobble_csv(seconds: float = 4.0) -> str:
    """A jaw swinging at 2 Hz between 0.1 and 0.9 (lips following), ``seconds`` long."""
    t = np.arange(0.0, seconds, 0.01)
    jaw = 0.5 + 0.4 * np.sin(2 * np.pi * 2.0 * t)
    rows = ["t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"]
    rows += [f"{a:.3f},{0.6 * j:.4f},0,0.1,{j:.4f}" for a, j in zip(t, jaw, strict=True)]
    return "\n".join(rows) + "\n"


def frames(recorder: GoalRecorder, since: float, until: float = np.inf) -> tuple[np.ndarray, ...]:
    """Per-frame goals of every servo (n, m) in head order, and the frame times (n,)."""
    series = [recorder.series(s.id, since) for s in load_head().servos]
    n = min(len(t) for t, _ in series)
    times = series[0][0][:n]
    keep = times <= until
    goals = np.stack([g[:n] for _, g in series], axis=1)[keep]
    return times[keep], goals
