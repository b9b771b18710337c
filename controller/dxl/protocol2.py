"""Protocol 2.0 (X series, the PWM servo node): its wire, registers, state and errors.

A status packet's error field is the alert bit (0x80: the servo has a hardware error, read
Hardware Error Status(70)) and an error number in the low seven bits (e-manual, Protocol
2.0 "Status Packet"). REBOOT clears a hardware error; Operating Mode and Max/Min Position
Limit are EEPROM, written with torque off.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import TYPE_CHECKING, Any

from controller import control_table as ct
from controller.bus import ServoError, ServoState
from controller.dxl import sdk
from controller.dxl.protocol import Protocol, decode
from dynamixel import x_series
from dynamixel.protocol2 import crc16

if TYPE_CHECKING:
    from controller.dxl.bus import DynamixelBus
    from controller.dxl.port import DxlPort

REGISTERS: dict[str, tuple[int, int]] = {
    str(spec[0]): (int(spec[1]), int(spec[2])) for spec in x_series.COMMON
}
"""Register name → (address, size) in Protocol 2.0 X-series servos: every field of the one
X-series table (``dynamixel/x_series.py``, the e-Manual's names), plus ``present_load``
(address 126 is Present Current on current-sensing models, same place)."""
REGISTERS["present_load"] = ct.PRESENT_LOAD

STATUS_ERRORS: dict[int, str] = {
    1: "result_fail",
    2: "instruction_error",
    3: "crc_error",
    4: "data_range_error",
    5: "data_length_error",
    6: "data_limit_error",
    7: "access_error",
}
"""The status packet's error numbers (its low seven bits) by fault kind."""

ALERT_BIT = 0x80
"""The status packet's alert bit: the servo has a hardware error."""


class Protocol2(Protocol):
    """Protocol 2.0: header ``FF FF FD 00``, ID, length 2, instruction, error, CRC 2."""

    number = 2
    registers = REGISTERS
    pkt_id = sdk.P2.PKT_ID
    pkt_error = sdk.P2.PKT_ERROR
    pkt_data = sdk.P2.PKT_PARAMETER0 + 1  # the first parameter follows the error byte
    overhead = 11
    tail = 2
    header = b"\xff\xff\xfd\x00"
    state_block = ct.STATE_BLOCK
    has_sync_read = True
    has_fast_read = True
    has_broadcast_ping = True
    eeprom_needs_torque_off = True  # X series: EEPROM writes need Torque Enable = 0

    def status_size(self, data: bytes, i: int) -> int:
        # A fast read's packet (ID 0xFE) included: its CRC covers the whole packet too.
        if i + 11 > len(data):
            return 0
        size = 7 + (data[i + 5] | data[i + 6] << 8)
        if data[i + 7] != 0x55 or size < 11 or i + size > len(data):
            return 0
        crc = data[i + size - 2] | data[i + size - 1] << 8
        return size if crc16(data[i : i + size - 2]) == crc else 0

    def status_error(
        self, error: int, servo: str, op: str, alert_ok: bool = False
    ) -> ServoError | None:
        if error & ALERT_BIT and not alert_ok:
            return ServoError(servo, "hardware_alert", f"{op}: the servo reports a hardware error")
        number = error & 0x7F  # the error number beside the alert bit
        if number:
            kind = STATUS_ERRORS.get(number, f"status_error_{number}")
            return ServoError(servo, kind, f"{op}: status packet error {kind}")
        return None

    def decode_state(self, data: Sequence[int], info: ct.ModelInfo) -> ServoState:
        # Load 2, velocity 4, position 4 (STATE_BLOCK); a fast read's 11th byte: temperature.
        return ServoState(
            position=float(decode(data, 6, 4)),
            velocity=decode(data, 2, 4) * ct.TICKS_PER_S_PER_VELOCITY_UNIT,
            effort=decode(data, 0, 2) / info.effort_full_scale,
            temperature=float(data[10]) if len(data) > 10 else None,
        )

    def rx(self, ph: Any, port: DxlPort) -> tuple[list[int], int]:
        return ph.rxPacket(port, False)

    def ping(self, bus: DynamixelBus, name: str, retries: int | None) -> int:
        tx = bus.tx
        call = partial(tx.ph.ping, tx.port, tx.sid(name))
        return int(tx.call(name, "ping", call, retries=retries))

    def read_alarms(self, bus: DynamixelBus, name: str, retries: int | None, alert_ok: bool) -> int:
        return bus.read_address(name, "hardware_error_status", retries, alert_ok)

    def clear_hardware_error(self, bus: DynamixelBus, name: str) -> str:
        """REBOOT: RAM back to factory values (torque off, goal = present)."""
        tx = bus.tx
        sid = tx.sid(name)

        def call() -> tuple[None, int, int]:
            result, error = tx.ph.reboot(tx.port, sid)
            return None, result, error

        tx.call(name, "reboot", call, retries=bus.setup_retries, alert_ok=True)
        return "rebooted"

    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        # X series: Operating Mode 3 (position control) and Max/Min Position Limit.
        return {
            "operating_mode": ct.POSITION_CONTROL_MODE,
            "max_position_limit": int(high),
            "min_position_limit": int(low),
        }


PROTOCOL_2 = Protocol2()
