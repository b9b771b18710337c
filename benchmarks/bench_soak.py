"""Soak benchmark: ``say`` of long texts over the simulated bus, memory flat in text length.

Each run is the real command line, ``talkinghead say --text-file FILE --report R.json``, in
its own process, with the default head on the in-process simulator (a real pty, the real
dynamixel-sdk), for the same wall time; then Ctrl-C (SIGINT), as a user stops a long text.
Texts of 2k, 20k and 200k characters (Czech sentences; 200k is some 3.7 hours of speech)
are compared: with synthesis a few sentences ahead of playback and played audio dropped,
the 200k run's peak RSS should match the 2k run's, the baseline measured in the same
benchmark. The child's RSS is read from /proc every 0.2 s; frames sent, late and skipped
come from its report.

Run: ``.venv/bin/python benchmarks/bench_soak.py [SECONDS]`` (default 45 s a run); the
last line is JSON.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from envelope import emit

SENTENCES = (
    "Dobrý den, jak se máte?",
    "Dnes je krásný den a slunce svítí nad městem.",
    "Pojďme se projít do parku, než začne pršet.",
    "Vlak odjíždí v osm večer z hlavního nádraží.",
    "Král řekl, že Pavel byl včera v lese.",
    "Na stole leží kniha, kterou jsem četl minulý týden.",
    "Kolik stojí lístek do Brna a zpátky?",
    "Děti si hrají na zahradě s malým psem.",
    "Zítra ráno pojedeme autem k babičce na venkov.",
    "Ve škole jsme se učili o historii naší země.",
)
LENGTHS = (2_000, 20_000, 200_000)
POLL_S = 0.2


def make_text(chars: int) -> str:
    """Czech text of exactly ``chars`` characters, the sentences cycled with a counter."""
    parts: list[str] = []
    total, i = 0, 0
    while total < chars:
        sentence = f"{SENTENCES[i % len(SENTENCES)]} Věta číslo {i + 1}."
        parts.append(sentence)
        total += len(sentence) + 1
        i += 1
    return " ".join(parts)[:chars]


def rss_mb(pid: int) -> float | None:
    """Resident set size of ``pid`` in MB, ``None`` once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def soak(chars: int, seconds: float, folder: Path) -> dict[str, Any]:
    """One ``say`` of ``chars`` characters for ``seconds`` of playback, then SIGINT."""
    text_file = folder / f"text_{chars}.txt"
    text_file.write_text(make_text(chars), encoding="utf-8")
    report = folder / f"report_{chars}.json"
    command = ["say", "--text-file", str(text_file), "--report", str(report)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "talkinghead", "-v", *command],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    assert proc.stderr is not None
    err_fd = proc.stderr.fileno()
    os.set_blocking(err_fd, False)
    samples: list[tuple[float, float]] = []
    started: float | None = None
    stopped: float | None = None
    t0 = time.monotonic()
    log = ""
    while proc.poll() is None:
        with contextlib.suppress(BlockingIOError):
            log += os.read(err_fd, 65536).decode("utf-8", "replace")
        now = time.monotonic()
        if started is None and "playback started" in log:
            started = now
        rss = rss_mb(proc.pid)
        if rss is not None:
            samples.append((now - t0, rss))
        if started is not None and now - started >= seconds:
            proc.send_signal(signal.SIGINT)
            stopped = now - t0
            break
        if now - t0 > seconds + 120:
            proc.kill()
            raise RuntimeError(f"say of {chars} characters never started playing:\n{log}")
        time.sleep(POLL_S)
    while proc.poll() is None:
        rss = rss_mb(proc.pid)
        if rss is not None:
            samples.append((time.monotonic() - t0, rss))
        time.sleep(POLL_S)
    data = json.loads(report.read_text(encoding="utf-8"))
    rss_values = [r for _, r in samples]
    # Growth over the second half of playback (start-up allocation over, before Ctrl-C).
    play_start = (started or t0) - t0
    end = stopped if stopped is not None else samples[-1][0]
    half = [(t, r) for t, r in samples if play_start + seconds / 2 <= t <= end]
    slope = (
        (half[-1][1] - half[0][1]) / (half[-1][0] - half[0][0]) * 60.0
        if len(half) >= 2 and half[-1][0] > half[0][0]
        else None
    )
    frames = data["frames"]
    return {
        "chars": chars,
        "returncode": proc.returncode,
        "played_s": data["timelines"]["servo_s"],
        "peak_rss_mb": max(rss_values),
        "rss_growth_mb_per_min": slope,
        "frames_sent": frames["sent"],
        "frames_late": frames["late"],
        "frames_skipped": frames["skipped"],
        "sentences": len(data["sentences"]),
        "gaps": len(data["gaps"]),
        "most_ahead": data["synthesis"]["most_ahead"],
        "ended": data["exit"]["ended"],
        "error": data["error"],
        "faults": data["faults"]["counts"],
    }


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 45.0
    runs: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-soak-") as tmp:
        for chars in LENGTHS:
            run = soak(chars, seconds, Path(tmp))
            runs[str(chars)] = run
            growth = run["rss_growth_mb_per_min"]
            print(
                f"{chars:>7} chars, {run['played_s']:.1f} s played: peak RSS "
                f"{run['peak_rss_mb']:.0f} MB (growth "
                f"{'n/a' if growth is None else f'{growth:.1f}'} MB/min in the second half), "
                f"{run['frames_late']} of {run['frames_sent']} frames late, "
                f"{run['frames_skipped']} skipped, {run['sentences']} sentences, "
                f"{run['gaps']} gaps, at most {run['most_ahead']} ahead; rc {run['returncode']}"
            )
    base, big = runs[str(LENGTHS[0])], runs[str(LENGTHS[-1])]
    figures = {
        "seconds": seconds,
        "runs": runs,
        "peak_rss_mb_200k": big["peak_rss_mb"],
        "late_frames_200k": big["frames_late"],
        "frames_200k": big["frames_sent"],
        # Flat in text length: 1.0 means the 200k run peaked where the 2k baseline did.
        "peak_rss_ratio_200k_vs_2k": big["peak_rss_mb"] / base["peak_rss_mb"],
    }
    emit("soak", figures)


if __name__ == "__main__":
    main()
