"""The exit policy (issue 14 item 1): it runs whenever the port is there, retries each servo
until Torque Enable reads back, and reports what it could not confirm.

The tests use the recording fake bus (it stands in for the serial bus; ``silent`` servos
time out, each transaction costs ``work`` seconds on the fake clock). The acceptance tests,
``say`` over the simulator's real pty, are the app layer's: tests/talkinghead/test_exit_e2e.py.
"""

from __future__ import annotations

import pytest

from controller.bus import ServoError, SetupFailure
from controller.exit_policy import apply_exit_policy, settle
from tests.harness.fakes import FakeClock, RecordingBus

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
