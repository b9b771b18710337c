"""Harness of the edge tests (issue 19): ``talkinghead say`` run as a user runs it, in its own
process, and signalled from outside at chosen instants.

- :func:`say_process` starts ``talkinghead -v say ... --report R`` and collects its stderr in
  a thread (the pipe never fills);
- :func:`when_playing` waits for its log line ``playback started``; :func:`when_locked`
  for the moment it holds the port's ``flock`` (read from ``/proc/locks``, as the port-in-use
  message does);
- :func:`finish` waits for the exit and reads the report.

Instants are measured from those events on this machine's clock; what a test asserts is
never a time: the exit status, the report, and the simulator's own registers (its stats or,
with the simulator in the test process, its servos). ``tools/measure_head.py`` runs the
same scenarios to quote their figures.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.serial_port import lock_holder

ROOT = Path(__file__).resolve().parents[2]
AX_HEAD = ROOT / "controller" / "heads" / "ax12-mouth.toml"

LONG_TEXT = (
    "Dobrý den, vítejte u nás. Dnes vám povím krátký příběh o malém městě, kde lidé žili "
    "klidně a spokojeně. Každé ráno chodili do práce a večer se vraceli domů ke svým rodinám."
)
"""Three sentences, about ten seconds of speech: long enough for every instant tested."""

START_TIMEOUT_S = 120.0
"""How long a run may take to reach the awaited event (a loaded machine, espeak-ng's start)."""


@dataclass
class SayRun:
    """One ``say`` process: its stderr lines as they come, and, once finished, its exit
    status and report (``None`` if none was written)."""

    proc: subprocess.Popen[str]
    report_path: Path
    stderr: list[str] = field(default_factory=list)
    playing: threading.Event = field(default_factory=threading.Event)
    rc: int | None = None
    report: dict[str, Any] | None = None

    @property
    def log(self) -> str:
        """Everything it wrote to stderr so far."""
        return "".join(self.stderr)


def say_process(report: Path, *args: str, env: dict[str, str] | None = None) -> SayRun:
    """Start ``talkinghead -v say ARGS --report REPORT`` in its own process."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "talkinghead", "-v", "say", *args, "--report", str(report)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, **(env or {})},
    )
    run = SayRun(proc, report)

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            run.stderr.append(line)
            if "playback started" in line:
                run.playing.set()

    threading.Thread(target=read, daemon=True).start()
    out = proc.stdout
    threading.Thread(target=lambda: out.read() if out else None, daemon=True).start()
    return run


def when_playing(run: SayRun, timeout: float = START_TIMEOUT_S) -> None:
    """Return once the run logs ``playback started`` (AssertionError if it never does)."""
    if not run.playing.wait(timeout):
        run.proc.kill()
        raise AssertionError(f"say never started playing; stderr:\n{run.log}")


def when_locked(run: SayRun, port: str, timeout: float = START_TIMEOUT_S) -> None:
    """Return as soon as the run holds the exclusive lock on ``port`` (polled every 0.2 ms)."""
    deadline = time.monotonic() + timeout
    while lock_holder(port) != run.proc.pid:
        if run.proc.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"say never locked {port}; stderr:\n{run.log}")
        time.sleep(0.0002)


def signal_after(run: SayRun, sig: int, delay_s: float) -> None:
    """Send ``sig`` to the run ``delay_s`` seconds from now (now if 0)."""
    if delay_s > 0:
        time.sleep(delay_s)
    run.proc.send_signal(sig)


def pause(proc: subprocess.Popen[str], seconds: float) -> None:
    """``kill -STOP`` the process, wait ``seconds``, ``kill -CONT`` it (a stalled machine)."""
    proc.send_signal(signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        proc.send_signal(signal.SIGCONT)


def finish(run: SayRun, timeout: float = 120.0) -> SayRun:
    """Wait for the run to exit; its status and report filled in."""
    try:
        run.rc = run.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        run.proc.kill()
        run.proc.wait(10)
        raise AssertionError(f"say did not exit within {timeout:g} s; stderr:\n{run.log}") from None
    time.sleep(0.05)  # the stderr reader's last lines
    if run.report_path.exists():
        run.report = json.loads(run.report_path.read_text(encoding="utf-8"))
    return run
