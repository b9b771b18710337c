"""Capture accuracy on real talking faces: landmark capture against the template method, per
clip, in one run.

On each GRID clip of ../shared/video-samples (and on the same clips turned 20 degrees and
shrunk to 0.6 inside 640x480, which no constant of capture was set on), the captured
``lip_opening`` is correlated with three references (:mod:`capture.references`): the
landmark inner-lip gap 13-14 (the issue's reference; capture reads the same landmarks, so
this checks its pose fit and normalization), held-out inner-lip landmarks, and the dark
mouth pixels inside the lip contour (image-based); ``jaw_rotation`` with the nose-chin
distance. The template method (``capture --templates``, the default 150-template set rendered
from the project's head by ``talkinghead templates``) is scored against the same references
of the same clip.

Prints the figures as one JSON line (the last line).
Run: ``PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_capture_real.py``
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from envelope import emit

from capture import capture_video, load_templates, measure_video
from capture.references import (
    correlation,
    landmark_gap,
    nose_chin,
    score_video,
    transformed_clip,
)

CLIPS = Path(__file__).resolve().parents[2] / "shared" / "video-samples"
NAMES = ("bbaf2n", "brbk7n", "lbax4n")


def _templates(root: Path) -> Path:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    done = subprocess.run(
        [sys.executable, "-m", "talkinghead", "templates", "--out", str(root / "tpl")],
        capture_output=True,
        text=True,
        env=env,
    )
    if done.returncode != 0:
        raise SystemExit(f"talkinghead templates failed: {done.stderr}")
    return root / "tpl"


def _template_scores(video: Path, templates: Path) -> dict[str, float]:
    """The template method's lip_opening and jaw_rotation against the landmark references."""
    result = capture_video(video, load_templates(templates))
    points = measure_video(video, keep_landmarks=True).landmarks
    assert points is not None
    n = min(len(points), result.params.shape[0])
    return {
        "lip_opening_r_landmark_gap": correlation(result.params[:n, 0], landmark_gap(points[:n])),
        "jaw_rotation_r_nose_chin": correlation(result.params[:n, 3], nose_chin(points[:n])),
    }


def main() -> None:
    if not all((CLIPS / f"{n}.mpg").is_file() for n in NAMES):
        raise SystemExit(f"the shared clips are not in {CLIPS}")
    out: dict[str, object] = {"clips": list(NAMES)}
    with tempfile.TemporaryDirectory(prefix="bench-capture-real-") as tmp:
        root = Path(tmp)
        templates = _templates(root)
        per_clip: dict[str, dict[str, float]] = {}
        transformed: dict[str, dict[str, float]] = {}
        tmpl: dict[str, dict[str, float]] = {}
        for name in NAMES:
            clip = CLIPS / f"{name}.mpg"
            per_clip[name] = {k: round(v, 3) for k, v in score_video(str(clip)).items()}
            tmpl[name] = {k: round(v, 3) for k, v in _template_scores(clip, templates).items()}
            for label, (angle, scale) in {"turn20": (20.0, 1.0), "x0.6": (0.0, 0.6)}.items():
                moved = transformed_clip(clip, root / f"{name}_{label}.mp4", angle, scale)
                scores = score_video(str(moved))
                transformed[f"{name}_{label}"] = {k: round(v, 3) for k, v in scores.items()}
        out["landmarks"] = per_clip
        out["landmarks_transformed"] = transformed
        out["templates"] = tmpl
        for label, table in (("landmarks", per_clip), ("transformed", transformed)):
            for key in (
                "lip_opening_r_landmark_gap",
                "lip_opening_r_held_out_gap",
                "lip_opening_r_dark_opening",
                "jaw_rotation_r_nose_chin",
            ):
                out[f"{label}_mean_{key}"] = round(
                    float(np.mean([s[key] for s in table.values()])), 3
                )
        for key in ("lip_opening_r_landmark_gap", "jaw_rotation_r_nose_chin"):
            out[f"templates_mean_{key}"] = round(float(np.mean([s[key] for s in tmpl.values()])), 3)
    emit("capture_real", out)


if __name__ == "__main__":
    main()
