"""Capture speed (``talkinghead capture``) at 640x480.

Renders, once, a 640x480 video of a known trajectory and the default template set (150
templates) with the real CLI, then measures on this machine:

- capture time per frame and as a real-time factor (time / video length), the default
  tracker and with appearance PCA (20 components);
- the baseline in the same run: decoding the same frames alone (OpenCV), so
  ``matching_ms_per_frame`` is what locating and matching add;
- the accuracy of that run (correlation with the known trajectory), so speed is never
  bought silently with quality.

Prints the figures as one JSON line (the last line).
Run: ``PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_capture.py``
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from capture import MouthTracker, capture_video, frames, load_templates
from synthesis.types import PARAMETERS, Trajectory

TEXT = "Dobrý den, jak se máte? Dnes je krásné počasí a řeřicha roste na zahradě."


def _cli(*args: str) -> None:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    done = subprocess.run(
        [sys.executable, "-m", "talkinghead", *args], capture_output=True, text=True, env=env
    )
    if done.returncode != 0:
        raise SystemExit(f"talkinghead {' '.join(args)} failed: {done.stderr}")


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-capture-") as tmp:
        root = Path(tmp)
        _cli("templates", "--out", str(root / "tpl"))
        _cli("trajectory", TEXT, "--out", str(root / "traj.csv"))
        _cli("render", "--trajectory", str(root / "traj.csv"), "--out", str(root / "v.mp4"))
        templates = load_templates(root / "tpl")
        known = Trajectory.from_csv(root / "traj.csv")
        fps, stream = frames(root / "v.mp4")
        t0 = time.perf_counter()
        n = sum(1 for _ in stream)
        decode = time.perf_counter() - t0
        video_s = n / fps
        out: dict[str, object] = {
            "benchmark": "capture",
            "width": 640,
            "height": 480,
            "frames": n,
            "video_s": round(video_s, 3),
            "templates": len(templates),
            "decode_ms_per_frame": round(decode / n * 1000, 2),
        }
        for label, tracker in (
            ("default", MouthTracker(templates)),
            ("pca20", MouthTracker(templates, pca=20)),
        ):
            t0 = time.perf_counter()
            result = capture_video(root / "v.mp4", templates, tracker=tracker)
            spent = time.perf_counter() - t0
            truth = known.select(PARAMETERS).at(result.times)
            r = {
                p: round(float(np.corrcoef(truth[:, j], result.params[:, j])[0, 1]), 3)
                for j, p in enumerate(PARAMETERS)
                if truth[:, j].std() > 0 and result.params[:, j].std() > 0
            }
            out[f"{label}_ms_per_frame"] = round(spent / n * 1000, 2)
            out[f"{label}_fps"] = round(n / spent, 1)
            out[f"{label}_rtf"] = round(spent / video_s, 4)
            out[f"{label}_matching_ms_per_frame"] = round((spent - decode) / n * 1000, 2)
            out[f"{label}_r"] = r
        out["faster_than_real_time"] = bool(out["default_rtf"] < 1.0)  # type: ignore[operator]
        print(json.dumps(out))


if __name__ == "__main__":
    main()
