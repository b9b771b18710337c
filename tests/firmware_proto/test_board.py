"""The board start-up path (board.py, hal_board.py) against a fake ``machine`` module.

No board is attached here, so the one boundary that cannot run, MicroPython's ``machine``
module (UART, PWM, Pin registers), is replaced by a recording fake: everything above it, the
config file, the EEPROM file, the half-duplex direction pin handling and the node, is the
real code. Portable: runs under CPython and, through test_micropython.py, under MicroPython.
"""
# ruff: noqa: RUF012, UP031, SIM105 - MicroPython has no ClassVar, no contextlib

import json
import os
import sys

import pytest

from dynamixel import protocol2 as p
from firmware_proto.config import ConfigError
from firmware_proto.hal_sim import SimClock


class FakePin:
    OUT = 1
    IN = 0

    def __init__(self, number, mode=None, value=None):
        self.number = number
        self.values = [] if value is None else [value]

    def value(self, level=None):
        if level is None:
            return self.values[-1] if self.values else 0
        self.values.append(level)


class FakeUart:
    instances = []

    def __init__(self, uart_id, **kwargs):
        self.id = uart_id
        self.kwargs = kwargs
        self.rx = b""
        self.writes = []  # (data, direction pin level at the time)
        self.dir_pin = None
        FakeUart.instances.append(self)

    def any(self):
        return len(self.rx)

    def read(self, n):
        data, self.rx = self.rx[:n], self.rx[n:]
        return data

    def write(self, data):
        level = self.dir_pin.value() if self.dir_pin is not None else None
        self.writes.append((bytes(data), level))

    def flush(self):
        pass


class FakePwm:
    instances = []

    def __init__(self, pin):
        self.pin = pin
        self.frequency = None
        self.duties = []
        FakePwm.instances.append(self)

    def freq(self, hz):
        self.frequency = hz

    def duty_ns(self, ns):
        self.duties.append(ns)


class FakeMachine:
    Pin = FakePin
    UART = FakeUart
    PWM = FakePwm


_FOLDERS = []


def _tmpdir():
    try:
        import tempfile

        return tempfile.mkdtemp()
    except ImportError:  # MicroPython: its virtual filesystem has /tmp
        _FOLDERS.append(1)
        path = "/tmp/board_test_%d" % len(_FOLDERS)
        try:
            os.mkdir(path)
        except OSError:
            pass
        return path


CONFIG = {
    "baud_rate": 1000000,
    "return_delay_us": 0,
    "watchdog_ms": 0,
    "uart": {"id": 1, "tx": 4, "rx": 5, "dir_pin": 6},
    "channels": [
        {"id": 4, "pin": 14, "calibration": {"min_us": 600, "max_us": 2400}},
        {"id": 5, "pin": 15},
    ],
}


def _boot(config=CONFIG):
    sys.modules["machine"] = FakeMachine()
    FakeUart.instances = []
    FakePwm.instances = []
    folder = _tmpdir()
    config_path = folder + "/node_config.json"
    with open(config_path, "w") as fh:
        json.dump(config, fh)
    from firmware_proto import board

    clock = SimClock()
    node, link = board.build(config_path, folder + "/eeprom.json", clock=clock)
    uart = FakeUart.instances[-1]
    uart.dir_pin = link._dir
    return node, link, uart, clock, folder


def _teardown():
    sys.modules.pop("machine", None)


def test_board_build_opens_the_uart_and_a_50hz_pwm_per_channel():
    try:
        node, _, uart, _, _ = _boot()
        assert uart.id == 1 and uart.kwargs["baudrate"] == 1000000
        assert uart.kwargs["tx"].number == 4 and uart.kwargs["rx"].number == 5
        assert [pwm.pin.number for pwm in FakePwm.instances] == [14, 15]
        assert all(pwm.frequency == 50 for pwm in FakePwm.instances)
        assert all(pwm.duties[-1] == 0 for pwm in FakePwm.instances)  # released at boot
        assert node.config.ids == [4, 5]
    finally:
        _teardown()


def test_replies_go_out_with_the_direction_pin_high_and_it_drops_after():
    try:
        node, link, uart, _, _ = _boot()
        uart.rx = p.build_packet(4, p.INST_PING)
        node.poll(link)
        ((data, level),) = uart.writes
        assert level == 1  # the buffer drove the line while the reply went out
        assert link._dir.value() == 0  # and let go of it afterwards
        (reply,) = p.Parser().feed(data)
        assert (reply.id, reply.error) == (4, 0)
    finally:
        _teardown()


def test_goal_becomes_duty_ns_on_the_channel_pin():
    try:
        node, link, uart, clock, _ = _boot()
        pwm = FakePwm.instances[0]
        uart.rx = p.build_packet(4, p.INST_WRITE, p.le_bytes(64, 2) + b"\x01")
        node.poll(link)
        assert pwm.duties[-1] == 1500000  # centre of 600..2400 us, in ns
        uart.rx = p.build_packet(4, p.INST_WRITE, p.le_bytes(116, 2) + p.le_bytes(1024, 4))
        node.poll(link)
        for _ in range(200):
            clock.advance_ms(10)
            node.poll(link)
        assert pwm.duties[-1] == 600000  # the calibrated minimum, reached at the rate limit
        assert FakePwm.instances[1].duties[-1] == 0  # the other channel stayed released
    finally:
        _teardown()


def test_bus_writes_to_eeprom_survive_a_reboot_of_the_board():
    try:
        node, link, uart, _, folder = _boot()
        uart.rx = p.build_packet(5, p.INST_WRITE, p.le_bytes(7, 2) + b"\x09")
        node.poll(link)
        with open(folder + "/eeprom.json") as fh:
            saved = json.load(fh)
        assert saved["channels"][1]["id"] == 9
        from firmware_proto import board

        again, _ = board.build(folder + "/node_config.json", folder + "/eeprom.json", SimClock())
        assert again.config.ids == [4, 5]  # the file is the factory default
        assert [c.id for c in again.channels] == [4, 9]  # the EEPROM is what answers
    finally:
        _teardown()


def test_a_channel_without_a_pin_is_a_clear_error():
    config = dict(CONFIG)
    config["channels"] = [{"id": 4}]
    try:
        with pytest.raises(ConfigError, match=r"channels\[0\] has no 'pin'"):
            _boot(config)
    finally:
        _teardown()


def test_main_py_does_nothing_when_imported():
    try:
        sys.modules["machine"] = FakeMachine()
        FakeUart.instances = []
        import firmware_proto.main  # noqa: F401 - importing it must not start the loop

        assert FakeUart.instances == []
    finally:
        _teardown()
