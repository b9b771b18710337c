"""Streamed ``POST /say``: how soon the head moves after the first clause boundary arrives,
and whether the streamed speech has longer pauses than the same text said whole.

A client sends a three-sentence English text to the real ``talkinghead serve`` (simulated
bus on a pty in this process, whose servos stamp each Goal Position they receive on the
machine's monotonic clock, which the client shares) in pieces of 3 words every 0.3 s, then
``final``. Figures, over ``TRIALS`` streams:

- ``boundary_to_first_goal_ms``: from just before the POST whose piece completes the first
  clause boundary (``dog, ``) to the first goal a servo received (median, max); the issue's
  target is 150 ms. Baseline in the same run: ``plain_clause_post_to_first_goal_ms``, a
  plain ``/say`` of that first clause alone, POST to first goal (the same synthesis work).
- ``started_before_final``: the first goal came before ``final`` was sent (every trial).
- ``stream_max_pause_s``: the longest silence between two speech phones of the streamed
  utterance (from its report's phones, espeak-ng's own pauses inside a piece included),
  against ``plain_max_pause_s``, the longest in the same text said by one plain ``/say``;
  ``stream_max_join_pause_s`` and ``plain_max_join_pause_s``: the same at the joins of two
  pieces only (a sentence pause: trailing and leading silence, plus any gap late text
  made); ``stream_pieces``: how many pieces each stream was spoken in; ``timeline_gaps_s``:
  the largest gap the timeline inserted because text was late (0 when it kept up).
- ``words_spoken_ok``: each streamed report's ``words_spoken`` equals the text's words.

Run: ``.venv/bin/python benchmarks/bench_serve_stream.py``.
"""

from __future__ import annotations

import itertools
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.config import load_head  # noqa: E402
from talkinghead.stages.textsource import last_boundary  # noqa: E402
from tests.harness.serve import (  # noqa: E402
    GoalRecorder,
    post,
    recording_sim,
    serve,
    wait_report,
    wait_until,
)

TEXT = (
    "The quick brown fox jumps over the lazy dog, and then it runs away. "
    "Nobody saw where it went. "
    "Later that day, the farmer found it sleeping in the barn."
)
FIRST_CLAUSE = "The quick brown fox jumps over the lazy dog,"
WORDS_PER_PIECE = 3
PIECE_EVERY_S = 0.3
TRIALS = 3


def pieces(text: str, n: int = WORDS_PER_PIECE) -> list[str]:
    """``text`` in pieces of ``n`` words, each with the space after it."""
    words = text.split(" ")
    return [" ".join(words[i : i + n]) + " " for i in range(0, len(words), n)]


def goal_times(rec: GoalRecorder, since: float = -np.inf) -> np.ndarray:
    """When any servo received a goal after ``since`` (sorted)."""
    ids = [s.id for s in load_head().servos]
    return np.sort(np.concatenate([rec.series(i, since)[0] for i in ids]))


def quiet(rec: GoalRecorder, still_s: float = 0.6) -> None:
    """Wait until no goal has been sent for ``still_s`` (the rest ramp after an utterance)."""

    def settled() -> bool:
        times = goal_times(rec, time.monotonic() - still_s)
        return times.size == 0

    wait_until(settled, 60, "the head to hold still", poll=0.1)


def first_goal(rec: GoalRecorder, since: float) -> float | None:
    times = goal_times(rec, since)
    return float(times[0]) if times.size else None


def max_pause(report: dict[str, Any]) -> float:
    """The longest silence between two speech phones of the report (seconds)."""
    speech = [(p[1], p[2]) for p in report["phones"] if p[0] != "sil"]
    return max((b[0] - a[1] for a, b in itertools.pairwise(speech)), default=0.0)


def join_pauses(report: dict[str, Any]) -> list[float]:
    """The silence at each join of two pieces (sentences on the timeline): from the last
    speech phone before the join to the first after it (seconds)."""
    speech = [(p[1], p[2]) for p in report["phones"] if p[0] != "sil"]
    out = []
    for seg in report["sentences"][1:]:
        join = seg["start_s"]
        before = [end for _, end in speech if end <= join + 1e-6]
        after = [start for start, _ in speech if start >= join - 1e-6]
        if before and after:
            out.append(min(after) - max(before))
    return out


def stream_once(url: str, rec: GoalRecorder, sid: str) -> dict[str, Any]:
    quiet(rec)
    opened = time.monotonic()
    sent = ""
    boundary_at: float | None = None
    job = None
    for piece in pieces(TEXT):
        t = time.monotonic()
        status, answer = post(
            f"{url}/say", {"text": piece, "stream": sid, "lang": "en"}, timeout=60
        )
        assert status == 202, answer
        job = job or answer["id"]
        if boundary_at is None and last_boundary(sent + piece) > 0:
            boundary_at = t
        sent += piece
        time.sleep(max(0.0, PIECE_EVERY_S - (time.monotonic() - t)))
    final_at = time.monotonic()
    status, answer = post(
        f"{url}/say", {"text": "", "stream": sid, "final": True, "lang": "en"}, timeout=60
    )
    assert status == 202 and answer["id"] == job, answer
    report = wait_report(url, str(job), timeout=180)
    moved = first_goal(rec, opened)
    assert moved is not None and boundary_at is not None
    return {
        "latency_ms": (moved - boundary_at) * 1e3,
        "before_final": moved < final_at,
        "pause_s": max_pause(report),
        "join_s": max(join_pauses(report), default=0.0),
        "pieces": len(report["sentences"]),
        "gaps_s": max((b - a for a, b in report["gaps"]), default=0.0),
        "words_ok": report["words_spoken"] == re.findall(r"[^\W_]+", TEXT),
        "state": report["state"],
    }


def plain(url: str, rec: GoalRecorder, text: str) -> tuple[float, dict[str, Any]]:
    """A plain ``/say`` of ``text``: POST to first goal (ms) and its report."""
    quiet(rec)
    t = time.monotonic()
    status, answer = post(f"{url}/say", {"text": text, "lang": "en"}, timeout=60)
    assert status == 202, answer
    report = wait_report(url, answer["id"], timeout=180)
    moved = first_goal(rec, t)
    assert moved is not None
    return (moved - t) * 1e3, report


def main() -> None:
    with recording_sim() as (server, rec), serve("--bus", server.path, "--idle", "off") as svc:
        plain(svc.url, rec, "Warm up.")  # models and espeak-ng's English voice warm
        trials = [stream_once(svc.url, rec, f"bench-{i}") for i in range(TRIALS)]
        clause = [plain(svc.url, rec, FIRST_CLAUSE)[0] for _ in range(TRIALS)]
        _, whole = plain(svc.url, rec, TEXT)
    lat = [t["latency_ms"] for t in trials]
    emit(
        "serve_stream",
        {
            "trials": TRIALS,
            "words_per_piece": WORDS_PER_PIECE,
            "piece_every_s": PIECE_EVERY_S,
            "boundary_to_first_goal_ms": {
                "median": round(float(np.median(lat)), 1),
                "max": round(max(lat), 1),
            },
            "plain_clause_post_to_first_goal_ms": {
                "median": round(float(np.median(clause)), 1),
                "max": round(max(clause), 1),
            },
            "target_ms": 150,
            "started_before_final": all(t["before_final"] for t in trials),
            "stream_max_pause_s": round(max(t["pause_s"] for t in trials), 3),
            "plain_max_pause_s": round(max_pause(whole), 3),
            "stream_max_join_pause_s": round(max(t["join_s"] for t in trials), 3),
            "plain_max_join_pause_s": round(max(join_pauses(whole), default=0.0), 3),
            "stream_pieces": [t["pieces"] for t in trials],
            "timeline_gaps_s": round(max(t["gaps_s"] for t in trials), 3),
            "words_spoken_ok": all(t["words_ok"] for t in trials),
            "states": sorted({t["state"] for t in trials}),
        },
    )


if __name__ == "__main__":
    main()
