"""``talkinghead sim`` as a process (first line = path, stats JSON at SIGINT), and the
in-process ``sim://`` pyserial transport driven by the real SDK."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest
import serial

from sim import PtyServer, SimBus, SimServo
from sim.faults import FaultConfig, ServoFaults
from sim.serial_port import SimSerial, register_bus, register_url_handler, unregister_bus

ROOT = Path(__file__).resolve().parents[2]
# Each CLI start imports the whole talkinghead command line (about 2 s here).
cli = pytest.mark.slow


def start_cli(*args: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "talkinghead", "sim", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert proc.stdout is not None
    path = proc.stdout.readline().strip()
    return proc, path


def stop_cli(proc: subprocess.Popen[str], sig: int = signal.SIGINT) -> dict:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err  # stopped by a signal: interrupted, as every command
    return json.loads(out.strip().splitlines()[-1])


@cli
def test_cli_serves_a_servo_list_until_sigint() -> None:
    proc, path = start_cli("--pty", "--servos", "1:XL430,2:XL330", "--fault", "2:drop=1")
    try:
        assert path.startswith("/dev/pts/")
        port = sdk.PortHandler(path)
        assert port.openPort()
        ph = sdk.PacketHandler(2.0)
        assert ph.ping(port, 1)[:2] == (1060, sdk.COMM_SUCCESS)
        assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT  # every reply dropped
        port.closePort()
    finally:
        stats = stop_cli(proc)
    assert stats["instructions"] == {"ping": 2}
    assert stats["faults"]["drop"] == 1
    assert stats["servos"]["2"]["faults"] == {"drop": 1, "corrupt": 0, "jitter": 0, "silenced": 0}


@cli
def test_cli_serves_protocol_one_servos() -> None:
    proc, path = start_cli("--servos", "1:AX-12A,2:AX-18A,3:MX-28")
    try:
        port = sdk.PortHandler(path)
        assert port.openPort()
        ph = sdk.PacketHandler(1.0)
        assert [ph.ping(port, i)[:2] for i in (1, 2, 3)] == [
            (m, sdk.COMM_SUCCESS) for m in (12, 18, 29)
        ]
        assert sdk.PacketHandler(2.0).ping(port, 1)[1] == sdk.COMM_RX_TIMEOUT  # 1.0 only
        port.closePort()
    finally:
        stats = stop_cli(proc)
    assert stats["protocol"] == 1 and stats["parser"]["crc_errors"] == 0
    assert [s["model"] for s in stats["servos"].values()] == ["AX-12A", "AX-18A", "MX-28"]


@cli
def test_cli_default_head_and_sigterm() -> None:
    proc, path = start_cli()
    try:
        port = sdk.PortHandler(path)
        assert port.openPort()
        found, result = sdk.PacketHandler(2.0).broadcastPing(port)
        assert result == sdk.COMM_SUCCESS and sorted(found) == [1, 2, 3, 4, 5, 6]
        port.closePort()
    finally:
        stats = stop_cli(proc, signal.SIGTERM)
    assert [s["name"] for s in stats["servos"].values()][:2] == ["jaw", "lower_lip"]


@cli
def test_cli_unplug_ends_the_server() -> None:
    proc, _ = start_cli("--servos", "1:XM430", "--fault", "unplug=0.2s")
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert json.loads(out.strip().splitlines()[-1])["faults"]["unplug"] == 1


@cli
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--servos", "1:XL999"], "unknown servo model 'XL999'"),
        (["--fault", "boom=1"], "bad fault 'boom=1'"),
        (["--head", "/no/such/head.toml"], "cannot read the head file"),
        (["--servos", "1:XL430,2:AX-12A"], "one wire runs one protocol"),
        (["--fault", "99:stall=1"], "a fault names servo ID 99, which is not on the bus"),
        (["--fault", "jitter=inf"], "not a finite number"),
        (["--servos", "1:XL430", "--fault", "3:drop=0.5"], "servo ID 3"),
        (["--head", "x.toml", "--servos", "1:XL430"], "not allowed with"),
        # python -m sim reads no head files: it needs --servos
        (["-m", "sim"], "give the servos to serve, e.g. --servos"),
        (["-m", "sim", "--servos", "1:AX-12A", "--fault", "jitter=nan"], "not a finite"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args: list[str], message: str) -> None:
    command = args if args[:1] == ["-m"] else ["-m", "talkinghead", "sim", *args]
    result = subprocess.run(
        [sys.executable, *command],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=30,
        check=False,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_python_m_sim_serves_without_the_controller() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", "--servos", "5:XM430", "--wire-timing"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert proc.stdout is not None
    path = proc.stdout.readline().strip()
    port = sdk.PortHandler(path)
    assert port.openPort()
    assert sdk.PacketHandler(2.0).ping(port, 5)[:2] == (1020, sdk.COMM_SUCCESS)
    port.closePort()
    stats = stop_cli(proc)
    assert stats["wire_timing"] is True and stats["instructions"] == {"ping": 1}


def test_in_process_server_restores_the_switch_interval() -> None:
    before = sys.getswitchinterval()
    server = PtyServer([SimServo(1, "XL430")])
    server.start()
    assert sys.getswitchinterval() <= min(before, 0.0005)
    server.stop()
    assert sys.getswitchinterval() == before


# -- in-process transport ---------------------------------------------------------------


class UrlPortHandler(sdk.PortHandler):
    """PortHandler.setupPort builds serial.Serial itself; this one opens a pyserial URL."""

    def setupPort(self, cflag_baud: int) -> bool:
        if self.is_open:
            self.closePort()
        self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, timeout=0)
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


@pytest.fixture
def inprocess() -> Iterator[tuple[SimBus, UrlPortHandler, sdk.Protocol2PacketHandler]]:
    register_url_handler()
    faults = FaultConfig(servos={3: ServoFaults(stop_after=2)})
    bus = SimBus([SimServo(i, "XL330") for i in (1, 2, 3)], faults=faults)
    url = register_bus(bus)
    port = UrlPortHandler(url)
    assert port.openPort()
    yield bus, port, sdk.PacketHandler(2.0)
    port.closePort()
    unregister_bus(url)


def test_inprocess_transport_runs_the_same_device_code(inprocess: tuple) -> None:
    bus, port, ph = inprocess
    assert ph.ping(port, 2)[:2] == (1200, sdk.COMM_SUCCESS)
    write = sdk.GroupSyncWrite(port, ph, 116, 4)
    read = sdk.GroupSyncRead(port, ph, 116, 4)
    for i in (1, 2):
        write.addParam(i, [0x00, 0x09, 0, 0])
        read.addParam(i)
    assert write.txPacket() == sdk.COMM_SUCCESS
    assert read.txRxPacket() == sdk.COMM_SUCCESS
    assert read.getData(1, 116, 4) == 0x900
    # servo 3 dies after two packets, exactly as on the pty
    assert [ph.ping(port, 3)[1] for _ in range(3)] == [0, 0, sdk.COMM_RX_TIMEOUT]
    assert bus.stats()["faults"]["silenced"] == 1


def test_unknown_sim_url_is_refused() -> None:
    with pytest.raises(serial.SerialException, match="no simulated bus"):
        SimSerial("sim://nothing-here")
