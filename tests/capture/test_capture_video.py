"""Capture of a video the project rendered from a known trajectory, with templates rendered
from the same head (issue #13 acceptance): the trajectory comes back, also scaled by 0.8,
shifted by 20 px and with noise added. Real pyrender, ffmpeg and OpenCV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture import SCORE_COLUMN, capture_video, load_templates
from synthesis.types import PARAMETERS, Trajectory
from tests.capture.conftest import cli

pytestmark = pytest.mark.slow
cv2 = pytest.importorskip("cv2")

THRESHOLDS = {"lip_opening": 0.9, "jaw_rotation": 0.9, "lip_protrusion": 0.8}


def _distort(src: Path, dst: Path, scale: float, shift: tuple[int, int], noise: float) -> None:
    """Scale about the centre, shift and add Gaussian noise to every frame (mp4v)."""
    cap = cv2.VideoCapture(str(src))
    fps = cap.get(cv2.CAP_PROP_FPS)
    rng = np.random.default_rng(0)
    writer = None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        h, w = frame.shape[:2]
        m = np.array(
            [[scale, 0, (1 - scale) * w / 2 + shift[0]], [0, scale, (1 - scale) * h / 2 + shift[1]]]
        )
        out = cv2.warpAffine(frame, m, (w, h), borderMode=cv2.BORDER_REPLICATE)
        if noise:
            out = np.clip(out + rng.normal(0, noise, out.shape), 0, 255).astype(np.uint8)
        if writer is None:
            writer = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        writer.write(out)
    assert writer is not None
    writer.release()
    cap.release()


def _correlations(known: Trajectory, captured: Trajectory) -> dict[str, float]:
    truth = known.select(PARAMETERS).at(captured.times)
    return {
        name: float(np.corrcoef(truth[:, j], captured.column(name))[0, 1])
        for j, name in enumerate(PARAMETERS)
        if name in THRESHOLDS
    }


def _check(rendered: dict[str, Path], video: Path, label: str) -> dict[str, float]:
    known = Trajectory.from_csv(rendered["trajectory"])
    result = capture_video(video, load_templates(rendered["templates"]))
    assert result.fps == pytest.approx(25.0)
    r = _correlations(known, result.trajectory())
    print(f"\ncapture {label}: r = { {k: round(v, 3) for k, v in r.items()} }")
    for name, floor in THRESHOLDS.items():
        assert r[name] >= floor, (label, name, r[name])
    return r


def test_capture_recovers_the_rendered_trajectory(rendered: dict[str, Path]) -> None:
    _check(rendered, rendered["video"], "as rendered")


def test_capture_survives_scale_shift_and_noise(rendered: dict[str, Path]) -> None:
    root = rendered["root"]
    _distort(rendered["video"], root / "small.mp4", 0.8, (20, 20), 0.0)
    _check(rendered, root / "small.mp4", "x0.8, +20 px")
    _distort(rendered["video"], root / "noisy.mp4", 1.0, (0, 0), 12.0)
    _check(rendered, root / "noisy.mp4", "noise sigma 12")
    _distort(rendered["video"], root / "both.mp4", 0.8, (-20, 20), 12.0)
    _check(rendered, root / "both.mp4", "x0.8, -20/+20 px, noise")


def test_the_cli_writes_a_csv_at_the_video_frame_rate(rendered: dict[str, Path]) -> None:
    out = rendered["root"] / "captured.csv"
    done = cli(
        "capture",
        str(rendered["video"]),
        "--templates",
        str(rendered["templates"]),
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    traj = Trajectory.from_csv(out)
    assert traj.names == (*PARAMETERS, SCORE_COLUMN)
    np.testing.assert_allclose(np.diff(traj.times), 1 / 25, atol=1e-6)
    score = traj.column(SCORE_COLUMN)
    assert np.all((score > 0.5) & (score <= 1.0))
    frames = int(cv2.VideoCapture(str(rendered["video"])).get(cv2.CAP_PROP_FRAME_COUNT))
    assert len(traj) == frames


def test_pca_matching_also_recovers_lip_opening(rendered: dict[str, Path]) -> None:
    from capture import MouthTracker

    templates = load_templates(rendered["templates"])
    known = Trajectory.from_csv(rendered["trajectory"])
    result = capture_video(rendered["video"], templates, tracker=MouthTracker(templates, pca=20))
    assert _correlations(known, result.trajectory())["lip_opening"] >= 0.9
