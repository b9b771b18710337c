"""The firmware really runs under MicroPython: the device-side Dynamixel package's tests
(codecs, control table, dispatcher, tables) and the node's are run a second time inside
MicroPython's WebAssembly build (tests/harness/micropython/harness.py).

Each portable test module runs in one MicroPython process; every test function the module
has under CPython must report there, and none may fail. Hypothesis tests, tests that use the
CPython-only dynamixel_sdk oracle and tests needing fixtures from outside the module are
reported as skipped there, with that reason; they run under CPython in the same suite.
Skipped as a whole, with the reason, where Node.js or the npm package is missing.
"""

from __future__ import annotations

import pytest

from tests.harness.micropython import harness

PORTABLE_MODULES = (
    ("dynamixel", "test_protocol2"),  # Protocol 2.0 codec, fast status
    ("dynamixel", "test_protocol1"),  # Protocol 1.0 codec
    ("dynamixel", "test_control_table"),  # register file, indirect addresses
    ("dynamixel", "test_dispatch"),  # instruction dispatcher, both protocols
    ("dynamixel", "test_protocols"),  # the device side's protocol objects
    ("dynamixel", "test_tables"),  # the control tables as data
    ("firmware_proto", "test_calibration"),  # ticks -> pulse map, rate limit, slew model
    ("firmware_proto", "test_node"),  # the node on a byte-buffer UART
    ("firmware_proto", "test_watchdog"),  # the watchdog on a simulated clock
    ("firmware_proto", "test_board"),  # board start-up and hal_board, on a fake `machine`
    ("firmware_proto", "test_perf"),  # the benchmark workload
)

UNAVAILABLE = harness.unavailable_reason()
pytestmark = pytest.mark.skipif(UNAVAILABLE is not None, reason=UNAVAILABLE or "")


@pytest.mark.parametrize(("package", "module_name"), PORTABLE_MODULES)
def test_module_passes_under_micropython(package: str, module_name: str) -> None:
    run = harness.run_test_module(module_name, package)
    output = run.stdout[-3000:] + "\n" + run.stderr[-3000:]
    assert run.finished, f"{module_name} did not finish under MicroPython:\n{output}"
    failures = run.outcomes("failed")
    assert not failures, "\n\n".join(f"{f.test}[{f.case}]:\n{f.detail}" for f in failures)
    expected, _ = harness.cpython_plan(module_name, package)
    missing = expected - run.tests_reported()
    assert not missing, f"tests that never reported under MicroPython: {sorted(missing)}"
    passed = {r.test for r in run.outcomes("passed")}
    # Most of each module must really run there, not be skipped.
    assert len(passed) >= len(expected) // 2, (
        f"only {sorted(passed)} passed; skipped: "
        + "; ".join(f"{r.test}: {r.detail}" for r in run.outcomes("skipped"))
    )


def test_every_firmware_module_imports_under_micropython() -> None:
    modules = sorted(
        name.removesuffix(".py").replace("/", ".")
        for name in harness.firmware_files()
        if name.endswith(".py") and not name.endswith("__init__.py")
    )
    assert "firmware_proto.node" in modules and "firmware_proto.hal_board" in modules
    assert "dynamixel.dispatch" in modules and "dynamixel.pty" not in modules
    main = "\n".join(
        [
            "import sys",
            f"for name in {modules!r}:",
            "    __import__(name)",
            "print('IMPORTED', len(sys.modules))",
            "try:",
            "    import machine",
            "except ImportError:",
            "    print('NO MACHINE')",
        ]
    )
    proc = harness.run_code(main)
    assert "IMPORTED" in proc.stdout, proc.stdout + proc.stderr
    # hal_board imported above without a board: `machine` is only imported when used.
    assert "NO MACHINE" in proc.stdout


def test_a_failing_test_is_reported_as_failed_not_passed() -> None:
    # The harness itself must be able to fail: a deliberately wrong assertion comes back
    # as a failure with its message.
    main = "\n".join(
        [
            "import mp_runner",
            "import sys",
            "class M:",
            "    pass",
            "def test_wrong():",
            "    assert 1 + 1 == 3, 'arithmetic'",
            "def test_right():",
            "    assert 1 + 1 == 2",
            "m = M()",
            "m.test_wrong = test_wrong",
            "m.test_right = test_right",
            "sys.modules['fake_tests'] = m",
            "mp_runner.run_module('fake_tests', {})",
        ]
    )
    script = harness.build_script({**harness.firmware_files(), **harness.shim_files()}, main)
    run = harness.parse_run("fake_tests", harness.run_script(script))
    assert run.finished
    outcomes = {r.test: r for r in run.results}
    assert outcomes["test_wrong"].outcome == "failed"
    assert "arithmetic" in outcomes["test_wrong"].detail
    assert outcomes["test_right"].outcome == "passed"
