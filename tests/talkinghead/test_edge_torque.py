"""Truthful torque at the end of a run (issue 19 item 3): a limp servo is reported limp and
fails the run.

On Protocol 1.0 an alarm shutdown (overload, overheating) sets Torque Limit(34) to 0 and
leaves Torque Enable at 1: the report used to say ``torque.jaw = on, confirmed`` for a jaw
that held nothing, exit 0, even after ``recovery_gave_up``. On 2.0 the shutdown clears
Torque Enable and sets Hardware Error Status, which must read as limp too, not as a servo
switched off.

End to end: the simulator in the test process on a real pty, its jaw jammed by the
``stall_at`` fault (the model's overload trips after a second of full load); ``talkinghead
say`` over that pty in its own process (its exit status is the user's). The truth is the
simulator's own: a servo is limp when it has no torque (Torque Enable 0 or Torque Limit 0)
or reports an alarm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from controller.config import default_head_path, load_head
from tests.talkinghead.edge_harness import (
    AX_HEAD,
    LONG_TEXT,
    limp_in_sim,
    open_jaw_csv,
    say_on_sim,
)

pytestmark = pytest.mark.slow

HEADS = {"x-series": default_head_path(), "ax": AX_HEAD}


def head_with(tmp_path: Path, which: str, bus_lines: str, sim: str = "") -> Path:
    """A copy of the shipped head with its recovery keys replaced by ``bus_lines``."""
    keys = ("on_hardware_error", "reboot_cooldown_s", "max_recoveries", "rejoin_interval_s")
    text = HEADS[which].read_text(encoding="utf-8")
    kept = [line for line in text.splitlines() if not line.startswith(keys)]
    text = "\n".join(kept).replace("[bus]\n", "[bus]\n" + bus_lines + "\n", 1)
    path = tmp_path / f"{which}.toml"
    path.write_text(text + "\n" + sim, encoding="utf-8")
    return path


def run_say(
    tmp_path: Path, head: Path, *say_args: str, faults: list[str] | None = None
) -> tuple[int, dict[str, Any], dict[str, Any]]:
    """``say`` over a simulator of ``head`` (plus ``faults``); exit status, report, sim stats."""
    run, stats = say_on_sim(tmp_path / "report.json", head, *say_args, faults=faults)
    assert run.report is not None, run.log
    return int(run.rc or 0), run.report, stats


@pytest.mark.parametrize("which", sorted(HEADS))
def test_a_servo_left_limp_by_an_overload_is_reported_limp_and_fails_the_run(
    tmp_path: Path, which: str
) -> None:
    head = head_with(
        tmp_path, which, 'on_hardware_error = "limp"', "[sim.servos.jaw]\nstall_at = 0.0\n"
    )
    rc, report, stats = run_say(
        tmp_path, head, "--trajectory", str(open_jaw_csv(tmp_path / "open.csv"))
    )
    jaw = report["torque"]["servos"]["jaw"]
    assert limp_in_sim(stats, 1) and stats["servos"]["1"]["hardware_errors"]["overload"] >= 1
    assert (jaw["torque"], jaw["confirmed"]) == ("limp", True), jaw
    assert "overload" in jaw["note"] or "Torque Limit(34) is 0" in jaw["note"]
    assert report["torque"]["limp"] == ["jaw"]
    assert rc == 1 and "limp" in report["error"]
    # the others are what the simulator says they are: on
    for servo in load_head(head).servos[1:]:
        assert report["torque"]["servos"][servo.name]["torque"] == "on"
        assert not limp_in_sim(stats, servo.id)


def test_after_recovery_gave_up_the_ax_jaw_is_limp_and_the_run_fails(tmp_path: Path) -> None:
    head = head_with(
        tmp_path,
        "ax",
        'on_hardware_error = "reboot"\nreboot_cooldown_s = 0.3\nmax_recoveries = 1',
        "[sim.servos.jaw]\nstall_at = 0.0\n",
    )
    rc, report, stats = run_say(
        tmp_path, head, "--trajectory", str(open_jaw_csv(tmp_path / "open.csv", 8.0))
    )
    kinds = [e["kind"] for e in report["faults"]["events"] if e["servo"] == "jaw"]
    assert "servo_rebooted" in kinds and "recovery_gave_up" in kinds, kinds
    assert limp_in_sim(stats, 1)
    assert report["torque"]["servos"]["jaw"]["torque"] == "limp"
    assert rc == 1


def test_the_shipped_ax_head_with_a_stall_reports_what_the_servos_are(tmp_path: Path) -> None:
    # The issue's own run: `sim --head ax12-mouth.toml --fault 1:stall=7`, a long text. How
    # the jam ends up at exit depends on timing (limp, rebooted and holding, ...): whatever
    # it is, the report says what the simulator's registers say, and a limp servo fails it.
    rc, report, stats = run_say(tmp_path, AX_HEAD, LONG_TEXT, faults=["1:stall=7"])
    assert stats["servos"]["1"]["faults"]["stall"] == 1
    for servo in load_head(AX_HEAD).servos:
        said = report["torque"]["servos"][servo.name]["torque"]
        assert (said == "limp") == limp_in_sim(stats, servo.id), (servo.name, said)
    assert (rc == 1) == bool(report["torque"]["limp"] or report["error"]), report["error"]
    if report["torque"]["limp"]:
        assert rc == 1
