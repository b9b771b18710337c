"""Landmark capture on real talking faces: the GRID clips in ../shared/video-samples (three
speakers, 360x288, 25 fps). Real MediaPipe Face Mesh, OpenCV and ffmpeg.

- Capture follows the visible lips and jaw: lip_opening against the landmark inner-lip gap,
  held-out landmarks and the dark mouth pixels (:mod:`capture.references`), jaw_rotation
  against the nose-chin distance. No constant of capture was set on these clips' scores.
- The same clip turned and scaled with OpenCV (into 640x480) gives the same parameters
  within :data:`TOLERANCE`.
- The CLI: a clip without a face is one line and exit 2; so is a 1x1 video.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capture import OUTPUTS, fit_speaker, measure_video
from capture.references import score_video, transformed_clip
from synthesis.types import Trajectory
from tests.capture.conftest import cli

pytestmark = pytest.mark.slow
cv2 = pytest.importorskip("cv2")
pytest.importorskip("mediapipe")

CLIPS = Path(__file__).resolve().parents[3] / "shared" / "video-samples"
NAMES = ("bbaf2n", "brbk7n", "lbax4n")

TOLERANCE = {
    "lip_opening": 0.06,
    "lip_protrusion": 0.35,
    "upper_lip_raise": 0.15,
    "jaw_rotation": 0.12,
    "blink": 0.06,
    "gaze_x": 0.15,
    "gaze_y": 0.12,
    "brow_raise": 0.06,
    "smile": 0.12,
}
"""Mean absolute difference per frame (parameter units) allowed between a clip and the same
clip turned or scaled, each normalized on itself as a user would: the detector's landmarks
move by 0.3-0.8 mm from one rendering of a face to another, which the small spans of
protrusion (a few millimetres) and the jaw (4-7 mm) make largest."""


def _clip(name: str) -> Path:
    path = CLIPS / f"{name}.mpg"
    if not path.is_file():
        pytest.skip(f"shared clip {path} is not here")
    return path


def test_capture_follows_the_visible_lips_and_jaw_on_the_shared_clips() -> None:
    scores = {name: score_video(str(_clip(name))) for name in NAMES}
    for name, s in scores.items():
        print(f"\n{name}: " + ", ".join(f"{k} {v:.3f}" for k, v in s.items()))
        assert s["face_frames"] == s["frames"]  # a frontal face in every frame
        assert s["jaw_rotation_r_nose_chin"] >= 0.6, (name, s)
        # The independent, image-based reference: each clip on its own.
        assert s["lip_opening_r_dark_opening"] >= 0.75, (name, s)
    mean = {k: np.mean([s[k] for s in scores.values()]) for k in next(iter(scores.values()))}
    assert mean["lip_opening_r_landmark_gap"] >= 0.85, mean
    assert mean["lip_opening_r_held_out_gap"] >= 0.85, mean
    assert mean["lip_opening_r_dark_opening"] >= 0.85, mean


@pytest.mark.parametrize(("angle", "scale"), [(20.0, 1.0), (0.0, 0.6), (-25.0, 1.6)])
def test_a_turned_or_scaled_face_gives_the_same_parameters(
    tmp_path: Path, angle: float, scale: float
) -> None:
    src = _clip("brbk7n")
    base = measure_video(src)
    base = base.normalized(fit_speaker(base))
    moved = measure_video(transformed_clip(src, tmp_path / "moved.mp4", angle, scale))
    assert moved.size == (640, 480)
    assert moved.found.all()
    roll = np.median(moved.angles[:, 2] - base.angles[:, 2])
    assert roll == pytest.approx(angle, abs=2.0)  # both counter-clockwise as seen
    moved = moved.normalized(fit_speaker(moved))
    assert base.params is not None and moved.params is not None
    diff = np.abs(moved.params - base.params).mean(axis=0)
    print(f"\nturn {angle:g} deg, x{scale:g}: " + ", ".join(
        f"{n} {d:.3f}" for n, d in zip(OUTPUTS, diff, strict=True)))  # fmt: skip
    for name, d in zip(OUTPUTS, diff, strict=True):
        assert d <= TOLERANCE[name], (name, d)
    # And the lips themselves follow frame by frame.
    k = OUTPUTS.index("lip_opening")
    assert np.corrcoef(base.params[:, k], moved.params[:, k])[0, 1] > 0.95


def test_the_streaming_api_gives_what_the_whole_video_gives() -> None:
    """FaceCapture, one frame at a time (as a camera feeds it), with the speaker's
    calibration, gives per frame what capture of the whole video gives unsmoothed."""
    from capture import FaceCapture

    src = _clip("bbaf2n")
    whole = measure_video(src, smoothing=0.0)
    speaker = fit_speaker(whole)
    expected = whole.normalized(speaker).params
    assert expected is not None
    cap = cv2.VideoCapture(str(src))
    got = []
    with FaceCapture(normalizer=speaker) as live:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            result = live.process(frame)
            assert result is not None and set(result.params) == set(OUTPUTS)
            assert 0.0 <= result.confidence <= 1.0
            got.append([result.params[n] for n in OUTPUTS])
    np.testing.assert_allclose(np.array(got), expected, atol=1e-9)
    # Without a calibration it adapts: after the clip it has learned the speaker's scale.
    adaptive = FaceCapture()
    cap = cv2.VideoCapture(str(src))
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        adaptive.process(frame)
    adaptive.close()
    assert adaptive.normalizer.n_frames_ == len(got)
    assert adaptive.normalizer.zero_["lip_opening"] == pytest.approx(
        speaker.zero_["lip_opening"], abs=0.5
    )


def _one_line_error(done: object, match: str) -> None:
    assert done.returncode == 2, done.stderr  # type: ignore[attr-defined]
    lines = done.stderr.strip().splitlines()  # type: ignore[attr-defined]
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr  # type: ignore[attr-defined]
    assert match in lines[0], lines[0]


def test_a_clip_without_a_face_is_one_line_and_exit_2(tmp_path: Path) -> None:
    cap = cv2.VideoCapture(str(_clip("bbaf2n")))
    path = tmp_path / "wall.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (96, 96))
    for _ in range(20):
        ok, frame = cap.read()
        assert ok
        writer.write(np.ascontiguousarray(frame[0:96, 0:96]))  # the blue screen behind him
    writer.release()
    out = tmp_path / "wall.csv"
    _one_line_error(cli("capture", str(path), "--out", str(out)), "no face in any of the 20")
    assert not out.exists()


def test_a_1x1_video_is_one_line_and_exit_2(tmp_path: Path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "dot.mp4"
    writer = imageio_ffmpeg.write_frames(
        str(path), (1, 1), fps=25, codec="mpeg4", macro_block_size=1
    )
    writer.send(None)
    for _ in range(5):
        writer.send(np.zeros((1, 1, 3), np.uint8))
    writer.close()
    ok, frame = cv2.VideoCapture(str(path)).read()
    assert ok and frame.shape == (1, 1, 3)  # a real, readable 1x1 video
    _one_line_error(cli("capture", str(path)), "is 1x1 pixels; a face needs at least 32x32")
    templates = tmp_path / "tpl"
    from capture import save_templates

    save_templates(templates, [np.zeros((16, 16, 3), np.uint8)], np.zeros((1, 4)))
    _one_line_error(
        cli("capture", str(path), "--templates", str(templates)), "is 1x1 pixels; a face needs"
    )


def test_the_cli_writes_every_parameter_and_a_calibration_reproduces_them(
    tmp_path: Path,
) -> None:
    src = _clip("lbax4n")
    out, calib = tmp_path / "a.csv", tmp_path / "me.json"
    done = cli("capture", str(src), "--out", str(out), "--save-calibration", str(calib))
    assert done.returncode == 0, done.stderr
    assert "75 of 75 frames" in done.stdout
    traj = Trajectory.from_csv(out)
    assert traj.names == (*OUTPUTS, "confidence")
    np.testing.assert_allclose(np.diff(traj.times), 1 / 25, atol=1e-6)
    assert np.all((traj.values[:, :4].min(axis=0) >= -1.0) & (traj.values[:, :4].max(axis=0) <= 1))
    # Lips closed somewhere and wide open somewhere in a sentence of speech.
    assert traj.column("lip_opening").min() < 0.05 and traj.column("lip_opening").max() > 0.9
    again = tmp_path / "b.csv"
    done = cli("capture", str(src), "--out", str(again), "--calibration", str(calib))
    assert done.returncode == 0, done.stderr
    assert "from calibration" in done.stdout
    np.testing.assert_allclose(Trajectory.from_csv(again).values, traj.values, atol=2e-4)
