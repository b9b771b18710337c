"""Measure what the issue notes quote about the physical head, over the simulator's pty.

Not a benchmark (nothing here is a speed): the figures are fidelity, fault-policy outcomes and
fault counts, each from the same public API a user's ``say --bus PTY`` goes through, with the
real dynamixel-sdk on a pty served by the simulator in this process.

    .venv/bin/python tools/measure_head.py fidelity [--runs 2]
    .venv/bin/python tools/measure_head.py fault-policy
    .venv/bin/python tools/measure_head.py fault-counts
    .venv/bin/python tools/measure_head.py exit-sigint      # issue 19 item 1
    .venv/bin/python tools/measure_head.py pause            # item 2
    .venv/bin/python tools/measure_head.py stall-torque     # item 3
    .venv/bin/python tools/measure_head.py setup-signal     # item 4
    .venv/bin/python tools/measure_head.py rejoins          # item 7
    .venv/bin/python tools/measure_head.py velocity         # item 5

Each prints one line per run and a final JSON line. The issue 19 scenarios run ``say`` in
its own process and signal it from outside, through the edge tests' harness
(``tests/harness/edge.py``), so the figures are of the same runs the tests check.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from controller.config import default_head_path, load_head
from sim.faults import parse_fault_specs
from synthesis.types import Trajectory
from talkinghead.stages.say import SayOptions, say
from talkinghead.stages.simulator import server_for_head

FIDELITY_TEXT = "Pepa má rád bábovku, maminka mu ji peče každou neděli po obědě v malém bytě."
"""15 words rich in bilabials (issue 15's fidelity acceptance)."""


def _head(tmp: Path, replace: dict[str, str]) -> Path:
    text = default_head_path().read_text(encoding="utf-8")
    for old, new in replace.items():
        if old not in text:
            raise SystemExit(f"the default head no longer has {old!r}; update this script")
        text = text.replace(old, new)
    path = tmp / "head.toml"
    path.write_text(text, encoding="utf-8")
    return path


def fidelity(runs: int) -> dict[str, Any]:
    """The fidelity text with the plan on and off, over the wire-timed simulator in its own
    process (``talkinghead sim --pty --wire-timing``, as the acceptance states)."""
    out: dict[str, Any] = {}
    for plan in (True, False):
        rows = []
        for _ in range(runs):
            sim = subprocess.Popen(
                [sys.executable, "-m", "talkinghead", "sim", "--pty", "--wire-timing"],
                stdout=subprocess.PIPE,
                text=True,
            )
            try:
                assert sim.stdout is not None
                path = sim.stdout.readline().strip()
                result = say(SayOptions(text=FIDELITY_TEXT, bus=path, plan=plan))
            finally:
                sim.terminate()
                sim.wait(10)
            rep = result.report
            fid = rep["fidelity"]
            row = {
                "targets_reached": {
                    k: f"{v['reached']}/{v['phones']}" for k, v in fid["targets_reached"].items()
                },
                "r": {p: round(v["r"], 3) for p, v in fid["parameters"].items()},
                "goals_clamped": rep["goals_clamped"]["total"],
                "goals_clamped_rate": rep["goals_clamped"]["rate"],
                "frames": rep["frames"],
            }
            print(("plan on " if plan else "plan off"), json.dumps(row), flush=True)
            rows.append(row)
        out["plan_on" if plan else "plan_off"] = rows
    return out


def fault_policy() -> dict[str, Any]:
    """on_fault = torque_off on a failing bus: which servos the simulator has left powered."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        head_path = _head(
            Path(tmp),
            # No rejoining: the scenario is a bus that runs out of servos (controller/recovery.py
            # would ping them back and the run would finish normally).
            {
                'on_fault = "hold"': 'on_fault = "torque_off"',
                "lost_after = 3": "lost_after = 1\nrejoin_interval_s = 0",
            },
        )
        head = load_head(head_path)
        for fault in ("corrupt=0.4", "drop=0.4", "drop=0.5"):
            for seed in (1, 2, 3, 4):
                server = server_for_head(head_path, faults=parse_fault_specs([fault]), seed=seed)
                path = server.start()
                try:
                    result = say(
                        SayOptions(text="Dobrý den, jak se máte?", head=head_path, bus=path)
                    )
                finally:
                    stats = server.stop()
                torque = result.report["torque"]
                on = [s.name for s in head.servos if stats["servos"][str(s.id)]["torque_enable"]]
                row = {
                    "fault": fault,
                    "seed": seed,
                    "ended": result.report["exit"]["ended"],
                    "action": torque["action"],
                    "unplugged": stats["unplugged"],
                    "torque_on_in_sim": on,
                    "unconfirmed": torque["unconfirmed"],
                }
                print(json.dumps(row), flush=True)
                rows.append(row)
    faulted = [r for r in rows if r["ended"] == "bus_fault"]
    return {
        "runs": len(rows),
        "ended_in_bus_fault": len(faulted),
        "bus_fault_runs_all_off": sum(not r["torque_on_in_sim"] for r in faulted),
        "left_on_unreported": sum(
            bool(set(r["torque_on_in_sim"]) - set(r["unconfirmed"])) for r in faulted
        ),
    }


def fault_counts() -> dict[str, Any]:
    """Injected faults against the report's reply ledger (a 2 s jaw trajectory, seed 7)."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = np.arange(0.0, 2.0 + 1e-9, 0.01)
        values = np.zeros((t.size, 4))
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
        values[:, 0] = 0.6 * values[:, 3]
        csv = Path(tmp) / "jaw.csv"
        Trajectory(t, values).to_csv(csv)
        for fault in ("drop=0.1", "corrupt=0.1", "drop=0.3"):
            server = server_for_head(None, faults=parse_fault_specs([fault]), seed=7)
            path = server.start()
            try:
                result = say(SayOptions(trajectory=csv, bus=path))
            finally:
                stats = server.stop()
            replies = result.report["faults"]["replies"]
            row = {
                "injected": {k: v for k, v in stats["faults"].items() if v},
                "counted": replies["totals"],
                "late_max": replies["late_max"],
                "expected_ours": sum(sum(v.values()) for v in replies["by_servo"].values()),
                "expected_sim": sum(int(s["replies_expected"]) for s in stats["servos"].values()),
            }
            print(fault, json.dumps(row), flush=True)
            out[fault] = row
    return out


def _harness() -> Any:
    """The edge tests' harness module (the repository root on the path first)."""
    root = str(Path(__file__).resolve().parents[1])
    if root not in sys.path:
        sys.path.insert(0, root)
    import tests.harness.edge as harness

    return harness


HEAD_FILES = {"default": None, "ax": "controller/heads/ax12-mouth.toml"}


def exit_sigint() -> dict[str, Any]:
    """SIGINT at 8 instants after playback started (the long text, in-process sim): exit
    status, exit action, and each servo's final Present Position (sim stats) from neutral."""
    h = _harness()
    instants = (0.0, 0.3, 0.7, 1.2, 1.8, 2.5, 3.3, 4.2)
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for which, path in HEAD_FILES.items():
            head = load_head(path)
            args = [] if path is None else ["--head", path]
            rows = []
            for i, delay in enumerate(instants):
                run = h.say_process(Path(tmp) / f"{which}{i}.json", h.LONG_TEXT, *args)
                h.when_playing(run)
                h.signal_after(run, signal.SIGINT, delay)
                h.finish(run)
                rep = run.report or {}
                servos = rep.get("sim", {}).get("servos", {})
                offsets = {
                    s.name: int(servos[str(s.id)]["present_position"]) - s.neutral
                    for s in head.servos
                }
                row = {
                    "head": which,
                    "after_s": delay,
                    "rc": run.rc,
                    "action": rep.get("exit", {}).get("action"),
                    "worst_ticks_from_neutral": max(abs(v) for v in offsets.values()),
                    "torque_all_on": all(servos[str(s.id)]["torque_enable"] for s in head.servos),
                }
                print(json.dumps(row), flush=True)
                rows.append(row)
            out[which] = {
                "runs": len(rows),
                "exit_130": sum(r["rc"] == 130 for r in rows),
                "action_neutral": sum(r["action"] == "neutral" for r in rows),
                "worst_ticks_from_neutral": max(r["worst_ticks_from_neutral"] for r in rows),
                "torque_all_on": sum(r["torque_all_on"] for r in rows),
            }
    return out


def pause() -> dict[str, Any]:
    """kill -STOP 3 s and 5 s, 1 s into playback, then -CONT (both heads, the sim in this
    process recording every goal it receives): the first goal step after the pause and the
    largest step anywhere, as fractions of one frame's velocity bound; the gap events."""
    h = _harness()
    from tests.harness.serve import recording_sim

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for which, path in HEAD_FILES.items():
            head = load_head(path)
            args = [] if path is None else ["--head", path]
            for seconds in (3.0, 5.0):
                csv = h.swing_then_open(Path(tmp) / "swing.csv", seconds + 4.0)
                with recording_sim(path) as (server, rec):
                    run = h.say_process(
                        Path(tmp) / "r.json", "--trajectory", str(csv), "--bus", server.path, *args
                    )
                    h.when_playing(run)
                    time.sleep(1.0)
                    h.pause(run.proc, seconds)
                    h.finish(run)
                after, most = 0.0, 0.0
                for servo in head.servos:
                    times, goals = rec.series(servo.id)
                    steps = np.abs(np.diff(goals))
                    bound = servo.velocity_limit * head.bus.period
                    j = int(np.argmax(np.diff(times)))
                    after = max(after, float(steps[j]) / bound)
                    most = max(most, float(steps.max()) / bound)
                rep = run.report or {}
                row = {
                    "head": which,
                    "paused_s": seconds,
                    "rc": run.rc,
                    "step_after_pause_over_frame_bound": round(after, 3),
                    "largest_step_over_frame_bound": round(most, 3),
                    "gaps": rep.get("frames", {}).get("gaps"),
                    "gap_events": rep.get("faults", {}).get("counts", {}).get("gap", 0),
                    "goals_clamped": rep.get("goals_clamped", {}).get("total"),
                }
                print(json.dumps(row), flush=True)
                rows.append(row)
    return {
        "runs": len(rows),
        "worst_step_after_pause_over_frame_bound": max(
            r["step_after_pause_over_frame_bound"] for r in rows
        ),
        "runs_with_one_gap_event": sum(r["gap_events"] == 1 for r in rows),
    }


def stall_torque(runs: int) -> dict[str, Any]:
    """The issue's run: the AX head's sim with ``--fault 1:stall=7`` and the long text, as
    often as asked; what the report says of each servo's torque against the sim's own
    registers, and the exit status."""
    h = _harness()
    ax = Path(HEAD_FILES["ax"] or "")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            run, stats = h.say_on_sim(
                Path(tmp) / f"r{i}.json", ax, h.LONG_TEXT, faults=["1:stall=7"]
            )
            rep = run.report or {}
            torque = rep.get("torque") or {}
            said = {n: s["torque"] for n, s in torque.get("servos", {}).items()}
            truth = {
                s.name: "limp" if h.limp_in_sim(stats, s.id) else "holding"
                for s in load_head(ax).servos
            }
            row = {
                "run": i,
                "rc": run.rc,
                "jaw_report": said.get("jaw"),
                "jaw_sim": truth["jaw"],
                "agree": all((said[n] == "limp") == (truth[n] == "limp") for n in truth),
                "overloads": stats["servos"]["1"]["hardware_errors"].get("overload", 0),
                "gave_up": rep.get("faults", {}).get("counts", {}).get("recovery_gave_up", 0),
            }
            print(json.dumps(row), flush=True)
            rows.append(row)
    return {
        "runs": len(rows),
        "report_agrees_with_sim": sum(r["agree"] for r in rows),
        "limp_runs": sum(r["jaw_report"] == "limp" for r in rows),
        "limp_runs_exit_1": sum(r["jaw_report"] == "limp" and r["rc"] == 1 for r in rows),
    }


def setup_signal() -> dict[str, Any]:
    """``torque on``, then SIGTERM 0, 5, ..., 100 ms after say locked the port, without and
    with 20 ms reply jitter (a fresh sim each run): servos left without torque that had it."""
    h = _harness()
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "jaw.csv"
        t = np.arange(0.0, 2.0 + 1e-9, 0.01)
        values = np.zeros((t.size, 4))
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
        Trajectory(t, values).to_csv(csv)
        for faults in ([], ["jitter=20ms"]):
            rows = []
            for delay in range(0, 101, 5):
                done = h.sigterm_after_lock(Path(tmp) / "r.json", csv, delay / 1000, faults)
                row = {
                    "faults": faults,
                    "after_ms": delay,
                    "rc": done.run.rc,
                    "without_torque": sum(not on for on in done.torque_after.values()),
                    "switched_off_by_setup": len({i for i, v in done.writes if v == 0}),
                }
                print(json.dumps(row), flush=True)
                rows.append(row)
            out["jitter_20ms" if faults else "plain"] = {
                "runs": len(rows),
                "runs_leaving_a_servo_without_torque": sum(r["without_torque"] > 0 for r in rows),
                "runs_where_setup_had_switched_torque_off": sum(
                    r["switched_off_by_setup"] > 0 for r in rows
                ),
                "exit_130": sum(r["rc"] == 130 for r in rows),
            }
    return out


def rejoins() -> dict[str, Any]:
    """The jaw silent 0.3 s of every second for 12 s (default head, rejoin_interval_s 0.1,
    the default max_rejoins_per_minute): how often it was lost and rejoined."""
    h = _harness()
    with tempfile.TemporaryDirectory() as tmp:
        head_path = _head(Path(tmp), {"lost_after = 3": "lost_after = 2\nrejoin_interval_s = 0.1"})
        bound = load_head(head_path).bus.max_rejoins_per_minute
        t = np.arange(0.0, 12.0 + 1e-9, 0.01)
        values = np.zeros((t.size, 4))
        values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * t)
        csv = Path(tmp) / "jaw.csv"
        Trajectory(t, values).to_csv(csv)
        server = server_for_head(head_path, seed=3)
        path = server.start()
        try:
            with h.flapping(server, 1):
                result = say(SayOptions(trajectory=csv, head=head_path, bus=path))
        finally:
            server.stop()
    counts = result.report["faults"]["counts"]
    return {
        "max_rejoins_per_minute": bound,
        "lost": counts.get("servo_lost", 0),
        "rejoined": counts.get("servo_rejoined", 0),
        "gave_up": counts.get("recovery_gave_up", 0),
        "lost_at_end": result.report["faults"]["lost_servos"],
        "ended": result.report["exit"]["ended"],
    }


def _square_wave_reads(head_path: Path, profile: bool) -> tuple[Any, list[dict[str, float]]]:
    """Each frame's |Present Velocity| by servo over a 4 s square wave (plan off)."""
    import time

    from controller import control_table as ct
    from controller.dxl import DynamixelBus
    from controller.mapping import ServoMap
    from controller.player import Player
    from controller.safety import SafetyLimiter
    from synthesis.timeline import Timeline
    from talkinghead.stages.simulator import SIM_LATENCY_MS

    head = load_head(head_path)
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    high = (np.floor(t / 0.5) % 2 == 1).astype(np.float64)
    timeline = Timeline()
    timeline.append(Trajectory(t, np.repeat(high[:, None], 4, axis=1)))
    timeline.close()
    server = server_for_head(head)
    port = server.start()
    bus = DynamixelBus.for_head(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
    reads: list[dict[str, float]] = []
    try:
        bus.connect()
        if not profile:  # the registers back to "no limit", as before setup wrote them
            for servo in head.servos:
                for reg in ct.profile_registers(servo.model, 1.0, 1.0):
                    bus.write_register(servo.name, reg, 0)
        states = bus.read_states()
        limiter = SafetyLimiter(head.servos)
        limiter.reset([states[n].position for n in head.names])
        bus.set_torque(True)
        player = Player(head, bus, ServoMap(head.servos), limiter)

        def keep(_commanded: Any, _measured: Any) -> None:
            reads.append({n: abs(s.velocity) for n, s in player.last_states.items()})

        player.on_frame = keep
        player.play(timeline, time.monotonic() + 0.05)
    finally:
        bus.close()
        server.stop()
    return head, reads


def velocity() -> dict[str, Any]:
    """A 4 s square-wave trajectory (every parameter 0 <-> 1 each 0.5 s) on the default head
    and the AX head, through the player with the plan off (the limiter's goals): every
    Present Velocity read back against each servo's ``velocity_limit``. Once with the
    profile setup writes (Profile Velocity / Acceleration, Moving Speed), once with those
    registers written back to 0 ("no limit", as before setup wrote them)."""
    out: dict[str, Any] = {}
    for label, path in (
        ("default", default_head_path()),
        ("ax12", default_head_path().parent / "ax12-mouth.toml"),
    ):
        for profile in (True, False):
            head, reads = _square_wave_reads(path, profile)
            rows = {}
            for servo in head.servos:
                speeds = np.array([r[servo.name] for r in reads if servo.name in r])
                rows[servo.name] = {
                    "limit": servo.velocity_limit,
                    "reads": int(speeds.size),
                    "over": int(np.sum(speeds > servo.velocity_limit)),
                    "peak": round(float(speeds.max()), 1),
                }
            key = f"{label}:{'profile' if profile else 'no_profile'}"
            print(key, json.dumps(rows), flush=True)
            out[key] = rows
    return out


def main() -> None:
    """Run the chosen measurement and print its JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    choices = (
        "fidelity",
        "fault-policy",
        "fault-counts",
        "exit-sigint",
        "pause",
        "stall-torque",
        "setup-signal",
        "rejoins",
        "velocity",
    )
    parser.add_argument("what", choices=choices)
    parser.add_argument("--runs", type=int, default=2, help="fidelity / stall-torque runs")
    args = parser.parse_args()
    if args.what == "fidelity":
        result = fidelity(args.runs)
    elif args.what == "fault-policy":
        result = fault_policy()
    elif args.what == "velocity":
        result = velocity()
    elif args.what == "fault-counts":
        result = fault_counts()
    elif args.what == "exit-sigint":
        result = exit_sigint()
    elif args.what == "pause":
        result = pause()
    elif args.what == "stall-torque":
        result = stall_torque(args.runs)
    elif args.what == "setup-signal":
        result = setup_signal()
    else:
        result = rejoins()
    print(json.dumps({"measure": args.what, **result}))


if __name__ == "__main__":
    main()
