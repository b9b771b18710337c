"""``scan``: the servos answering on a port, across baud rates and both protocols."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from functools import partial
from typing import Any

from controller import control_table as ct
from controller.bus import FoundServo, PortGone
from controller.dxl import sdk
from controller.dxl.errors import PORT_ERRORS
from controller.dxl.port import DxlPort, open_port
from controller.dxl.protocol import Protocol, protocol
from controller.dxl.serial_port import io_error_reason

DEFAULT_SCAN_BAUDRATES: tuple[int, ...] = (1_000_000, 57_600, 115_200, 2_000_000, 3_000_000)

PROTOCOLS: tuple[int, ...] = (2, 1)
"""The protocols :func:`scan` tries, in order."""

ALL_IDS_1 = tuple(range(0, 253))
"""Protocol 1.0 has no broadcast ping: without ``ids`` a scan pings each of these."""


def scan(
    port: str,
    baudrates: Iterable[int] = DEFAULT_SCAN_BAUDRATES,
    ids: Iterable[int] | None = None,
    latency_ms: float = 16.0,
    protocols: Iterable[int] = PROTOCOLS,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[FoundServo]:
    """Servos answering on ``port`` at each baud rate in each protocol.

    Protocol 2.0: broadcast ping, or ping ``ids``; Protocol 1.0 (no broadcast ping): ping
    ``ids``, or every ID 0..252 (about 253 receive timeouts a rate), except at a rate where
    2.0 servos answered a broadcast ping already: one wire runs one protocol. Each servo
    found is reported with its protocol. ``progress(done, total, what)`` is called as IDs
    are checked (a broadcast ping checks all of them at once; a skipped pass counts as done).
    """
    found: list[FoundServo] = []
    handler = open_port(port, 1_000_000, latency_ms)
    wanted = None if ids is None else list(ids)
    bauds, protos = list(baudrates), [protocol(p) for p in protocols]
    per_pass = len(ALL_IDS_1) if wanted is None else len(wanted)
    total, done = per_pass * len(bauds) * len(protos), 0

    def checked(n: int, what: str) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total, what)

    try:
        for baud in bauds:
            if not handler.setBaudRate(baud):
                raise ValueError(f"baud rate {baud} is not one dynamixel-sdk accepts")
            broadcast_answered = False
            for proto in protos:
                what = f"{baud} baud, protocol {proto.number}.0"
                if not proto.has_broadcast_ping and wanted is None and broadcast_answered:
                    checked(per_pass, what)
                    continue  # a 2.0 bus at this rate: no 1.0 servo shares its wire
                try:
                    answers = _scan_one(handler, proto, wanted, partial(checked, what=what))
                except PORT_ERRORS as exc:
                    why = io_error_reason(exc) or str(exc)
                    raise PortGone(f"port {port} went away during scan ({why})") from None
                broadcast_answered |= proto.has_broadcast_ping and bool(answers)
                for sid, (number, fw) in sorted(answers.items()):
                    name = ct.model_name(number, proto.number)
                    found.append(FoundServo(sid, baud, number, name, fw, proto.number))
    finally:
        with contextlib.suppress(*PORT_ERRORS):
            handler.closePort()
    return found


def _scan_one(
    handler: DxlPort,
    proto: Protocol,
    ids: list[int] | None,
    checked: Callable[[int], None] = lambda n: None,
) -> dict[int, tuple[int, int]]:
    """``{id: (model number, firmware or -1)}`` answering in one protocol at one rate;
    ``checked(n)`` after each ``n`` IDs checked."""
    ph: Any = proto.packet_handler()
    answers: dict[int, tuple[int, int]] = {}
    if ids is None and proto.has_broadcast_ping:
        handler.unlock()
        data, result = ph.broadcastPing(handler)
        if result == sdk.COMM_SUCCESS:
            answers = {int(i): (int(v[0]), int(v[1])) for i, v in data.items()}
        checked(len(ALL_IDS_1))
        handler.unlock()
        return answers
    firmware = proto.register("firmware_version")[0]
    for sid in ALL_IDS_1 if ids is None else ids:
        handler.unlock()
        number, result, _ = ph.ping(handler, sid)
        if result == sdk.COMM_SUCCESS:
            handler.unlock()
            fw, result, _ = ph.read1ByteTxRx(handler, sid, firmware)
            answers[sid] = (int(number), int(fw) if result == 0 else -1)
        checked(1)
    handler.unlock()
    return answers
