"""A pause of the whole process is not a hung port (issue 19 item 2: ``kill -STOP``/``-CONT``).

pyserial's ``write`` checks its write timeout *after* a write that went through whole: a
process stopped for a second between the start of a write and that check (``kill -STOP``,
a stalled machine) took its working port for one nobody reads, and the run ended in a bus
fault. :func:`controller.serial_port.write_all` times out only on a port that is not
writable. The pause is simulated by a monotonic clock that jumps 5 s after its first read
(the only thing a stopped process notices); the pty is a real one, read by the test.
"""

from __future__ import annotations

import os
import threading
import tty
from collections.abc import Iterator

import pytest
import serial

from controller import serial_port
from controller.serial_port import write_all


@pytest.fixture
def read_pty() -> Iterator[serial.Serial]:
    """A pty whose other end a thread reads: every write can go through."""
    master, slave = os.openpty()
    tty.setraw(slave)
    ser = serial.Serial(os.ttyname(slave), 1_000_000, timeout=0, write_timeout=1.0)
    done = threading.Event()

    def drain() -> None:
        while not done.is_set():
            try:
                os.read(master, 4096)
            except OSError:
                return

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        yield ser
    finally:
        done.set()
        ser.close()
        os.close(master)
        os.close(slave)


def _clock_that_jumps(monkeypatch: pytest.MonkeyPatch, module: object, by: float) -> None:
    real = module.time.monotonic  # type: ignore[attr-defined]
    calls = {"n": 0}

    def monotonic() -> float:
        calls["n"] += 1
        return real() + (by if calls["n"] > 1 else 0.0)

    monkeypatch.setattr(module.time, "monotonic", monotonic)  # type: ignore[attr-defined]


def test_pyserial_takes_a_pause_for_a_write_timeout(
    read_pty: serial.Serial, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The failure this module exists for, shown on pyserial itself.
    from serial import serialutil

    real = serialutil.Timeout.TIME
    calls = {"n": 0}

    def jumps() -> float:  # Timeout keeps its clock as a class attribute
        calls["n"] += 1
        return real() + (5.0 if calls["n"] > 1 else 0.0)

    monkeypatch.setattr(serialutil.Timeout, "TIME", staticmethod(jumps))
    with pytest.raises(serial.SerialTimeoutException):
        read_pty.write(b"\xff\xff\xfd\x00" * 4)


def test_a_write_across_a_pause_goes_through(
    read_pty: serial.Serial, monkeypatch: pytest.MonkeyPatch
) -> None:
    _clock_that_jumps(monkeypatch, serial_port, 5.0)
    assert write_all(read_pty, b"\xff\xff\xfd\x00" * 4) == 16


def test_a_port_nobody_reads_still_times_out() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    ser = serial.Serial(os.ttyname(slave), 1_000_000, timeout=0)
    try:
        with pytest.raises(serial.SerialTimeoutException):
            for _ in range(100_000):  # the kernel buffer fills long before
                write_all(ser, b"x" * 64, timeout_s=0.2)
    finally:
        ser.close()
        os.close(master)
        os.close(slave)
