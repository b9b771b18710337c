"""Planner benchmark: what planning costs per second of speech, and first motion with it.

1. *Planning cost*: the streaming plan (:class:`controller.goalplan.GoalPlan`) of Czech texts
   for the default head, sentence by sentence as the producer appends them (the start, then
   one re-plan per further sentence, each with its look-back), timed on the wall clock and
   on this process's CPU clock (the machine is shared: CPU time is what the planner itself
   used), in ms per second of speech. Baseline in the same run: the unplanned player's
   work for the same frames (the timeline at each servo's lead, through the map).
2. *First motion*: ``say`` on the simulated bus with the plan on and off, alternating in
   this process (warm), the text-to-first-servo-frame time of each (bench_controller's
   first-motion figure; on a shared machine its run-to-run spread is far larger than the
   difference), the time the plan adds before the first frame measured directly (solving
   the first sentence), and the lead-in by which planning moves the servos before the
   audio.

Run: ``.venv/bin/python benchmarks/bench_planner.py``; the last line is JSON.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from envelope import emit

from controller.config import load_head
from controller.goalplan import GoalPlan
from controller.mapping import ServoMap
from synthesis.models import load_model
from synthesis.pipeline import text_to_utterance
from synthesis.timeline import Timeline
from synthesis.types import Trajectory, Utterance
from talkinghead.stages.producer import SYNTH_FPS, split_sentences
from talkinghead.stages.say import SayOptions, say

TEXTS = (
    "Pepa má rád bábovku, maminka mu ji peče každou neděli po obědě v malém bytě.",
    "Maminka peče buchty a babička vaří polévku. Bára má v batohu malé modré balonky pro Milana.",
    "Dobrý den, jak se máte? Dnes je krásný den. Pojďme se projít do parku.",
    "Kolik je hodin? Vlak odjíždí v osm večer. Musíme si pospíšit na nádraží.",
)
REPEATS = 5


def sentences() -> list[list[tuple[Trajectory, Utterance]]]:
    """Each text's sentences, synthesized once (not timed)."""
    model = load_model(None)
    out = []
    for text in TEXTS:
        items = []
        for s in split_sentences(text):
            utt = text_to_utterance(s, "cs")
            items.append((model.trajectory(utt, fps=SYNTH_FPS), utt))
        out.append(items)
    return out


def plan_once(items: list[tuple[Trajectory, Utterance]]) -> tuple[float, float, float, int]:
    """Plan one text as it streams in: (wall s, CPU s, speech s, max iterations)."""
    head = load_head()
    servo_map = ServoMap(head.servos)
    timeline = Timeline()
    plan = GoalPlan(head, servo_map)
    timeline.append(*items[0])
    wall, cpu = time.perf_counter(), time.process_time()
    plan.start(timeline, np.array([s.neutral for s in head.servos], dtype=float))
    for k in range(plan.first_frame, 25):  # the player has taken half a second
        plan.targets(k, timeline)
    for item in items[1:]:
        timeline.append(*item)
        plan.extend(timeline)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    iterations = max(w["iterations"] for w in plan.windows)
    assert plan.summary()["converged"]
    return wall, cpu, timeline.end, iterations


def unplanned_once(items: list[tuple[Trajectory, Utterance]]) -> tuple[float, float]:
    """The unplanned player's target computation for the same frames: (CPU s, speech s)."""
    head = load_head()
    servo_map = ServoMap(head.servos)
    leads = np.array([s.lead_time for s in head.servos])
    timeline = Timeline()
    for item in items:
        timeline.append(*item)
    frames = int(np.floor(timeline.end / head.bus.period + 1e-9)) + 1
    cpu = time.process_time()
    for k in range(frames):
        servo_map.ticks_per_servo(timeline.at(k * head.bus.period + leads))
    return time.process_time() - cpu, timeline.end


def bench_cost() -> dict[str, float]:
    texts = sentences()
    per_s_wall, per_s_cpu, base_cpu, iterations = [], [], [], 0
    speech = 0.0
    for _ in range(REPEATS):
        wall_total = cpu_total = base_total = speech = 0.0
        for items in texts:
            wall, cpu, seconds, its = plan_once(items)
            base, _ = unplanned_once(items)
            wall_total += wall
            cpu_total += cpu
            base_total += base
            speech += seconds
            iterations = max(iterations, its)
        per_s_wall.append(wall_total * 1e3 / speech)
        per_s_cpu.append(cpu_total * 1e3 / speech)
        base_cpu.append(base_total * 1e3 / speech)
    return {
        "speech_s": speech,
        "plan_ms_per_speech_s_cpu_min": min(per_s_cpu),
        "plan_ms_per_speech_s_cpu_median": statistics.median(per_s_cpu),
        "plan_ms_per_speech_s_wall_min": min(per_s_wall),
        "plan_ms_per_speech_s_wall_median": statistics.median(per_s_wall),
        "unplanned_ms_per_speech_s_cpu_median": statistics.median(base_cpu),
        "ratio_to_unplanned_cpu": statistics.median(per_s_cpu) / statistics.median(base_cpu),
        "iterations_max": iterations,
    }


def bench_first_motion(runs: int = 7) -> dict[str, float]:
    text = TEXTS[2]
    say(SayOptions(text=text))  # warm up imports, espeak and the model
    on, off, lead, first_window = [], [], [], []
    for _ in range(runs):
        for plan, out in ((False, off), (True, on)):
            result = say(SayOptions(text=text, plan=plan))
            assert result.error is None, result.error
            out.append(result.report["time_to_first_motion_s"])
            if plan:
                first = result.recording.times[0] if result.recording else 0.0
                lead.append(-first)
                # Planning the first sentence is what the plan adds before the first frame.
                first_window.append(result.report["plan"]["first_window_ms"])
    return {
        "first_motion_plan_off_s": statistics.median(off),
        "first_motion_plan_on_s": statistics.median(on),
        "first_motion_on_minus_off_s": statistics.median(on) - statistics.median(off),
        "first_window_ms": statistics.median(first_window),
        "lead_in_s": statistics.median(lead),
    }


def main() -> None:
    cost = bench_cost()
    print(
        f"planning: {cost['plan_ms_per_speech_s_cpu_median']:.2f} ms CPU per second of speech "
        f"(min {cost['plan_ms_per_speech_s_cpu_min']:.2f}; wall median "
        f"{cost['plan_ms_per_speech_s_wall_median']:.2f}) over {cost['speech_s']:.1f} s of "
        f"speech; the unplanned player's targets {cost['unplanned_ms_per_speech_s_cpu_median']:.2f}"
        f" ms/s (ratio {cost['ratio_to_unplanned_cpu']:.1f}); at most "
        f"{cost['iterations_max']} interior-point iterations a window"
    )
    first = bench_first_motion()
    print(
        f"first servo frame: plan off {first['first_motion_plan_off_s']:.3f} s, on "
        f"{first['first_motion_plan_on_s']:.3f} s (on - off "
        f"{first['first_motion_on_minus_off_s'] * 1e3:+.1f} ms, medians of 7 alternating runs; "
        f"planning the first sentence before it: {first['first_window_ms']:.1f} ms); the audio "
        f"starts "
        f"{first['lead_in_s'] * 1e3:.0f} ms after the first frame with the plan on"
    )
    emit("planner", {"cost": cost, "first_motion": first})


if __name__ == "__main__":
    main()
