"""One report for ``say`` and ``serve`` (#21): the same sentence through ``talkinghead say
--report`` and through ``POST /say`` + ``GET /utterances/{id}``, both on the simulator (a
pty, the real dynamixel-sdk and espeak-ng), have the keys of
:class:`talkinghead.report.Report` at every level; the service adds exactly its own fields.
And the counter windows (:class:`talkinghead.report.Counters`) on hand-counted cases."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any, get_args, get_origin, get_type_hints

import numpy as np
import pytest

from controller.bus import FaultLog
from controller.config import load_head
from controller.safety import CLAMP_KINDS, SafetyLimiter
from talkinghead.report import SERVICE_FIELDS, Counters, Report, ServiceReport, build_report
from talkinghead.report.schema import mismatches
from tests.harness.serve import ROOT, post, serve, wait_report

SENTENCE = "Dobrý den."


@pytest.fixture(scope="module")
def say_report(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("say") / "report.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "talkinghead",
            "say",
            SENTENCE,
            "--bus",
            "sim",
            "--report",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    report: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
    return report


@pytest.fixture(scope="module")
def serve_report() -> dict[str, Any]:
    with serve("--idle", "off", "--bus", "sim") as served:
        status, answer = post(f"{served.url}/say", {"text": SENTENCE, "lang": "cs"})
        assert status == 202, answer
        return wait_report(served.url, answer["id"])


def _shape(value: Any, schema: Any) -> Any:
    """The keys of ``value`` at every level, as a comparable tree; a dict keyed by servo or
    parameter name (``dict[str, X]`` in the schema) by the keys of its values only; a null
    as None (compared only where both are given)."""
    if value is None:
        return None
    origin = get_origin(schema)
    args = [a for a in get_args(schema) if a is not type(None)]
    if origin is not None and origin not in (dict, list) and len(args) == 1:
        return _shape(value, args[0])  # X | None
    if isinstance(value, dict) and origin is dict:
        return ("each", frozenset(_canon(_shape(v, args[1])) for v in value.values()))
    if isinstance(value, dict):
        hints = get_type_hints(schema) if hasattr(schema, "__required_keys__") else {}
        return {k: _shape(v, hints.get(k, Any)) for k, v in value.items()}
    if isinstance(value, list) and origin is list:
        return ("items", frozenset(_canon(_shape(v, args[0])) for v in value))
    return "scalar"


def _canon(shape: Any) -> Any:
    """A shape as a hashable value that does not depend on key order."""
    if isinstance(shape, dict):
        return tuple(sorted((k, _canon(v)) for k, v in shape.items()))
    return shape


def _differences(a: Any, b: Any, where: str = "report") -> list[str]:
    if a is None or b is None:
        return []
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in say" for k in sorted(set(a) - set(b))]
        out += [f"{where}.{k}: only in serve" for k in sorted(set(b) - set(a))]
        for k in set(a) & set(b):
            out += _differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, tuple) and isinstance(b, tuple):
        # Name-keyed dicts and lists: every shape seen in one is seen in the other, where
        # both hold something (a run may have no gaps or no events).
        if a[1] and b[1] and a[1] != b[1]:
            return [f"{where}: {sorted(a[1])} != {sorted(b[1])}"]
        return []
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


@pytest.mark.slow
def test_say_report_conforms_to_the_schema(say_report: dict[str, Any]) -> None:
    assert mismatches(say_report, Report) == []
    assert set(say_report) == set(Report.__required_keys__)  # no speech without --speech


@pytest.mark.slow
def test_service_report_conforms_and_adds_exactly_its_fields(
    say_report: dict[str, Any], serve_report: dict[str, Any]
) -> None:
    assert serve_report["state"] == "done", serve_report["error"]
    assert mismatches(serve_report, ServiceReport) == []
    assert set(serve_report) - set(say_report) == set(SERVICE_FIELDS)
    assert set(say_report) - set(serve_report) == set()


@pytest.mark.slow
def test_say_and_serve_have_the_same_keys_at_every_level(
    say_report: dict[str, Any], serve_report: dict[str, Any]
) -> None:
    base = {k: v for k, v in serve_report.items() if k not in SERVICE_FIELDS}
    assert _differences(_shape(say_report, Report), _shape(base, Report)) == []


@pytest.mark.slow
def test_the_blocks_serve_lacked_are_there_in_both(
    say_report: dict[str, Any], serve_report: dict[str, Any]
) -> None:
    for report in (say_report, serve_report):
        assert report["torque"] is not None and report["setup"] is not None
        assert report["faults"]["replies"] is not None
        assert report["faults"]["recovery"] is not None
        # The ledger counted the sentence's frames: at least one reply per frame sent.
        totals = report["faults"]["replies"]["totals"]
        assert sum(totals.values()) >= report["frames"]["sent"] > 0
    assert serve_report["torque"]["action"] == "none"  # the service holds the head
    assert serve_report["torque"]["servos"] == {}  # no bus traffic for it
    assert say_report["torque"]["action"] == "neutral"  # the default head's on_exit
    assert set(say_report["torque"]["servos"]) == set(say_report["goals_clamped"]["by_servo"])


# --- counter windows, counted by hand --------------------------------------------------------


def _limiter() -> SafetyLimiter:
    return SafetyLimiter(load_head(None).servos)


def test_counters_since_is_the_difference_of_the_counts() -> None:
    limiter, faults = _limiter(), FaultLog()
    faults.add("timeout", "jaw", "no reply")
    limiter.counts[0, CLAMP_KINDS.index("rate")] = 3
    start = Counters.of_log(limiter, faults, ())
    faults.add("timeout", "jaw", "no reply")
    faults.add("crc", "lip_pucker", "damaged")
    limiter.counts[0, CLAMP_KINDS.index("rate")] = 5
    limiter.counts[1, CLAMP_KINDS.index("range")] = 1
    window = Counters.of_log(limiter, faults, ("jaw",)).since(start)
    clamped = window.goals_clamped()
    assert clamped == {
        "nonfinite": 0,
        "range": 1,
        "rate": 2,
        "accel": 0,
        "total": 3,
        "by_servo": {
            name: {k: {0: {"rate": 2}, 1: {"range": 1}}.get(i, {}).get(k, 0) for k in CLAMP_KINDS}
            for i, name in enumerate(limiter.names)
        },
    }
    block = window.faults(("port_gone", "unplugged"))
    assert block["counts"] == {"timeout": 1, "crc": 1, "port_gone": 1}
    assert block["total"] == 3
    assert [e["kind"] for e in block["events"]] == ["timeout", "crc", "port_gone"]
    assert block["lost_servos"] == ["jaw"]


def test_a_snapshot_does_not_move_with_later_counts() -> None:
    limiter, faults = _limiter(), FaultLog()
    snap = Counters.of_log(limiter, faults, ())
    limiter.counts += 7
    faults.add("timeout", None, "later")
    assert snap.goals_clamped()["total"] == 0 and snap.faults()["events"] == []


def test_reply_and_recovery_windows() -> None:
    before = Counters(
        replies=_ledger(answered=10, no_reply=2, stray=0, late=0),
        recovery={"waiting": {}, "rejoined": {"jaw": 1}, "rebooted": {}, "events": [{"k": 1}]},
        watchdog={"timeout_ms": 100, "servos": ["jaw"], "expired": {"jaw": 1}},
        setup_failures=({"servo": "jaw"},),
    )
    now = Counters(
        replies=_ledger(answered=25, no_reply=3, stray=12, late=1),
        recovery={
            "waiting": {},
            "rejoined": {"jaw": 2, "lip_pucker": 1},
            "rebooted": {},
            "events": [{"k": 1}, {"k": 2}],
        },
        watchdog={"timeout_ms": 100, "servos": ["jaw"], "expired": {"jaw": 1}},
        setup_failures=({"servo": "jaw"}, {"servo": "lip_pucker"}),
        allow_degraded=True,
    )
    window = now.since(before)
    replies = window.replies
    assert replies is not None
    assert replies["totals"] == {"answered": 15, "no_reply": 1, "corrupt": 0}
    assert replies["by_servo"]["jaw"] == {"answered": 15, "no_reply": 1, "corrupt": 0}
    assert replies["packets"] == {"jaw": 16}
    # 1 late reply + ceil(12 stray bytes / 11 bytes a status packet) = 3.
    assert replies["stray_bytes"] == 12 and replies["late_max"] == 3
    assert window.recovery == {
        "waiting": {},
        "rejoined": {"jaw": 1, "lip_pucker": 1},
        "rebooted": {},
        "events": [{"k": 2}],
    }
    assert window.watchdog is not None and window.watchdog["expired"] == {"jaw": 0}
    assert window.setup() == {"failures": [{"servo": "lip_pucker"}], "allow_degraded": True}


def _ledger(answered: int, no_reply: int, stray: int, late: int) -> dict[str, Any]:
    per = {"answered": answered, "no_reply": no_reply, "corrupt": 0}
    return {
        "totals": dict(per),
        "by_servo": {"jaw": dict(per)},
        "packets": {"jaw": answered + no_reply},
        "silent": {},
        "stray_bytes": stray,
        "late_replies": late,
        "min_reply_bytes": 11,
        "late_max": 0,
        "reconcile": {},
    }


def test_an_empty_report_conforms_but_for_what_only_a_run_has() -> None:
    report = build_report(
        timeline=None,
        language="cs",
        recording=None,
        counters=Counters(),
        tracking=None,
        audio_sink=None,
        video=None,
        bus={"port": "sim"},
        exit_info={"ended": "error", "action": "none"},
        error="ValueError: bad",
        t_start=0.0,
    )
    assert mismatches(report, Report) == []
    missing = mismatches({k: v for k, v in report.items() if k != "setup"}, Report)
    assert missing == ["report.setup: missing"]
    extra = mismatches({**report, "frames": {**report["frames"], "x": 1}}, Report)
    assert extra == ["report.frames.x: not in Frames"]
    assert np.isfinite(report["goals_clamped"]["total"])
