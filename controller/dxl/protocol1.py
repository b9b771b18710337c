"""Protocol 1.0 (AX-12A, AX-18A, MX-28): its wire, registers, state and error byte.

Protocol 1.0 has no Hardware Error Status register: a servo's alarms ride on every status
packet's error byte, in the same bit positions as the X series' register
(``ct.ALARM_BITS_1``), so ``hardware_error_status`` reads that byte. There is no REBOOT:
an overload alarm is cleared by writing Torque Limit(34) back to Max Torque(14). Joint mode
is CW/CCW Angle Limit not both 0. There is no sync read and no broadcast ping.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from controller import control_table as ct
from controller.bus import ServoError, ServoState
from controller.dxl import sdk
from controller.dxl.protocol import Protocol, decode
from dynamixel.protocol1 import checksum

if TYPE_CHECKING:
    from controller.dxl.bus import DynamixelBus
    from controller.dxl.port import DxlPort

STATUS_ERRORS_1: dict[int, str] = {
    0x02: "data_limit_error",  # Angle Limit Error: a goal outside CW..CCW Angle Limit
    0x08: "data_range_error",  # Range Error (also a locked EEPROM, a read-only field)
    0x10: "crc_error",  # Checksum Error
    0x40: "instruction_error",
}
"""Error-byte bits that are not alarms (those are ``ct.ALARM_BITS_1``), by fault kind."""


class Protocol1(Protocol):
    """Protocol 1.0: header ``FF FF``, ID, length, error, parameters, checksum."""

    number = 1
    registers = ct.REGISTERS_1
    pkt_id = sdk.P1.PKT_ID
    pkt_error = sdk.P1.PKT_ERROR
    pkt_data = sdk.P1.PKT_PARAMETER0
    overhead = 6  # header 2, ID, length, error, checksum
    tail = 1
    header = b"\xff\xff"
    state_block = ct.STATE_BLOCK_1
    has_sync_read = False
    has_fast_read = False
    has_broadcast_ping = False
    # AX/MX: only Lock(47) locks the EEPROM; torque may stay on while the limits are written.
    eeprom_needs_torque_off = False

    def status_size(self, data: bytes, i: int) -> int:
        if i + 6 > len(data):
            return 0
        size = 4 + data[i + 3]
        if data[i + 3] < 2 or i + size > len(data):
            return 0
        return size if checksum(data[i + 2 : i + size - 1]) == data[i + size - 1] else 0

    def status_error(
        self, error: int, servo: str, op: str, alert_ok: bool = False
    ) -> ServoError | None:
        if error & ct.ALARM_BITS_1 and not alert_ok:
            names = ",".join(ct.hardware_error_names(error & ct.ALARM_BITS_1))
            return ServoError(
                servo, "hardware_alert", f"{op}: the servo reports an alarm ({names})"
            )
        for bit, kind in STATUS_ERRORS_1.items():
            if error & bit:
                return ServoError(servo, kind, f"{op}: status packet error {kind}")
        return None

    def decode_state(self, data: Sequence[int], info: ct.ModelInfo) -> ServoState:
        # Position 2, speed 2, load 2; the direction of speed and load in bit 10.
        return ServoState(
            position=float(decode(data, 0, 2, signed=False)),
            velocity=ct.from_direction_bit(decode(data, 2, 2, False)) * info.velocity_unit,
            effort=ct.from_direction_bit(decode(data, 4, 2, False)) / info.effort_full_scale,
        )

    def rx(self, ph: Any, port: DxlPort) -> tuple[list[int], int]:
        return ph.rxPacket(port)

    def ping(self, bus: DynamixelBus, name: str, retries: int | None) -> int:
        """PING (its status has no data), then READ Model Number(0).

        The SDK's ``ping`` makes both in one call, two expected replies; made one by one,
        each is ledgered as the simulator counts it. Alarm bits are still an answer.
        """
        tx = bus.tx
        packet = [0] * 6
        packet[sdk.P1.PKT_ID] = tx.sid(name)
        packet[sdk.P1.PKT_LENGTH] = 2
        packet[sdk.P1.PKT_INSTRUCTION] = sdk.INST_PING

        def call() -> tuple[None, int, int]:
            _, result, error = tx.ph.txRxPacket(tx.port, list(packet))
            return None, result, error

        tx.call(name, "ping", call, retries=retries, alert_ok=True)
        return bus.read_register(name, "model_number", retries=retries, alert_ok=True)

    def read_alarms(self, bus: DynamixelBus, name: str, retries: int | None, alert_ok: bool) -> int:
        """The error byte's alarm bits, from a one-byte READ (always ``alert_ok``: the
        alarms are what is asked)."""
        del alert_ok
        address, size = self.register("present_temperature")
        reader = bus.tx.reader(name, address, size)

        def call() -> tuple[int, int, int]:
            _data, result, error = reader()
            return error & ct.ALARM_BITS_1, result, error

        return int(bus.tx.call(name, "read alarms", call, retries, alert_ok=True))

    def clear_hardware_error(self, bus: DynamixelBus, name: str) -> str:
        """No REBOOT: Torque Limit(34) is written back to Max Torque(14), which clears an
        overload alarm (an overheating one stays until the motor has cooled)."""
        retries = bus.setup_retries
        # Torque off first: with Torque Enable still 1 the horn would drive to the goal it
        # had before the alarm the moment Torque Limit is back (recovery sets the goal to
        # where the horn is, then turns torque on).
        bus.write_register(name, "torque_enable", 0, retries=retries, alert_ok=True)
        top = bus.read_register(name, "max_torque", retries=retries, alert_ok=True)
        bus.write_register(name, "torque_limit", top, retries=retries, alert_ok=True)
        return f"torque off, torque limit written back to {top}"

    def limit_registers(self, low: int, high: int) -> dict[str, int]:
        # Joint mode is CW/CCW Angle Limit not both 0 (min < max makes sure of it).
        return {"cw_angle_limit": int(low), "ccw_angle_limit": int(high)}

    def limp_reason(self, bus: DynamixelBus, name: str, retries: int | None) -> str:
        # An alarm shutdown sets Torque Limit(34) to 0 and leaves Torque Enable at 1.
        if bus.read_register(name, "torque_limit", retries=retries, alert_ok=True) == 0:
            return "Torque Limit(34) is 0"
        return ""


PROTOCOL_1 = Protocol1()
