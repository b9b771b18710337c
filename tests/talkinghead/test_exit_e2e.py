"""The exit policy as ``say`` carries it out (issue 14 item 1), and the app's verdict on a
limp servo.

The acceptance tests run ``say`` over the simulator's real pty with the real dynamixel-sdk and
injected reply faults, and read the torque registers from the simulator's own final
statistics. The limp-servo test uses the recording fake bus (it stands in for the serial bus);
``safety_error`` turns the policy's outcome into the run's error.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from controller.config import load_head
from controller.exit_policy import TorqueUnconfirmed, apply_exit_policy
from sim import PtyServer
from sim.faults import parse_fault_specs
from talkinghead.stages.bus import ServoLimp, safety_error
from talkinghead.stages.say import SayOptions, say
from tests.harness.fakes import FakeClock, RecordingBus
from tests.harness.sim import server_for_head

NAMES = ("jaw", "lower_lip", "upper_lip", "corner_left", "corner_right", "lip_pucker")


class _Alarmed(RecordingBus):
    """The fake bus whose servos in ``alarms`` report hardware errors (an alarm shutdown)."""

    def __init__(self, alarms: dict[str, list[str]], clock: FakeClock) -> None:
        super().__init__(NAMES, clock, work=0.01)
        self.alarms = alarms
        for name in NAMES:
            self.torque[name] = True

    def read_hardware_error(self, name: str) -> list[str]:
        self._register_call(name)
        return self.alarms.get(name, [])


@pytest.mark.parametrize("action", ["hold", "neutral", "torque_off"])
def test_a_servo_with_an_alarm_is_limp_whatever_its_torque_enable_says(action: str) -> None:
    # Protocol 1.0's overload alarm sets Torque Limit to 0 and leaves Torque Enable at 1: a
    # read-back of Torque Enable alone said "on, confirmed" for a limp jaw.
    clock = FakeClock()
    bus = _Alarmed({"jaw": ["overload"]}, clock)
    out = apply_exit_policy(bus, action, player=None, port_gone=False, deadline_s=1.0, clock=clock)
    jaw = out.servos["jaw"]
    assert (jaw.torque, jaw.confirmed, jaw.note) == ("limp", True, "hardware error overload")
    assert out.limp == ("jaw",) and out.as_dict()["limp"] == ["jaw"]
    assert "limp: jaw (hardware error overload)" in out.summary
    healthy = "off" if action == "torque_off" else "on"
    assert all(out.servos[n].torque == healthy for n in NAMES[1:])
    error = safety_error(None, out)
    assert isinstance(error, ServoLimp) and "jaw: hardware error overload" in str(error)


@pytest.fixture
def served() -> Iterator[Callable[..., PtyServer]]:
    servers: list[PtyServer] = []

    def start(head: Path, faults: list[str], seed: int) -> PtyServer:
        server = server_for_head(head, faults=parse_fault_specs(faults), seed=seed)
        servers.append(server)
        server.start()
        return server

    yield start
    for server in servers:
        server.stop()


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["corrupt=0.4", "drop=0.5"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_on_fault_torque_off_is_carried_out_on_a_failing_bus(
    fault: str,
    seed: int,
    served: Callable[..., PtyServer],
    head_file: Callable[..., Path],
    jaw_csv: Callable[[float], Path],
) -> None:
    # lost_after = 1: servos are lost at the first failed frame, so the bus soon has none
    # left; the port is still there, so on_fault must be carried out servo by servo. No
    # rejoining (rejoin_interval_s = 0): a lost servo pinged back would keep the bus going.
    head_path = head_file(
        replace={
            'on_fault = "hold"': 'on_fault = "torque_off"',
            "lost_after = 3": "lost_after = 1\nrejoin_interval_s = 0",
        }
    )
    server = served(head_path, [fault], seed)
    assert server.path is not None
    result = say(SayOptions(trajectory=jaw_csv(3.0), head=head_path, bus=server.path))
    stats = server.stop()
    report = result.report
    assert stats["unplugged"] is False
    assert report["exit"]["ended"] == "bus_fault", report["error"]
    torque = report["torque"]
    assert torque["action"] == "torque_off" and not torque["port_gone"]
    head = load_head(head_path)
    sim_torque = {s.name: stats["servos"][str(s.id)]["torque_enable"] for s in head.servos}
    still_on = {n for n, t in sim_torque.items() if t != 0}
    # Every servo is off in the simulator, or the report names exactly those it could not
    # confirm (and the run failed, so the exit status says so).
    assert still_on <= set(torque["unconfirmed"]), (still_on, torque)
    for name, servo in torque["servos"].items():
        if servo["confirmed"]:
            assert servo["torque"] == "off" and sim_torque[name] == 0
    assert result.error is not None


@pytest.mark.slow
def test_a_servo_silent_at_the_end_fails_the_run(
    head_file: Callable[..., Path], jaw_csv: Callable[[float], Path]
) -> None:
    head = head_file(
        "[sim.servos.lip_pucker]\nstop_after = 40\n",
        replace={'on_exit = "neutral"': 'on_exit = "torque_off"'},
    )
    result = say(SayOptions(trajectory=jaw_csv(1.5), head=head))
    assert isinstance(result.error, TorqueUnconfirmed) and "lip_pucker" in str(result.error)
    report = result.report
    assert report["exit"]["ended"] == "finished"
    assert report["torque"]["unconfirmed"] == ["lip_pucker"]
    sim = report["sim"]["servos"]
    assert all(sim[str(i)]["torque_enable"] == 0 for i in range(1, 6))
    assert sim["6"]["torque_enable"] == 1  # silent with torque on: exactly what is reported
