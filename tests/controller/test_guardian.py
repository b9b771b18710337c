"""The guardian process (controller/guardian.py, takeover.py) around a stand-in controller:
a small Python process that drives the simulated head over a real pty with the real
dynamixel-sdk (the jaw opened, torque on), arms a real guardian and then ends as a test
says: a clean release, ``kill -9``, Ctrl-C to its process group, or before arming.

Nothing is timed: a test waits for the guardian's end by reading the controller's stderr
to its end (the guardian holds it until it exits), with a hang guard.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller.config import head_from_dict, load_head
from controller.guardian import CLEAN_EXIT, Link, head_to_dict
from controller.serial_port import open_exclusive
from sim.pty_server import PtyServer
from talkinghead.commands.sim_setup import server_for_head

HEAD = load_head()
ROOT = Path(__file__).resolve().parents[2]
OPEN_JAW = 2250

CONTROLLER = """
import sys, time
from controller.config import load_head
from controller.dynamixel import DynamixelBus
from controller.guardian import Guardian
port, on_exit, mode = sys.argv[1:4]
head = load_head().with_bus(port=port, latency_timer_ms=8.0, on_exit=on_exit)
guardian = Guardian.spawn()
bus = None
if mode != "no-bus":
    bus = DynamixelBus(head, torque_off_on_close=False)
    bus.connect()
    bus.set_torque(True)
    for _ in range(100):  # the jaw goes open, a frame at a time, as a controller's would
        bus.write_goals({"jaw": min({open_jaw}, 2048 + 40 * (_ + 1))})
        states = bus.read_states()
        time.sleep(0.02)
        if abs(states["jaw"].position - {open_jaw}) <= 2:
            break
if mode != "unarmed":
    guardian.arm(head)
print(guardian.pid, flush=True)
command = sys.stdin.readline().strip()
if command == "release":
    bus.close(torque_off=False)
    guardian.release()
elif command == "unarmed":
    guardian.release()
else:
    time.sleep(600)  # to be killed
""".replace("{open_jaw}", str(OPEN_JAW))


class Controller:
    """The stand-in controller process; ``lines`` collects its (and its guardian's) stderr."""

    def __init__(self, port: str, on_exit: str = "neutral", mode: str = "bus") -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", CONTROLLER, port, on_exit, mode],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            start_new_session=True,  # its own process group, as a shell gives a command
        )
        assert self.proc.stdout is not None and self.proc.stderr is not None
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.guardian_pid = int(self.proc.stdout.readline())

    def _read(self) -> None:
        assert self.proc.stderr is not None
        self.lines.extend(self.proc.stderr)

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def guardian_done(self, timeout: float = 120.0) -> str:
        """Wait until the guardian has exited (stderr's end: a hang guard, not a timing)."""
        self._reader.join(timeout)
        assert not self._reader.is_alive(), "the guardian did not finish"
        self.proc.wait(30)
        return "".join(self.lines)


@pytest.fixture
def sim() -> Iterator[PtyServer]:
    server = server_for_head(HEAD)
    server.start()
    try:
        yield server
    finally:
        server.stop()


def positions(server: PtyServer) -> dict[int, float]:
    return {i: s.position for i, s in server.servos.items()}


def torques(server: PtyServer) -> dict[int, bool]:
    return {i: s.torque_enabled for i, s in server.servos.items()}


def test_the_head_survives_the_round_trip_to_the_guardian() -> None:
    for head in (HEAD, load_head(Path(HEAD.source).parent / "ax12-mouth.toml")):
        back = head_from_dict(head_to_dict(head), head.source)
        assert (back.name, back.bus, back.servos, back.idle) == (
            head.name,
            head.bus,
            head.servos,
            head.idle,
        )


def test_the_link_tells_a_clean_exit_from_a_death() -> None:
    read, write = os.pipe()
    os.write(write, b'{"head": 1}\n' + CLEAN_EXIT + b"\n")
    link = Link(read, None)
    assert link.line() == b'{"head": 1}' and link.line() == CLEAN_EXIT
    os.close(write)
    assert link.line() is None  # end of file: nothing more
    read, write = os.pipe()
    os.write(write, b"config\nexit\n")
    os.close(write)
    dead = Link(read, -1)  # gone before the pidfd was opened: what it wrote still counts
    assert dead.line() == b"config" and dead.line() == b"exit" and dead.line() is None


@pytest.mark.parametrize("action", ["neutral", "torque_off"])
def test_after_a_kill_the_guardian_carries_out_on_exit(sim: PtyServer, action: str) -> None:
    controller = Controller(sim_path(sim), action)
    assert abs(sim.servos[1].position - OPEN_JAW) <= 2
    os.kill(controller.proc.pid, signal.SIGKILL)
    said = controller.guardian_done()
    assert "ended without a clean exit" in said, said
    if action == "neutral":
        assert all(abs(p - 2048) <= 3 for p in positions(sim).values()), positions(sim)
        assert all(torques(sim).values())
    else:
        assert not any(torques(sim).values())
    # It took the port and gave it back, watchdog off: the next controller finds it free.
    assert {s.read_field("bus_watchdog") for s in sim.servos.values()} == {0}
    open_exclusive(sim_path(sim), 1_000_000).close()


def test_ctrl_c_to_the_controllers_process_group_does_not_reach_the_guardian(
    sim: PtyServer,
) -> None:
    controller = Controller(sim_path(sim))
    os.killpg(controller.proc.pid, signal.SIGINT)  # as the terminal sends it
    said = controller.guardian_done()
    assert controller.proc.returncode != 0  # KeyboardInterrupt: no clean exit
    assert "ended without a clean exit" in said, said
    assert abs(sim.servos[1].position - 2048) <= 3


def test_a_clean_release_leaves_the_head_to_the_controller(sim: PtyServer) -> None:
    controller = Controller(sim_path(sim))
    controller.send("release")
    said = controller.guardian_done()
    assert controller.proc.returncode == 0 and "guardian" not in said, said
    assert abs(sim.servos[1].position - OPEN_JAW) <= 2  # as the controller left it


def test_a_controller_that_never_armed_it_leaves_nothing_to_guard(sim: PtyServer) -> None:
    controller = Controller(sim_path(sim), mode="unarmed")
    os.kill(controller.proc.pid, signal.SIGKILL)
    said = controller.guardian_done()
    assert "guardian" not in said, said
    assert abs(sim.servos[1].position - OPEN_JAW) <= 2


def test_a_port_someone_else_holds_is_left_to_them(sim: PtyServer) -> None:
    port = sim_path(sim)
    holder = open_exclusive(port, 1_000_000)  # a new controller got there first
    try:
        controller = Controller(port, mode="no-bus")
        os.kill(controller.proc.pid, signal.SIGKILL)
        said = controller.guardian_done()
    finally:
        holder.close()
    assert f"held by pid {os.getpid()}" in said and "nothing done" in said, said


def sim_path(server: PtyServer) -> str:
    path = server.path
    assert path is not None
    return path
