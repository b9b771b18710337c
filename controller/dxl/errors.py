"""SDK result codes → :class:`~controller.bus.ServoError`, in one place.

A status packet's own error field is the protocol's to read
(:meth:`controller.dxl.protocol.Protocol.status_error`); this module turns what the SDK
says of the transaction itself (sent, answered, timed out, damaged) into an exception, and
says which of those are worth another attempt.
"""

from __future__ import annotations

import termios

import serial

from controller.bus import ServoError
from controller.dxl import sdk

MISMATCHED_REPLY = -9001
"""Our result code for a reply that parsed but does not fit the request (a read answered
without its data): a late reply to an earlier packet of the same servo. Protocol 2.0 has no
sequence numbers, so this is the one check there is; the SDK would index past its end."""

RESULT_KINDS: dict[int, str] = {
    MISMATCHED_REPLY: "mismatched_reply",
    sdk.COMM_PORT_BUSY: "port_busy",
    sdk.COMM_TX_FAIL: "tx_fail",
    sdk.COMM_RX_FAIL: "rx_fail",
    sdk.COMM_TX_ERROR: "tx_error",
    sdk.COMM_RX_WAITING: "rx_waiting",
    sdk.COMM_RX_TIMEOUT: "timeout",
    sdk.COMM_RX_CORRUPT: "corrupt",
    sdk.COMM_NOT_AVAILABLE: "not_available",
}
"""The SDK's result codes (and :data:`MISMATCHED_REPLY`) by the fault kind they count as."""

RETRYABLE = frozenset({"timeout", "corrupt", "rx_fail", "port_busy", "mismatched_reply"})
"""Kinds another attempt may fix: the reply was lost or damaged, not refused."""

NOT_SENT = frozenset(
    {sdk.COMM_PORT_BUSY, sdk.COMM_TX_FAIL, sdk.COMM_TX_ERROR, sdk.COMM_NOT_AVAILABLE}
)
"""Result codes of a packet that never went out: no reply was expected (none is ledgered)."""

PORT_ERRORS = (serial.SerialException, OSError, termios.error, TypeError)
"""What a vanished port raises inside pyserial and the SDK: termios.error comes from
flushing a closed pty, TypeError from the SDK reading a port pyserial has already closed."""


def result_error(result: int, servo: str, op: str) -> ServoError | None:
    """The :class:`ServoError` an SDK result code stands for (None for success)."""
    if result == sdk.COMM_SUCCESS:
        return None
    kind = RESULT_KINDS.get(result, f"result_{result}")
    return ServoError(servo, kind, f"{op}: {kind.replace('_', ' ')} (SDK code {result})")
