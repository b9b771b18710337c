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

import contextlib
import dataclasses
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

from controller.config import HeadConfig, load_head
from controller.dxl.serial_port import lock_holder
from sim.faults import parse_fault_specs
from synthesis.types import Trajectory
from talkinghead.stages.bus import connected
from talkinghead.stages.simulator import server_for_head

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


# --- scenarios shared by the tests and tools/measure_head.py -------------------------------


def swing_then_open(path: Path, seconds: float) -> Path:
    """A trajectory CSV: the mouth swings a little (jaw 0 .. 0.3 at 1.5 Hz, lips and upper
    lip with it) for 2 s, then opens wide and stays open to ``seconds``. A pause from about
    1 s on lands mid-swing and resumes where the mouth should be wide open: without the
    limiter's restart, one frame would jump there (the jaw 360 ticks on the default head,
    130 on the AX head, against 60 and 30 a frame)."""
    t = np.arange(0.0, seconds + 1e-9, 0.01)
    swing = 0.15 - 0.15 * np.cos(2 * np.pi * 1.5 * t)
    jaw = np.where(t < 2.0, swing, np.clip(swing[200] + (t - 2.0) / 0.3, 0.0, 1.0))
    values = np.zeros((t.size, 4))
    values[:, 0] = jaw  # lip_opening
    values[:, 2] = 0.5 * jaw  # upper_lip_raise
    values[:, 3] = jaw  # jaw_rotation
    Trajectory(t, values).to_csv(path)
    return path


def open_jaw_csv(path: Path, seconds: float = 7.0) -> Path:
    """A trajectory CSV: the jaw opens at 0.5 s and is held open to the end (a jammed jaw
    overloads)."""
    t = np.arange(0.0, seconds + 1e-9, 0.01)
    values = np.zeros((t.size, 4))
    values[:, 3] = np.clip((t - 0.5) / 0.3, 0.0, 1.0)
    Trajectory(t, values).to_csv(path)
    return path


def torque_writes(server: Any) -> list[tuple[int, int]]:
    """Every Torque Enable write the simulated servos take from now on, as (ID, value)."""
    rows: list[tuple[int, int]] = []
    lock = threading.Lock()
    for servo in server.servos.values():
        original = servo.on_write

        def on_write(fields: list[Any], servo: Any = servo, original: Any = original) -> None:
            original(fields)
            if any(f.name == "torque_enable" for f in fields):
                with lock:
                    rows.append((servo.id, int(servo.table.get("torque_enable"))))

        servo.on_write = on_write
    return rows


@dataclass
class SetupSignalled:
    """One ``say`` signalled during setup: its run, each servo's torque after it (by ID, the
    simulator's own register), the Torque Enable writes the servos took during it."""

    run: SayRun
    torque_after: dict[int, bool]
    writes: list[tuple[int, int]]


def sigterm_after_lock(
    report: Path, csv: Path, delay_s: float, faults: list[str], head: HeadConfig | None = None
) -> SetupSignalled:
    """A fresh simulator of ``head`` (factory EEPROM: setup writes the limits), torque on as
    ``talkinghead torque on`` does it, then ``say --trajectory CSV`` SIGTERMed ``delay_s``
    after it locked the port."""
    head = head or load_head()
    server = server_for_head(head, faults=parse_fault_specs(faults), client_in_process=False)
    path = server.start()
    try:
        with connected(head, path, setup=False) as bus:  # `talkinghead torque on`
            bus.set_torque(True, list(head.names))
        writes = torque_writes(server)
        run = say_process(report, "--trajectory", str(csv), "--bus", path)
        when_locked(run, path)
        signal_after(run, signal.SIGTERM, delay_s)
        finish(run)
        after = {sid: bool(s.torque_enabled) for sid, s in server.servos.items()}
    finally:
        server.stop()
    return SetupSignalled(run, after, writes)


def say_on_sim(
    report: Path, head: Path, *say_args: str, faults: list[str] | None = None
) -> tuple[SayRun, dict[str, Any]]:
    """``say ARGS`` over a simulator of ``head`` in this process (plus ``faults``); the
    finished run and the simulator's statistics."""
    server = server_for_head(head, faults=parse_fault_specs(faults or []), client_in_process=False)
    path = server.start()
    try:
        run = finish(say_process(report, *say_args, "--bus", path, "--head", str(head)))
    finally:
        stats = server.stop()
    return run, stats


def limp_in_sim(stats: dict[str, Any], servo_id: int) -> bool:
    """The simulator's truth: no torque (Torque Enable 0, or 1.0's Torque Limit 0) or an alarm."""
    servo = stats["servos"][str(servo_id)]
    return not servo["torque_enable"] or servo["hardware_error_status"] != 0


@contextlib.contextmanager
def flapping(
    server: Any, servo_id: int, silent_s: float = 0.3, every_s: float = 1.0, after_s: float = 1.0
) -> Iterator[None]:
    """Inside the block, servo ``servo_id`` of ``server`` is silent ``silent_s`` of every
    ``every_s`` seconds from ``after_s`` on (a loose connector): the simulator's silent
    window (``silent_at`` / ``silent_for``) moved on by a thread."""
    servo = server.servos[servo_id]
    stop = threading.Event()

    def flap() -> None:
        if stop.wait(after_s):
            return
        while not stop.is_set():
            with servo.lock:
                since = servo.clock.now() - servo.epoch
                servo.set_faults(
                    dataclasses.replace(servo.faults, silent_at=since, silent_for=silent_s)
                )
            stop.wait(every_s)

    thread = threading.Thread(target=flap, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(5)
