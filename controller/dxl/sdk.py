"""The one place that imports ``dynamixel_sdk``: the names the driver uses, re-exported.

The rest of :mod:`controller.dxl` imports these from here, so a change of SDK (or of its
version's names) touches one file. The protocol modules take their wire offsets from
``P1``/``P2``, the SDK's own packet layouts.
"""

from __future__ import annotations

from dynamixel_sdk import (
    BROADCAST_ID,
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_RX_WAITING,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
    INST_PING,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)
from dynamixel_sdk import protocol1_packet_handler as P1
from dynamixel_sdk import protocol2_packet_handler as P2

__all__ = [
    "BROADCAST_ID",
    "COMM_NOT_AVAILABLE",
    "COMM_PORT_BUSY",
    "COMM_RX_CORRUPT",
    "COMM_RX_FAIL",
    "COMM_RX_TIMEOUT",
    "COMM_RX_WAITING",
    "COMM_SUCCESS",
    "COMM_TX_ERROR",
    "COMM_TX_FAIL",
    "INST_PING",
    "P1",
    "P2",
    "GroupSyncWrite",
    "PacketHandler",
    "PortHandler",
]
