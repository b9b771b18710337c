"""Capture speed (``talkinghead capture``) at 640x480.

Renders, once, a 640x480 video of a known trajectory and the default template set (150
templates) with the real CLI, then measures on this machine:

- capture time per frame and as a real-time factor (time / video length), the default
  tracker and with appearance PCA (20 components);
- the baseline in the same run: decoding the same frames alone (OpenCV), so
  ``matching_ms_per_frame`` is what locating and matching add;
- the accuracy of that run (correlation with the known trajectory), so speed is never
  bought silently with quality;
- landmark capture (``capture``'s default, MediaPipe Face Mesh) on the same rendered video
  (``landmarks_*``: time per frame once started, real-time factor, the detector's one-off
  start-up, correlation with the known trajectory)
  and on a real face at 640x480: a shared GRID clip scaled up with OpenCV
  (``real_landmarks_*``, when ../shared/video-samples is there).

Prints the figures as one JSON line (the last line).
Run: ``PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_capture.py``
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from envelope import emit

from capture import (
    OUTPUTS,
    MouthTracker,
    capture_video,
    fit_speaker,
    frames,
    load_templates,
    make_detector,
    measure_video,
)
from synthesis.types import PARAMETERS, Trajectory

TEXT = "Dobrý den, jak se máte? Dnes je krásné počasí a řeřicha roste na zahradě."
REAL = Path(__file__).resolve().parents[2] / "shared" / "video-samples" / "brbk7n.mpg"


def _upscale(src: Path, dst: Path, size: tuple[int, int] = (640, 480)) -> None:
    """The clip resized to ``size`` (mp4v), as a 640x480 camera would give it."""
    import cv2

    cap = cv2.VideoCapture(str(src))
    writer = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, size)
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        writer.write(cv2.resize(frame, size, interpolation=cv2.INTER_LINEAR))
    writer.release()
    cap.release()


def _landmarks(video: Path, decode_s: float, n: int, label: str) -> dict[str, object]:
    """Landmark capture of ``video``: speed once the detector has started (its start-up,
    loading the models, is a one-off, given apart), and the track for the accuracy figures."""
    fps, stream = frames(video)
    first = next(stream)
    t0 = time.perf_counter()
    detector = make_detector()
    detector.detect(first)
    startup = time.perf_counter() - t0
    detector.close()
    detector = make_detector()
    detector.detect(first)  # this detector's own start-up, off the clock
    t0 = time.perf_counter()
    track = measure_video(video, detector=detector)
    spent = time.perf_counter() - t0
    detector.close()
    return {
        f"{label}_startup_s": round(startup, 3),
        f"{label}_ms_per_frame": round(spent / n * 1000, 2),
        f"{label}_fps": round(n / spent, 1),
        f"{label}_rtf": round(spent / (n / fps), 4),
        f"{label}_detect_ms_per_frame": round((spent - decode_s) / n * 1000, 2),
        f"{label}_face_frames": int(track.found.sum()),
        "_track": track,
    }


def _decode(video: Path) -> tuple[int, float]:
    _, stream = frames(video)
    t0 = time.perf_counter()
    n = sum(1 for _ in stream)
    return n, time.perf_counter() - t0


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
        # Landmark capture on the same rendered video, against the known trajectory.
        got = _landmarks(root / "v.mp4", decode, n, "landmarks")
        track = got.pop("_track")
        out.update(got)
        track = track.normalized(fit_speaker(track))  # type: ignore[attr-defined]
        ok = track.found
        truth = known.select(PARAMETERS).at(track.times)
        out["landmarks_r"] = {
            p: round(float(np.corrcoef(truth[ok, j], track.params[ok, OUTPUTS.index(p)])[0, 1]), 3)
            for j, p in enumerate(PARAMETERS)
            if truth[ok, j].std() > 0
        }
        out["landmarks_faster_than_real_time"] = bool(out["landmarks_rtf"] < 1.0)  # type: ignore[operator]
        if REAL.is_file():
            real = root / "real640.mp4"
            _upscale(REAL, real)
            n_real, decode_real = _decode(real)
            got = _landmarks(real, decode_real, n_real, "real_landmarks")
            got.pop("_track")
            out.update(got)
            out["real_frames"] = n_real
            out["real_faster_than_real_time"] = bool(out["real_landmarks_rtf"] < 1.0)  # type: ignore[operator]
        emit("capture", out)


if __name__ == "__main__":
    main()
