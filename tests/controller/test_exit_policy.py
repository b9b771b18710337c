"""The exit policy (issue 14 item 1): it runs whenever the port is there, retries each servo
until Torque Enable reads back, and reports what it could not confirm.

The unit tests use the recording fake bus (it stands in for the serial bus; ``silent``
servos time out, each transaction costs ``work`` seconds on the fake clock). The acceptance
tests run ``say`` over the simulator's real pty with the real dynamixel-sdk and injected
reply faults, and read the torque registers from the simulator's own final statistics.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from controller.bus import ServoError, SetupFailure
from controller.config import load_head
from controller.exit_policy import TorqueUnconfirmed, apply_exit_policy, settle
from sim import PtyServer
from sim.faults import parse_fault_specs
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SayOptions, ServoLimp, safety_error, say
from tests.controller.fakes import FakeClock, RecordingBus

NAMES = ("jaw", "lower_lip", "upper_lip", "corner_left", "corner_right", "lip_pucker")


def _bus(clock: FakeClock, work: float = 0.01) -> RecordingBus:
    bus = RecordingBus(NAMES, clock, work=work)
    for name in NAMES:
        bus.torque[name] = True
    return bus


def test_torque_off_confirms_every_servo() -> None:
    clock = FakeClock()
    bus = _bus(clock)
    out = apply_exit_policy(
        bus, "torque_off", player=None, port_gone=False, deadline_s=1.0, clock=clock
    )
    assert out.summary == "torque_off" and out.confirmed and not out.unconfirmed
    assert all(s.torque == "off" and s.confirmed and s.attempts == 1 for s in out.servos.values())
    assert not any(bus.torque.values())


def test_a_silent_servo_does_not_starve_the_others_and_the_deadline_holds() -> None:
    clock = FakeClock()
    bus = _bus(clock, work=0.05)
    bus.silent = {"jaw"}
    start = clock.now
    out = apply_exit_policy(
        bus, "torque_off", player=None, port_gone=False, deadline_s=1.0, clock=clock
    )
    assert out.unconfirmed == ("jaw",)
    assert out.servos["jaw"].torque == "unknown" and not out.servos["jaw"].confirmed
    assert all(out.servos[n].confirmed and out.servos[n].torque == "off" for n in NAMES[1:])
    # One attempt per round for the silent one; none starts past the deadline. By hand:
    # round one takes 0.05 (jaw's failed write) + 5 * 2 * 0.05 = 0.55 s, then jaw alone
    # gets one 0.05 s attempt each until 1.0 s: 1 + 9 attempts (10 if rounding lets
    # one more start at 0.99999...).
    assert clock.now - start <= 1.0 + 0.05 + 1e-9
    assert 10 <= out.servos["jaw"].attempts <= 11
    assert "jaw" in out.summary and "not confirmed" in out.summary


def test_an_acknowledged_write_without_read_back_is_reported_unconfirmed() -> None:
    class WriteOnly(RecordingBus):
        def read_register(self, name: str, register: str, **kw: object) -> int:
            if name == "upper_lip":
                self._register_call(name)  # costs its time on the fake clock
                raise ServoError(name, "corrupt", "fake: damaged reply")
            return super().read_register(name, register)

    clock = FakeClock()
    bus = WriteOnly(NAMES, clock, work=0.01)
    out = settle(bus, dict.fromkeys(NAMES, False), deadline_s=0.2, clock=clock)
    assert out["upper_lip"].torque == "off" and not out["upper_lip"].confirmed
    assert bus.torque["upper_lip"] is False


def test_hold_reads_back_and_writes_nothing() -> None:
    clock = FakeClock()
    bus = _bus(clock)
    bus.torque["lip_pucker"] = False  # e.g. shut down by its own overload error
    out = apply_exit_policy(bus, "hold", player=None, port_gone=False, deadline_s=1.0, clock=clock)
    assert out.summary == "hold" and out.confirmed
    assert out.servos["lip_pucker"].torque == "off" and out.servos["jaw"].torque == "on"
    assert all(not regs for regs in bus.registers.values())  # no register was written


def test_gone_port_sends_nothing_and_every_touched_servo_is_unknown() -> None:
    clock = FakeClock()
    bus = _bus(clock)
    out = apply_exit_policy(
        bus, "torque_off", player=None, port_gone=True, deadline_s=1.0, clock=clock
    )
    assert bus.transactions == 0
    assert out.port_gone and "port is gone" in out.summary
    assert set(out.unconfirmed) == set(NAMES)


def test_servos_never_set_up_are_left_alone() -> None:
    class Failed(RecordingBus):
        @property
        def setup_failures(self) -> tuple[SetupFailure, ...]:
            return (
                SetupFailure("jaw", "ping", "no answer at connect", "unknown", False),
                SetupFailure("upper_lip", "limits", "lost writing limits", "on", True),
            )

    clock = FakeClock()
    bus = Failed(NAMES, clock)
    bus.silent = {"jaw"}
    out = apply_exit_policy(
        bus, "torque_off", player=None, port_gone=False, deadline_s=0.5, clock=clock
    )
    # jaw was never powered by this run: not addressed, not counted against the exit.
    assert not out.servos["jaw"].touched and out.servos["jaw"].attempts == 0
    # upper_lip's torque was restored on after a failed setup: the policy turns it off.
    assert out.servos["upper_lip"].touched and out.servos["upper_lip"].torque == "off"
    assert out.confirmed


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


def test_an_unfinished_setup_gets_its_torque_back_under_hold_and_neutral() -> None:
    # Setup switched jaw and lower_lip off for their EEPROM writes and was then interrupted:
    # they had torque before the run, so hold and neutral put it back (and confirm it);
    # torque_off turns them off like the rest.
    class Unfinished(RecordingBus):
        def torque_to_restore(self) -> dict[str, bool]:
            return {"jaw": True, "lower_lip": True}

    for action, expected in (("hold", True), ("neutral", True), ("torque_off", False)):
        clock = FakeClock()
        bus = Unfinished(NAMES, clock, work=0.01)
        for name in NAMES:
            bus.torque[name] = name not in ("jaw", "lower_lip")
        out = apply_exit_policy(
            bus, action, player=None, port_gone=False, deadline_s=1.0, clock=clock
        )
        assert out.confirmed, action
        assert bus.torque["jaw"] is expected and bus.torque["lower_lip"] is expected, action
        assert out.servos["jaw"].torque == ("on" if expected else "off")
        if action == "hold":  # the others are only read back
            assert not any(bus.registers[n] for n in NAMES[2:])


@pytest.mark.parametrize("bad", [{"action": "explode"}, {"deadline_s": 0.0}])
def test_bad_arguments(bad: dict[str, object]) -> None:
    kwargs: dict[str, object] = {"action": "hold", "deadline_s": 1.0, **bad}
    with pytest.raises(ValueError):
        apply_exit_policy(
            RecordingBus(NAMES),
            kwargs["action"],  # type: ignore[arg-type]
            player=None,
            port_gone=False,
            deadline_s=kwargs["deadline_s"],  # type: ignore[arg-type]
        )


# --- acceptance over the simulator's pty ------------------------------------------------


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
