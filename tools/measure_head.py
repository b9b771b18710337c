"""Measure what the issue notes quote about the physical head, over the simulator's pty.

Not a benchmark (nothing here is a speed): the figures are fidelity, fault-policy outcomes and
fault counts, each from the same public API a user's ``say --bus PTY`` goes through, with the
real dynamixel-sdk on a pty served by the simulator in this process.

    .venv/bin/python tools/measure_head.py fidelity [--runs 2]
    .venv/bin/python tools/measure_head.py fault-policy
    .venv/bin/python tools/measure_head.py fault-counts
    .venv/bin/python tools/measure_head.py velocity

Each prints one line per run and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from controller.config import default_head_path, load_head
from sim.faults import parse_fault_specs
from synthesis.types import Trajectory
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.session import SayOptions, say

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


def _square_wave_reads(head_path: Path, profile: bool) -> tuple[Any, list[dict[str, float]]]:
    """Each frame's |Present Velocity| by servo over a 4 s square wave (plan off)."""
    import time

    from controller import control_table as ct
    from controller.dynamixel import DynamixelBus
    from controller.mapping import ServoMap
    from controller.player import Player
    from controller.safety import SafetyLimiter
    from controller.timeline import Timeline
    from talkinghead.session import SIM_LATENCY_MS

    head = load_head(head_path)
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    high = (np.floor(t / 0.5) % 2 == 1).astype(np.float64)
    timeline = Timeline()
    timeline.append(Trajectory(t, np.repeat(high[:, None], 4, axis=1)))
    timeline.close()
    server = server_for_head(head)
    port = server.start()
    bus = DynamixelBus(head.with_bus(port=port, latency_timer_ms=SIM_LATENCY_MS))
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
    parser.add_argument("what", choices=("fidelity", "fault-policy", "fault-counts", "velocity"))
    parser.add_argument("--runs", type=int, default=2, help="fidelity runs per plan setting")
    args = parser.parse_args()
    if args.what == "fidelity":
        result = fidelity(args.runs)
    elif args.what == "fault-policy":
        result = fault_policy()
    elif args.what == "velocity":
        result = velocity()
    else:
        result = fault_counts()
    print(json.dumps({"measure": args.what, **result}))


if __name__ == "__main__":
    main()
