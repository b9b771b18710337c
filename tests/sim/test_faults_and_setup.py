"""Fault specs from the command line, and the typed setup the simulator takes."""

from __future__ import annotations

import pytest

from sim.errors import SetupError
from sim.faults import BusFaults, FaultConfig, ServoFaults, parse_fault_specs
from sim.setup import ServoSpec, SimSetup, parse_servo_list, setup_from_servo_list


def test_cli_fault_specs() -> None:
    specs = ["drop=0.1", "jitter=2ms", "unplug=30s", "3:stop-after=200", "2:stall=1.5"]
    config = parse_fault_specs([*specs, "2:obstacle=2300"])
    assert config.bus == BusFaults(drop=0.1, jitter_ms=2.0, unplug_at=30.0)
    assert config.servos[3] == ServoFaults(stop_after=200)
    assert config.servos[2] == ServoFaults(stall_at=1.5, obstacle=2300.0)
    assert parse_fault_specs(["jitter=0.5s"]).bus.jitter_ms == 500.0
    assert parse_fault_specs(["unplug=1500ms"]).bus.unplug_at == 1.5


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("drop", "KIND=VALUE"),
        ("explode=1", "KIND one of"),
        ("drop=1.5", "between 0 and 1"),
        ("drop=lots", "not a number"),
        ("x:drop=0.1", "not a servo ID"),
        ("3:unplug=1", "whole bus only"),
        ("stall=1", "needs a servo"),
        ("2:stall=-1", ">= 0"),
        # non-finite values: inf passed every range check and int(inf) raised a traceback
        ("jitter=inf", "not a finite number"),
        ("jitter=nan", "not a finite number"),
        ("2:obstacle=-inf", "not a finite number"),
        ("2:stop-after=inf", "not a finite number"),
        ("2:stop-after=2.5", "whole number"),
    ],
)
def test_bad_fault_specs_name_the_problem(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as caught:
        parse_fault_specs([spec])
    assert spec in str(caught.value) or "KIND" in str(caught.value)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"drop": float("nan")}, "drop"),
        ({"jitter_ms": float("inf")}, "jitter_ms"),
        ({"stall_at": float("inf")}, "stall_at"),
        ({"rest_position": float("nan")}, "rest_position"),
    ],
)
def test_fault_dataclasses_refuse_non_finite_values(kwargs: dict, key: str) -> None:
    with pytest.raises(SetupError) as caught:
        ServoFaults(**kwargs)
    assert caught.value.key == key


def test_merge_lays_cli_over_the_setup() -> None:
    head = FaultConfig(BusFaults(drop=0.2, jitter_ms=1.0), {1: ServoFaults(obstacle=2100.0)})
    cli = parse_fault_specs(["drop=0.05", "1:stall=2"])
    merged = head.merged(cli)
    assert merged.bus == BusFaults(drop=0.05, jitter_ms=1.0)
    assert merged.servos[1] == ServoFaults(obstacle=2100.0, stall_at=2.0)
    assert merged.active and not FaultConfig().active
    # an explicit default value on the command line overrides the head file
    assert head.merged(parse_fault_specs(["drop=0"])).bus.drop == 0.0
    # a config built in code lays only its non-default settings over
    assert head.merged(FaultConfig(BusFaults(jitter_ms=0.0))).bus.jitter_ms == 1.0


SERVOS = (ServoSpec(1, "XM430", "jaw"), ServoSpec(2, "XL330", "lip"))


def test_a_fault_for_a_servo_not_on_the_bus_is_refused() -> None:
    setup = SimSetup(SERVOS)
    # the command line's faults are laid over a setup: the merge is checked too (a fault
    # on servo 99 used to be accepted and silently never fire)
    with pytest.raises(ValueError, match="--fault: a fault names servo ID 99, which is not"):
        setup.with_overrides(faults=parse_fault_specs(["99:stall=1"]))
    assert setup.with_overrides(faults=parse_fault_specs(["2:stall=1"])).faults.servos[2]
    with pytest.raises(SetupError, match="servo ID 7") as caught:
        SimSetup(SERVOS, faults=FaultConfig(servos={7: ServoFaults(drop=0.5)}))
    assert caught.value.key == "faults"


def test_one_wire_runs_one_protocol() -> None:
    with pytest.raises(SetupError, match="servo 3 \\(AX-12A\\) speaks Protocol 1.0") as caught:
        SimSetup((*SERVOS, ServoSpec(3, "AX-12A", "ax")))
    assert caught.value.key == "servos" and "two buses" in caught.value.fix
    setup = SimSetup((ServoSpec(1, "AX-12A", "a"), ServoSpec(2, "MX-28", "b")))
    assert setup.protocol == 1
    assert [s.model.name for s in setup.build_servos()] == ["AX-12A", "MX-28"]


@pytest.mark.parametrize(
    ("build", "key"),
    [
        (lambda: SimSetup(()), "servos"),
        (lambda: SimSetup((SERVOS[0], ServoSpec(1, "XL430", "x"))), "servos"),
        (lambda: SimSetup(SERVOS, baudrate=4_500_000), "baudrate"),  # the XL330 stops at 4M
        (lambda: ServoSpec(1, "XQ999", "x"), "model"),
        (lambda: ServoSpec(253, "XL430", "x"), "id"),
        (lambda: ServoSpec(1, "XL430", "x", return_delay_time=255), "return_delay_time"),
    ],
)
def test_bad_setups_name_the_key(build: object, key: str) -> None:
    with pytest.raises(SetupError) as caught:
        build()  # type: ignore[operator]
    assert caught.value.key == key and caught.value.fix


def test_servo_list() -> None:
    specs = parse_servo_list("1:XL430, 2:xm430,7:1200")
    assert [(s.id, s.model) for s in specs] == [(1, "XL430"), (2, "xm430"), (7, "1200")]
    for bad in ("1-XL430", "x:XL430", "", "1:"):
        with pytest.raises(ValueError, match="servos"):
            parse_servo_list(bad)
    with pytest.raises(ValueError, match="0..252"):
        parse_servo_list("300:XL430")
    assert parse_servo_list("253:AX-12A")[0].id == 253  # Protocol 1.0 IDs go to 253


def test_servo_list_setup_errors_name_the_option() -> None:
    with pytest.raises(ValueError, match="^--servos: servo 2 \\(AX-12A\\) speaks Protocol 1.0"):
        setup_from_servo_list("1:XL430,2:AX-12A")
    with pytest.raises(ValueError, match="^--baudrate: "):
        setup_from_servo_list("1:XL330", baudrate=4_500_000)
