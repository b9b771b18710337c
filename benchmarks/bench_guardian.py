"""The guardian after ``kill -9``: how long from the kill until every servo is where
``on_exit`` says (neutral, within 3 ticks, torque on), for ``say`` and for ``serve``.

The simulator runs in this process on a pty and is watched directly (every servo's
position and torque, polled each 2 ms on the machine's monotonic clock); the real
``talkinghead say TEXT --bus PTY`` and ``talkinghead serve --bus PTY`` run in their own
processes. Each run waits until the jaw is well open (mid-sentence), sends SIGKILL, and
times (1) the first moment every servo is at neutral with torque on, (2) the end of the
controller's stderr, which the guardian holds until it has confirmed the torque states and
exited. Baseline in the same run: the same kill with the guardian switched off (a killed
controller whose guardian is killed with it): the jaw stays open, torque on; its distance
from neutral 1 s after the kill is reported.

Run: ``.venv/bin/python benchmarks/bench_guardian.py [--runs N]``; the last line is JSON.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from envelope import emit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.config import load_head  # noqa: E402
from sim.pty_server import PtyServer  # noqa: E402
from talkinghead.stages.simulator import server_for_head  # noqa: E402
from tests.harness.guardian import TEXT, guardian_of  # noqa: E402
from tests.harness.serve import post, serve  # noqa: E402

CLI = [sys.executable, "-m", "talkinghead"]
HEAD = load_head()
NEUTRAL = {s.id: s.neutral for s in HEAD.servos}
ARRIVED = 3.0
GUARD_S = 120.0


def _wait_open(server: PtyServer) -> None:
    jaw = server.servos[1]
    end = time.monotonic() + GUARD_S
    while jaw.position < NEUTRAL[1] + 60:
        if time.monotonic() > end:
            raise RuntimeError("the jaw never opened")
        time.sleep(0.002)


def _safe(server: PtyServer) -> bool:
    return all(
        abs(s.position - NEUTRAL[i]) <= ARRIVED and s.torque_enabled
        for i, s in server.servos.items()
    )


def _time_safe(server: PtyServer, killed_at: float, limit: float = 10.0) -> float | None:
    while time.monotonic() - killed_at < limit:
        if _safe(server):
            return time.monotonic() - killed_at
        time.sleep(0.002)
    return None


def _kill(proc: subprocess.Popen[str], server: PtyServer, reader: threading.Thread) -> dict:
    killed = time.monotonic()
    proc.send_signal(signal.SIGKILL)
    safe = _time_safe(server, killed)
    reader.join(GUARD_S)
    done = time.monotonic() - killed
    proc.wait(30)
    return {"safe_s": safe, "guardian_done_s": done}


def _say_run(server: PtyServer, with_guardian: bool) -> dict:
    proc = subprocess.Popen(
        [*CLI, "say", TEXT, "--bus", str(server.path), "--sink", "wav"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert proc.stderr is not None
    stream = proc.stderr
    reader = threading.Thread(target=stream.read, daemon=True)
    reader.start()
    _wait_open(server)
    if with_guardian:
        return _kill(proc, server, reader)
    os.kill(guardian_of(proc.pid), signal.SIGKILL)
    proc.send_signal(signal.SIGKILL)
    reader.join(GUARD_S)
    proc.wait(30)
    time.sleep(1.0)
    jaw = server.servos[1]
    return {"jaw_from_neutral_after_1s": jaw.position - NEUTRAL[1], "torque": jaw.torque_enabled}


def _serve_run(server: PtyServer) -> dict:
    with serve("--bus", str(server.path), "--idle", "off") as served:
        code, answer = post(f"{served.url}/say", {"text": TEXT})
        if code != 202:
            raise RuntimeError(f"POST /say: {code} {answer}")
        _wait_open(server)
        assert served.stderr_reader is not None
        return _kill(served.proc, server, served.stderr_reader)


def _summary(rows: list[dict]) -> dict:
    safe = [r["safe_s"] for r in rows if r["safe_s"] is not None]
    done = [r["guardian_done_s"] for r in rows]
    return {
        "runs": len(rows),
        "reached": len(safe),
        "safe_p50_s": round(float(np.median(safe)), 3) if safe else None,
        "safe_max_s": round(max(safe), 3) if safe else None,
        "within_1s": sum(s <= 1.0 for s in safe),
        "guardian_done_p50_s": round(float(np.median(done)), 3),
        "guardian_done_max_s": round(max(done), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="kills of each (default 5)")
    runs = parser.parse_args().runs
    results: dict[str, object] = {"load_avg_1min": round(os.getloadavg()[0], 2)}
    for name, run in (
        ("say", lambda s: _say_run(s, True)),
        ("serve", _serve_run),
        ("baseline_no_guardian", lambda s: _say_run(s, False)),
    ):
        rows = []
        for _ in range(runs if name != "baseline_no_guardian" else 1):
            server = server_for_head(HEAD, client_in_process=False)
            server.start()
            try:
                rows.append(run(server))
            finally:
                server.stop()
            print(name, rows[-1], flush=True)
        results[name] = rows[0] if name == "baseline_no_guardian" else _summary(rows)
    emit("guardian", results)


if __name__ == "__main__":
    main()
