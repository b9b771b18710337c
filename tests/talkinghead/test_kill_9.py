"""``kill -9`` of ``say`` and of ``serve`` mid-sentence, as an OOM kill would end them: the
guardian (controller/guardian.py) leaves every servo where the head file's ``on_exit``
says, torque state included, read from the simulator; and where the guardian is killed
too, the X series' Bus Watchdog stops the head and the next run clears it.

The real ``talkinghead say`` / ``serve`` run in their own processes with the real
dynamixel-sdk on the simulator's pty (the simulator in this process, to see the jaw open
before the kill, or ``talkinghead sim --pty`` in its own). Faked: only the sound card (the
WAV sink stands in). Nothing is timed: the guardian's end is the end of the controller's
stderr, which it holds until it exits; the waits are hang guards.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from controller.config import load_head
from sim.pty_server import PtyServer
from sim.watchdog import ERROR_VALUE
from talkinghead.stages.say import SayOptions, say
from talkinghead.stages.simulator import server_for_head
from tests.harness.guardian import GUARD_S, TEXT, guardian_of
from tests.harness.serve import post, serve

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "talkinghead"]
HEAD = load_head()
NEUTRAL = {s.id: s.neutral for s in HEAD.servos}
ARRIVED = 3.0
"""Ticks within which the exit policy's move to neutral counts a servo as there."""


def say_process(port: str, *args: str, verbose: bool = False) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*CLI, *(["-v"] if verbose else []), "say", TEXT, "--bus", port, "--sink", "wav", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def wait_jaw_open(server: PtyServer) -> float:
    """Wait until the jaw is well open (mid-sentence); its position then."""
    jaw = server.servos[1]
    deadline = time.monotonic() + GUARD_S
    while jaw.position < NEUTRAL[1] + 60:
        assert time.monotonic() < deadline, "the jaw never opened"
        time.sleep(0.002)
    return jaw.position


def stderr_to_end(proc: subprocess.Popen[str]) -> str:
    """The controller's stderr to its end: when it comes, its guardian has exited too."""
    assert proc.stderr is not None
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.append(proc.stderr.read()), daemon=True)
    reader.start()
    reader.join(GUARD_S)
    assert not reader.is_alive(), "the guardian never finished"
    proc.wait(30)
    return "".join(out)


def assert_at_neutral(server: PtyServer) -> None:
    where = {i: round(s.position, 1) for i, s in server.servos.items()}
    assert all(abs(where[i] - NEUTRAL[i]) <= ARRIVED for i in where), where
    assert all(s.torque_enabled for s in server.servos.values())  # neutral: torque stays on
    assert {s.read_field("bus_watchdog") for s in server.servos.values()} == {0}


@pytest.fixture
def sim() -> Iterator[PtyServer]:
    server = server_for_head(HEAD, client_in_process=False)
    server.start()
    try:
        yield server
    finally:
        server.stop()


def test_kill_9_of_say_mid_sentence_leaves_every_servo_at_neutral(sim: PtyServer) -> None:
    proc = say_process(str(sim.path))
    assert wait_jaw_open(sim) > NEUTRAL[1] + 60
    proc.send_signal(signal.SIGKILL)
    said = stderr_to_end(proc)
    assert proc.returncode == -signal.SIGKILL
    assert "guardian: the controller" in said and "ended without a clean exit" in said, said
    assert_at_neutral(sim)


def test_kill_9_of_say_with_torque_off_on_exit_leaves_every_servo_limp(
    sim: PtyServer, head_file: Callable[..., Path]
) -> None:
    head = head_file(replace={'on_exit = "neutral"': 'on_exit = "torque_off"'})
    proc = say_process(str(sim.path), "--head", str(head))
    wait_jaw_open(sim)
    proc.send_signal(signal.SIGKILL)
    said = stderr_to_end(proc)
    assert "on_exit: torque_off" in said, said
    assert not any(s.torque_enabled for s in sim.servos.values())


def test_kill_9_of_say_against_talkinghead_sim_pty() -> None:
    """As a user runs it: ``talkinghead sim --pty`` in one process, ``say --bus /dev/pts/N``
    in another, killed one second into the speech (playback runs on the wall clock, so that
    is mid-sentence however slow the machine); the simulator's own statistics at the end."""
    sim = subprocess.Popen([*CLI, "sim", "--pty"], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert sim.stdout is not None
    port = sim.stdout.readline().strip()
    try:
        proc = say_process(port, verbose=True)
        assert proc.stderr is not None
        lines: list[str] = []
        started = threading.Event()

        def read() -> None:
            assert proc.stderr is not None
            for line in proc.stderr:
                lines.append(line)
                if "playback started" in line:
                    started.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        assert started.wait(GUARD_S), "".join(lines)
        time.sleep(1.0)
        proc.send_signal(signal.SIGKILL)
        reader.join(GUARD_S)
        assert not reader.is_alive(), "the guardian never finished"
        said = "".join(lines)
        assert "ended without a clean exit" in said and "on_exit: neutral" in said, said
    finally:
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=30)
    stats = json.loads(out.strip().splitlines()[-1])
    for dxl_id, servo in stats["servos"].items():
        assert abs(servo["present_position"] - NEUTRAL[int(dxl_id)]) <= ARRIVED, servo
        assert servo["torque_enable"] == 1
        assert servo["bus_watchdog"]["value"] == 0
        assert servo["packets"] > 100  # it was speaking: frames went out


def test_kill_9_of_serve_mid_sentence_leaves_every_servo_at_neutral(sim: PtyServer) -> None:
    with serve("--bus", str(sim.path), "--idle", "off") as served:
        code, answer = post(f"{served.url}/say", {"text": TEXT})
        assert code == 202, answer
        wait_jaw_open(sim)
        served.proc.send_signal(signal.SIGKILL)
        assert served.stderr_reader is not None
        served.stderr_reader.join(GUARD_S)
        assert not served.stderr_reader.is_alive(), "the guardian never finished"
        said = "".join(served.stderr)
    assert "ended without a clean exit" in said and "on_exit: neutral" in said, said
    assert_at_neutral(sim)


def test_with_the_guardian_killed_too_the_bus_watchdog_stops_the_head(sim: PtyServer) -> None:
    """Neither the controller nor the guardian left: the servos stop where they are, torque
    on, and refuse goals (what a SIGKILL of both leaves); the next ``say`` clears that."""
    proc = say_process(str(sim.path))
    wait_jaw_open(sim)
    guardian = guardian_of(proc.pid)
    os.kill(guardian, signal.SIGKILL)
    proc.send_signal(signal.SIGKILL)
    stderr_to_end(proc)
    timeout = HEAD.bus.bus_watchdog_ms / 1000.0
    time.sleep(2 * timeout)  # nobody talks to the servos: each has expired by now
    jaw = sim.servos[1]
    assert {s.read_field("bus_watchdog") for s in sim.servos.values()} == {ERROR_VALUE}
    assert all(s.torque_enabled for s in sim.servos.values())
    held = jaw.position
    assert held > NEUTRAL[1] + 20  # stopped open, not brought to neutral
    assert jaw.write_field("goal_position", NEUTRAL[1]) != 0  # goals refused
    time.sleep(timeout)
    assert abs(jaw.position - held) <= 1.0
    result = say(SayOptions(text="Dobrý den.", bus=str(sim.path), sink="wav"))
    assert result.error is None, result.error
    assert {s.read_field("bus_watchdog") for s in sim.servos.values()} == {0}
    assert result.report["torque"]["confirmed"]
    assert abs(jaw.position - NEUTRAL[1]) <= ARRIVED
