"""Live service benchmark: first motion after ``POST /say``, and endurance over 100 utterances.

The simulator runs in this process on a pty and timestamps every Goal Position its servos
receive (the wire, as a servo sees it); the real ``talkinghead serve --bus PTY --idle off``
runs in a subprocess and is driven over HTTP.

1. *Baseline, same run*: a fresh ``talkinghead say SENTENCE --bus PTY`` process per
   sentence, from its start to its first goal on the wire (what each demo paid before the
   service).
2. *First motion*: 20 short sentences, one at a time, head at rest before each: from the
   POST leaving this process to the first goal on the wire (p50, p95), and the service's
   own ``time_to_first_motion_s`` from the request's arrival (p50, p95). Each sentence is
   said twice, interleaved: unplanned (``"plan": false``; ``first_motion``, the figures as
   before planning) and planned (``"plan": true``, the service's default;
   ``first_motion_plan_on``, with the plan's first window solve time, its lead-in before
   the audio and the clamps the limiter made, beside the unplanned clamps).
3. *Endurance*: 100 utterances through the one service (planned, its default), queued ten
   at a time: the service's RSS and open file descriptors after the first 10 and after all
   100, and whether every report is complete (all ``say --report`` keys, finished, frames
   sent, time to first motion; ``reports_planned``: also a plan block that converged).

4. *Fidelity through the service* (issue 15's check, served): the 15-word bilabial text of
   ``tests/talkinghead/test_plan_sim.py`` on ``talkinghead sim --pty --wire-timing`` (its own
   process) through ``serve --bus PTY --idle off``, unplanned and planned, twice each: the
   limiter's clamps, bilabial closures reached, and the measured twin's r on jaw_rotation and
   lip_opening, from each utterance's report.

Run: ``.venv/bin/python benchmarks/bench_serve.py``; the last line is JSON.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from envelope import emit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.harness.serve import (  # noqa: E402
    REPORT_KEYS,
    get,
    post,
    recording_sim,
    serve,
    wait_report,
)

SENTENCES = (
    "Dobrý den.",
    "Jak se máte?",
    "Ahoj.",
    "Máma mele maso.",
    "Kolik je hodin?",
    "Dnes prší.",
    "To je pravda.",
    "Děkuji.",
    "Pojďme ven.",
    "Vidím tě.",
)


def first_write_after(rec: object, t: float, timeout: float = 30.0) -> float | None:
    """Time of the first goal written after ``t`` (any servo), waiting up to ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        times = [row[0] for row in rec.rows if row[0] > t]  # type: ignore[attr-defined]
        if times:
            return min(times)
        time.sleep(0.002)
    return None


def quiet(rec: object, seconds: float = 0.3, timeout: float = 10.0) -> None:
    """Wait until no goal has been written for ``seconds`` (the head rests)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rows = rec.rows  # type: ignore[attr-defined]
        if not rows or time.monotonic() - rows[-1][0] > seconds:
            return
        time.sleep(0.05)


def process_stats(pid: int) -> tuple[float, int]:
    """RSS (MB) and open file descriptors of a process."""
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    return rss / 1024.0, len(os.listdir(f"/proc/{pid}/fd"))


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def bench_baseline(path: str, rec: object) -> dict[str, float]:
    waits = []
    for sentence in SENTENCES[:3]:
        quiet(rec)
        t = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-m", "talkinghead", "say", sentence, "--bus", path],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            cwd=ROOT,
        )
        first = first_write_after(rec, t, 60.0)
        proc.wait(120)
        if first is not None:
            waits.append(first - t)
    return {"say_process_first_goal_p50_s": pct(waits, 50), "say_process_runs": len(waits)}


def bench_first_motion(url: str, rec: object) -> dict[bool, dict[str, float]]:
    """First motion of 20 sentences, each unplanned then planned (keyed by ``plan``)."""
    wire: dict[bool, list[float]] = {False: [], True: []}
    service: dict[bool, list[float]] = {False: [], True: []}
    reports: dict[bool, list[dict]] = {False: [], True: []}
    for i in range(20):
        for plan in (False, True):
            quiet(rec)
            t = time.monotonic()
            body = {"text": SENTENCES[i % len(SENTENCES)], "plan": plan}
            job = post(f"{url}/say", body)[1]["id"]
            first = first_write_after(rec, t)
            report = wait_report(url, job)
            if first is not None:
                wire[plan].append(first - t)
            service[plan].append(report["time_to_first_motion_s"])
            reports[plan].append(report)
    out = {
        plan: {
            "first_goal_wire_p50_s": pct(wire[plan], 50),
            "first_goal_wire_p95_s": pct(wire[plan], 95),
            "time_to_first_motion_p50_s": pct(service[plan], 50),
            "time_to_first_motion_p95_s": pct(service[plan], 95),
            "sentences": len(service[plan]),
            "goals_clamped_total": sum(r["goals_clamped"]["total"] for r in reports[plan]),
            "goals_clamped_rate": sum(r["goals_clamped"]["rate"] for r in reports[plan]),
        }
        for plan in (False, True)
    }
    planned = [r["plan"] for r in reports[True]]
    out[True]["first_window_ms_p50"] = pct([p["first_window_ms"] for p in planned], 50)
    out[True]["first_window_ms_max"] = max(p["first_window_ms"] for p in planned)
    out[True]["lead_in_s_p50"] = pct([p["lead_in_s"] for p in planned], 50)
    out[True]["lead_in_s_max"] = max(p["lead_in_s"] for p in planned)
    return out


def bench_endurance(url: str, pid: int, total: int = 100, batch: int = 10) -> dict[str, object]:
    complete = planned = 0
    rss_10 = fds_10 = None
    for start in range(0, total, batch):
        ids = [
            post(f"{url}/say", {"text": SENTENCES[(start + i) % len(SENTENCES)]})[1]["id"]
            for i in range(batch)
        ]
        for job in ids:
            report = wait_report(url, job, timeout=120)
            if (
                set(report) >= REPORT_KEYS
                and report["state"] == "done"
                and report["frames"]["sent"] > 0
                and report["time_to_first_motion_s"] is not None
                and report["error"] is None
            ):
                complete += 1
                plan = report["plan"]
                planned += int(plan["mode"] == "on" and plan["converged"])
        if start == 0:
            rss_10, fds_10 = process_stats(pid)
    rss_100, fds_100 = process_stats(pid)
    assert rss_10 is not None and fds_10 is not None
    return {
        "utterances": total,
        "reports_complete": complete,
        "reports_planned": planned,
        "rss_after_10_mb": rss_10,
        "rss_after_100_mb": rss_100,
        "rss_growth_mb": rss_100 - rss_10,
        "fds_after_10": fds_10,
        "fds_after_100": fds_100,
        "fd_growth": fds_100 - fds_10,
        "state_after": get(f"{url}/status")["state"],
    }


FIDELITY_TEXT = "Pepa má rád bábovku, maminka mu ji peče každou neděli po obědě v malém bytě."
"""15 Czech words, 14 bilabials (tests/talkinghead/test_plan_sim.py)."""


def bench_fidelity(runs: int = 2) -> dict[str, dict[str, object]]:
    """Clamps and fidelity of the bilabial text, unplanned and planned, over a wire-timed sim."""
    sim = subprocess.Popen(
        [sys.executable, "-m", "talkinghead", "sim", "--pty", "--wire-timing"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert sim.stdout is not None
    port = sim.stdout.readline().strip()
    out: dict[str, dict[str, object]] = {}
    try:
        with serve("--bus", port, "--idle", "off") as svc:
            reports: dict[bool, list[dict]] = {False: [], True: []}
            for _ in range(runs):
                for plan in (False, True):
                    body = {"text": FIDELITY_TEXT, "plan": plan}
                    reports[plan].append(
                        wait_report(svc.url, post(f"{svc.url}/say", body)[1]["id"])
                    )
        for plan, reps in reports.items():
            fid = [r["fidelity"] for r in reps]
            out["plan_on" if plan else "plan_off"] = {
                "runs": len(reps),
                "goals_clamped_total": [r["goals_clamped"]["total"] for r in reps],
                "goals_clamped_rate": [r["goals_clamped"]["rate"] for r in reps],
                "bilabial_closure_reached": [
                    f["targets_reached"]["bilabial_closure"]["fraction"] for f in fid
                ],
                "jaw_rotation_r": [f["parameters"]["jaw_rotation"]["r"] for f in fid],
                "lip_opening_r": [f["parameters"]["lip_opening"]["r"] for f in fid],
                "frames_skipped": [r["frames"]["skipped"] for r in reps],
            }
    finally:
        sim.send_signal(signal.SIGINT)
        sim.communicate(timeout=30)
    return out


def main() -> None:
    figures: dict[str, object] = {}
    with recording_sim() as (server, rec):
        base = bench_baseline(str(server.path), rec)
        print(
            f"baseline: a fresh say process to its first goal on the wire: "
            f"p50 {base['say_process_first_goal_p50_s']:.2f} s"
        )
        figures["baseline"] = base
        with serve("--bus", str(server.path), "--idle", "off") as svc:
            both = bench_first_motion(svc.url, rec)
            for plan, first in both.items():
                print(
                    f"first goal on the wire after POST /say, plan {'on' if plan else 'off'}: "
                    f"p50 {first['first_goal_wire_p50_s'] * 1e3:.0f} ms, p95 "
                    f"{first['first_goal_wire_p95_s'] * 1e3:.0f} ms (service's own time to "
                    f"first motion p50 {first['time_to_first_motion_p50_s'] * 1e3:.0f} ms, p95 "
                    f"{first['time_to_first_motion_p95_s'] * 1e3:.0f} ms) over "
                    f"{first['sentences']} sentences; {first['goals_clamped_total']} goals "
                    "clamped"
                )
            first, planned = both[False], both[True]
            print(
                f"plan on: first window {planned['first_window_ms_p50']:.1f} ms p50 "
                f"(max {planned['first_window_ms_max']:.1f}), lead-in "
                f"{planned['lead_in_s_p50'] * 1e3:.0f} ms p50 (max "
                f"{planned['lead_in_s_max'] * 1e3:.0f}) before the audio"
            )
            figures["first_motion"] = first
            figures["first_motion_plan_on"] = planned
            figures["first_goal_ratio_to_say_process"] = (
                first["first_goal_wire_p50_s"] / base["say_process_first_goal_p50_s"]
            )
            figures["first_goal_ratio_plan_on_to_off"] = (
                planned["first_goal_wire_p50_s"] / first["first_goal_wire_p50_s"]
            )
            endurance = bench_endurance(svc.url, svc.proc.pid)
            print(
                f"endurance: {endurance['reports_complete']}/{endurance['utterances']} reports "
                f"complete ({endurance['reports_planned']} planned); RSS "
                f"{endurance['rss_after_10_mb']:.1f} -> "
                f"{endurance['rss_after_100_mb']:.1f} MB, open fds {endurance['fds_after_10']}"
                f" -> {endurance['fds_after_100']}"
            )
            figures["endurance"] = endurance
    fidelity = bench_fidelity()
    for mode, row in fidelity.items():
        print(
            f"fidelity through the service, {mode}: clamps {row['goals_clamped_total']}, "
            f"bilabial closures reached {row['bilabial_closure_reached']}, jaw r "
            f"{[round(r, 3) for r in row['jaw_rotation_r']]} (wire-timed sim)"  # type: ignore[attr-defined]
        )
    figures["fidelity"] = fidelity
    emit("serve", figures)


if __name__ == "__main__":
    main()
