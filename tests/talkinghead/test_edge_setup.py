"""A signal during bus setup leaves no servo worse off (issue 19 item 4).

Setup switches an X-series servo's torque off to write its position limits (EEPROM). A
SIGTERM 0, 5, 10 ms after ``say`` locked the port used to leave 1, 3 or 5 of 6 servos limp
that had torque before the run (and, with 20 ms reply jitter, a SIGTERM 1.5 s in left three).
Now whatever way setup ends, each servo it switched off gets its torque back, confirmed.

End to end: a fresh simulator of the default head for each run (its EEPROM at factory
values, so setup really writes the limits), in the test process on a real pty; the head's
torque switched on as ``talkinghead torque on`` does it (its own code path, in process);
``talkinghead say`` in its own process, SIGTERM sent 0, 5, ..., 100 ms after it holds the
port's lock (read from ``/proc/locks``), with and without ``jitter=20ms``. Asserted from the
simulator's own registers: every servo has torque after the run.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from controller.config import load_head
from sim.faults import parse_fault_specs
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import connected
from tests.talkinghead.edge_harness import finish, say_process, signal_after, when_locked

pytestmark = pytest.mark.slow

HEAD = load_head()
DELAYS_MS = tuple(range(0, 101, 5))


def torque_writes(server: Any) -> list[tuple[int, int]]:
    """Every Torque Enable write the simulated servos take, as (ID, value), in order."""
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


def sigterm_after_lock(
    tmp_path: Path, csv: Path, delay_ms: int, faults: list[str]
) -> tuple[int, dict[str, Any] | None, dict[int, bool], list[tuple[int, int]]]:
    """One run; exit status, report, each servo's torque after it, the torque writes."""
    server = server_for_head(HEAD, faults=parse_fault_specs(faults), client_in_process=False)
    path = server.start()
    try:
        with connected(HEAD, path, setup=False) as bus:  # `talkinghead torque on`
            bus.set_torque(True, list(HEAD.names))
        writes = torque_writes(server)
        run = say_process(
            tmp_path / f"report{delay_ms}.json", "--trajectory", str(csv), "--bus", path
        )
        when_locked(run, path)
        signal_after(run, signal.SIGTERM, delay_ms / 1000)
        finish(run)
        after = {sid: s.torque_enabled for sid, s in server.servos.items()}
    finally:
        server.stop()
    return int(run.rc or 0), run.report, after, writes


@pytest.mark.parametrize("faults", [[], ["jitter=20ms"]], ids=["plain", "jitter-20ms"])
def test_sigterm_during_setup_leaves_every_servo_its_torque(
    tmp_path: Path, jaw_csv: Callable[[float], Path], faults: list[str]
) -> None:
    csv = jaw_csv(2.0)
    failures, switched_off = [], 0
    for delay in DELAYS_MS:
        rc, report, after, writes = sigterm_after_lock(tmp_path, csv, delay, faults)
        limp = sorted(HEAD.servos[sid - 1].name for sid, on in after.items() if not on)
        # the runs where the signal found setup with some servo switched off: the ones
        # this is about (the later a signal, the more setup has done)
        switched_off += any(value == 0 for _, value in writes)
        confirmed = (
            report is not None and report["torque"] is not None and report["torque"]["confirmed"]
        )
        if limp or rc != 130 or not confirmed:
            failures.append((delay, rc, limp, None if report is None else report["exit"]))
    assert not failures, failures
    assert switched_off >= 3, switched_off  # setup was caught mid-way in several runs
