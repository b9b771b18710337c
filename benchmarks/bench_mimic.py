"""``mimic`` on the simulated head: frame-to-goal latency and the twin's fidelity, on real faces.

Each GRID clip of ../shared/video-samples is played as a camera would deliver it (25 fps,
frames dropped when capture falls behind) into ``talkinghead mimic`` on the default head:
first on the in-process simulator, then on an external ``talkinghead sim --pty`` (its own
process, the real dynamixel-sdk over the pty), with the speaker's calibration fitted on the
clip (``--calibration``), and once more in-process with the live start (no calibration: the
first second sets the rest and range).

Frame-to-goal latency: from the instant a frame is delivered (its slot on the video's clock)
to the end of the first servo frame that carries its parameters (goals written and the
positions read back): capture (MediaPipe, about 11 ms a frame here) plus the wait for the
next servo frame (up to one period) plus the frame's bus work. The goal (issue #23) is a
p50 under one video frame plus one servo period (40 + 20 ms); ``p50_over_goal`` is the ratio.

Read failures: ``reads_lost_share``, the share of servo reads (frames x servos) that gave no
position (a reply missed the frame's read budget), and ``read_timeouts`` from the fault log.
MediaPipe runs in a worker process (:mod:`capture.worker`): in the servo loop's process it
held the GIL through those deadlines.

Fidelity: per articulatory parameter, the measured twin against what each frame commanded,
``r`` (as ``say`` reports it), ``r_at_lag`` (the twin moved back by its lag: a live head
cannot lead) and ``lag_s``; mean over the clips.

Prints the figures as one JSON line (the last line).
Run: ``.venv/bin/python benchmarks/bench_mimic.py``
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit

from capture.faces import fit_speaker, measure_video
from talkinghead.stages.mimic import MimicOptions, mimic

CLIPS = Path(__file__).resolve().parents[2] / "shared" / "video-samples"
NAMES = ("bbaf2n", "brbk7n", "lbax4n")
ARTICULATION = ("lip_opening", "lip_protrusion", "upper_lip_raise", "jaw_rotation")


def _run(video: Path, calibration: Path | None, bus: str | None) -> dict[str, Any]:
    opts = MimicOptions(video=video, bus=bus,
                        calibration=None if calibration is None else str(calibration))  # fmt: skip
    result = mimic(opts)
    if result.error is not None:
        raise SystemExit(f"mimic {video} failed: {result.error}")
    assert result.samples is not None and result.recording is not None
    measured = result.recording.array("measured")  # NaN: a servo read that gave nothing
    return {"report": result.report, "latency": result.samples.latency_ms(),
            "reads": measured.size, "reads_lost": int(np.isnan(measured).sum())}  # fmt: skip


def _summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    lat = np.concatenate([r["latency"] for r in runs])
    reports = [r["report"] for r in runs]
    capture_p50 = float(np.median([r["latency"]["capture_ms"]["p50"] for r in reports]))
    out: dict[str, Any] = {
        "frame_to_goal_ms_p50": float(np.percentile(lat, 50)),
        "frame_to_goal_ms_p95": float(np.percentile(lat, 95)),
        "frame_to_goal_ms_max": float(lat.max()),
        "samples": int(lat.size),
        "capture_ms_p50": capture_p50,
        "frames_read": sum(r["input"]["read"] for r in reports),
        "frames_dropped": sum(r["input"]["dropped"] + r["input"]["skipped"] for r in reports),
        "servo_frames_skipped": sum(r["frames"]["skipped"] for r in reports),
        "faults": sum(r["faults"]["total"] for r in reports),
        "read_timeouts": sum(r["faults"]["counts"].get("timeout", 0) for r in reports),
        "reads_lost_share": sum(r["reads_lost"] for r in runs) / sum(r["reads"] for r in runs),
    }
    goal = reports[0]["latency"]["goal_ms"]
    out["goal_ms"] = goal
    out["p50_over_goal"] = out["frame_to_goal_ms_p50"] / goal
    for name in ARTICULATION:
        entries = [r["fidelity"]["parameters"][name] for r in reports]
        for key in ("r", "r_at_lag", "lag_s"):
            values = [e[key] for e in entries if e.get(key) is not None]
            out[f"{name}_{key}"] = float(np.mean(values)) if values else None
    return out


def main() -> None:
    clips = [CLIPS / f"{n}.mpg" for n in NAMES]
    missing = [c for c in clips if not c.is_file()]
    if missing:
        raise SystemExit(f"shared clips missing: {missing}")
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        calibs = []
        for c in clips:
            path = Path(tmp) / f"{c.stem}.json"
            fit_speaker(measure_video(c, smoothing=0.0)).save(path)
            calibs.append(path)
        inproc = [_run(c, k, None) for c, k in zip(clips, calibs, strict=True)]
        live_start = [_run(c, None, None) for c in clips]
        sim = subprocess.Popen([sys.executable, "-m", "talkinghead", "sim", "--pty"],
                               stdout=subprocess.PIPE, text=True)  # fmt: skip
        try:
            assert sim.stdout is not None
            port = sim.stdout.readline().strip()
            external = [_run(c, k, port) for c, k in zip(clips, calibs, strict=True)]
        finally:
            sim.terminate()
            sim.wait(timeout=30)
    figures = {
        "in_process": _summary(inproc),
        "external_pty": _summary(external),
        "live_start": _summary(live_start),
        "load_average": load,
        "clips": list(NAMES),
    }
    for label, part in figures.items():
        if isinstance(part, dict):
            print(f"{label}: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                            for k, v in part.items()))  # fmt: skip
    emit("mimic", figures)


if __name__ == "__main__":
    main()
