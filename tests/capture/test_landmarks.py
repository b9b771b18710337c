"""Head pose, raw measures and the speaker's normalization on constructed landmarks, with
answers known in closed form (no detector involved)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from capture import CaptureError, FaceTrack, SpeakerNormalizer
from capture import landmarks as lm
from capture import reference as ref
from capture.detector import MIN_SIDE, check_frame
from capture.normalize import CLOSED_SHARE, MIN_SPANS, OUTPUTS, SPANS
from synthesis.types import Trajectory

M = {name: i for i, name in enumerate(lm.MEASURES)}


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Head rotation (degrees): yaw about y, pitch about -x (chin up), roll about z."""
    a, b, c = (math.radians(v) for v in (yaw, pitch, roll))
    ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx.T


def _face(seed: int = 0) -> np.ndarray:
    """A face in the reference's frame (478, 3) mm: the rigid landmarks exactly where the
    reference has them, the others scattered over a face-sized box."""
    rng = np.random.default_rng(seed)
    face = rng.uniform([-60, -120, -40], [60, 20, 20], (ref.N_LANDMARKS, 3))
    for i, xyz in ref.REFERENCE_MM.items():
        face[i] = xyz
    return face


def _to_pixels(
    face: np.ndarray, scale: float, rotation: np.ndarray, shift: np.ndarray
) -> np.ndarray:
    """What a camera would give: turned, scaled, moved, then in pixel axes (y down, z away)."""
    head = scale * face @ rotation.T + shift
    return head * np.array([1.0, -1.0, -1.0])


def test_the_pose_fit_recovers_a_known_similarity_transform() -> None:
    face = _face()
    rot = _rotation(25.0, -10.0, 15.0)
    pixels = _to_pixels(face, 3.7, rot, np.array([320.0, -240.0, 50.0]))
    aligned, rotation, scale, rms = lm.align(pixels)
    assert float(scale) == pytest.approx(3.7, rel=1e-9)
    np.testing.assert_allclose(rotation, rot, atol=1e-9)
    np.testing.assert_allclose(aligned, face, atol=1e-8)
    assert float(rms) < 1e-8
    for angles in ((25.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 15.0)):
        _, r, _, _ = lm.align(_to_pixels(face, 2.0, _rotation(*angles), np.zeros(3)))
        np.testing.assert_allclose(lm.angles_deg(r), angles, atol=1e-6)


def test_measures_do_not_change_when_the_head_turns_moves_and_scales() -> None:
    face = _face(1)
    still = lm.measure(lm.align(_to_pixels(face, 2.0, np.eye(3), np.zeros(3)))[0])
    poses = [(30.0, 0.0, 0.0), (0.0, 20.0, -30.0), (-15.0, -12.0, 40.0)]
    batch = np.stack(
        [_to_pixels(face, s, _rotation(*p), np.array([100.0, -80.0, 0.0]))
         for s, p in zip((0.5, 1.3, 4.0), poses, strict=True)]
    )  # fmt: skip
    moved = lm.measure(lm.align(batch)[0])  # the batch path, three frames at once
    np.testing.assert_allclose(moved, np.broadcast_to(still, moved.shape), atol=1e-8)


def test_a_rigid_fit_off_the_face_lowers_the_confidence() -> None:
    face = _face(2)
    pixels = _to_pixels(face, 1.5, np.eye(3), np.array([320.0, -200.0, 0.0]))
    _, rot, _, rms = lm.align(pixels)
    good = float(lm.confidence(pixels, rot, rms, (640, 480)))
    bent = pixels.copy()
    bent[list(ref.RIGID[:7])] += np.array([0.0, 1.5 * 40.0, 0.0])  # the nose 40 mm off
    _, rot_b, _, rms_b = lm.align(bent)
    assert good == pytest.approx(1.0)
    assert float(rms_b) > lm.FIT_BAD_MM * 0.9
    assert float(lm.confidence(bent, rot_b, rms_b, (640, 480))) < 0.2
    turned = _to_pixels(face, 1.5, _rotation(70.0, 0.0, 0.0), np.array([320.0, -200.0, 0.0]))
    _, rot_t, _, rms_t = lm.align(turned)
    assert float(lm.confidence(turned, rot_t, rms_t, (640, 480))) == 0.0
    # Half the landmarks out of the frame: at most half the confidence.
    shifted = pixels + np.array([640.0 - np.median(pixels[:, 0]), 0.0, 0.0])
    _, rot_s, _, rms_s = lm.align(shifted)
    assert float(lm.confidence(shifted, rot_s, rms_s, (640, 480))) <= 0.6


def test_measures_by_hand() -> None:
    face = np.zeros((ref.N_LANDMARKS, 3))
    for (u, low), gap in zip(ref.INNER_GAP_PAIRS, (6.0, 3.0, 3.0), strict=True):
        face[u, 1], face[low, 1] = gap / 2, -gap / 2
    face[list(ref.OUTER_CORNERS), 0] = (-25.0, 25.0)
    face[list(ref.CHIN), 1] = -110.0
    face[ref.UPPER_LIP_OUTER] = (0.0, -60.0, 12.0)
    face[ref.LOWER_LIP_OUTER, 2] = 8.0
    for outer, inner, up, low, iris in ref.EYES:
        side = 1.0 if outer == 263 else -1.0
        face[outer, 0], face[inner, 0] = side * 40.0, side * 16.0
        face[up, 1], face[low, 1] = 4.0, -2.0
        face[iris] = (side * 28.0 + 2.4, 0.6, 0.0)
    m = lm.measure(face)
    assert m[M["lip_gap_mm"]] == pytest.approx(4.0)
    assert m[M["mouth_width_mm"]] == pytest.approx(50.0)
    assert m[M["jaw_drop_mm"]] == pytest.approx(110.0)
    assert m[M["upper_lip_mm"]] == pytest.approx(-60.0)
    assert m[M["lip_forward_mm"]] == pytest.approx(
        (12.0 + 8.0) / (2 + 2 * len(ref.INNER_GAP_PAIRS))
    )
    assert m[M["eye_open"]] == pytest.approx(6.0 / 24.0)
    assert m[M["iris_x"]] == pytest.approx(2.4 / 24.0)
    assert m[M["iris_y"]] == pytest.approx(0.6 / 24.0)


def _raw(n: int = 201) -> np.ndarray:
    """Raw measures with known spreads: the gap 0..10 mm, the chin 100..106, the rest fixed."""
    raw = np.zeros((n, len(lm.MEASURES)))
    raw[:, M["lip_gap_mm"]] = np.linspace(0.0, 10.0, n)
    raw[:, M["jaw_drop_mm"]] = np.linspace(100.0, 106.0, n)
    raw[:, M["mouth_width_mm"]] = 50.0
    raw[:, M["eye_open"]] = 0.3
    return raw


def test_the_normalizer_maps_the_percentiles_to_0_and_1() -> None:
    raw = _raw()
    norm = SpeakerNormalizer(low=2.0, high=98.0).fit(raw)
    assert norm.zero_["lip_opening"] == pytest.approx(0.2)
    assert norm.one_["lip_opening"] == pytest.approx(9.8)
    probe = _raw(3)
    probe[:, M["lip_gap_mm"]] = (0.2, 5.0, 12.0)
    probe[:, M["jaw_drop_mm"]] = (100.12, 103.0, 99.0)
    out = norm.transform(probe)
    k = OUTPUTS.index("lip_opening")
    np.testing.assert_allclose(out[:, k], [0.0, (5.0 - 0.2) / 9.6, 1.0])
    j = OUTPUTS.index("jaw_rotation")
    np.testing.assert_allclose(out[:, j], [0.0, (103.0 - 100.12) / 5.76, 0.0])
    # A measure that never moves gets the smallest span, not a blown-up scale.
    r = OUTPUTS.index("upper_lip_raise")
    assert (
        norm.one_["upper_lip_raise"] - norm.zero_["upper_lip_raise"] == MIN_SPANS["upper_lip_raise"]
    )
    assert np.all(out[:, r] == 0.0)


def test_protrusion_blink_and_gaze_scales() -> None:
    raw = _raw()
    raw[:, M["mouth_width_mm"]] = np.linspace(46.0, 54.0, len(raw))  # rounding 27 -> 23 mm
    norm = SpeakerNormalizer().fit(raw)
    probe = np.repeat(_raw(1), 4, axis=0)
    probe[:, M["mouth_width_mm"]] = (50.0, 46.0, 54.0, 60.0)
    probe[:, M["eye_open"]] = (0.3, 0.3 * CLOSED_SHARE, 0.3 * (1 + CLOSED_SHARE) / 2, 0.5)
    probe[:, M["iris_x"]] = (0.0, SPANS["gaze_x"], -SPANS["gaze_x"] / 2, 1.0)
    out = norm.transform(probe)
    p = out[:, OUTPUTS.index("lip_protrusion")]
    assert p[0] == pytest.approx(0.0, abs=1e-9)  # the median is neutral
    assert p[1] == pytest.approx(1.0, abs=0.03) and p[2] == pytest.approx(-1.0, abs=0.03)
    assert p[3] == -1.0  # clipped
    np.testing.assert_allclose(out[:, OUTPUTS.index("blink")], [0.0, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(out[:, OUTPUTS.index("gaze_x")], [0.0, 1.0, -0.5, 1.0])


def test_nan_frames_stay_nan_and_do_not_teach_the_normalizer() -> None:
    raw = _raw()
    spoiled = raw.copy()
    spoiled[::3] = np.nan
    norm = SpeakerNormalizer().fit(spoiled)
    assert norm.n_frames_ == len(raw) - len(raw[::3])
    out = norm.transform(spoiled)
    assert np.all(np.isnan(out[::3])) and np.all(np.isfinite(out[1::3]))
    with pytest.raises(CaptureError, match="no frame with a face"):
        SpeakerNormalizer().fit(np.full((4, len(lm.MEASURES)), np.nan))
    with pytest.raises(CaptureError, match="not fitted"):
        SpeakerNormalizer().transform(raw)


def test_partial_fit_keeps_the_last_window_of_frames() -> None:
    raw = _raw()
    norm = SpeakerNormalizer(window=50)
    for row in raw:
        norm.partial_fit(row)
    np.testing.assert_allclose(norm.zero_["lip_opening"], np.percentile(raw[-50:, 0], 2.0))
    assert norm.n_frames_ == 50


def test_a_calibration_file_round_trips_and_bad_ones_are_named(tmp_path: Path) -> None:
    norm = SpeakerNormalizer().fit(_raw())
    path = norm.save(tmp_path / "me.json")
    again = SpeakerNormalizer.load(path)
    np.testing.assert_array_equal(again.transform(_raw(7)), norm.transform(_raw(7)))
    (tmp_path / "bad.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(CaptureError, match="not a capture calibration"):
        SpeakerNormalizer.load(tmp_path / "bad.json")
    data = norm.to_dict()
    data["zero"]["lip_opening"] = float("inf")
    (tmp_path / "inf.json").write_text(json.dumps(data))
    with pytest.raises(CaptureError, match="non-finite"):
        SpeakerNormalizer.load(tmp_path / "inf.json")


def test_frames_without_a_face_are_reported_not_written(tmp_path: Path) -> None:
    raw = _raw(10)
    raw[[0, 4, 5]] = np.nan
    track = FaceTrack(raw, np.where(np.isnan(raw[:, 0]), 0.0, 0.9), np.zeros((10, 3)), 25.0,
                      (640, 480)).normalized(SpeakerNormalizer().fit(raw))  # fmt: skip
    assert track.missing_spans() == [(0, 0), (4, 5)]
    out = track.to_csv(tmp_path / "t.csv")
    traj = Trajectory.from_csv(out)
    assert traj.names == (*OUTPUTS, "confidence")
    np.testing.assert_allclose(traj.times, np.array([1, 2, 3, 6, 7, 8, 9]) / 25.0)
    no_face = FaceTrack(np.full((3, len(lm.MEASURES)), np.nan), np.zeros(3), np.zeros((3, 3)),
                        25.0, (640, 480), np.full((3, len(OUTPUTS)), np.nan))  # fmt: skip
    with pytest.raises(CaptureError, match="no frame shows a face"):
        no_face.trajectory()


def test_frames_too_small_for_a_face_are_refused() -> None:
    with pytest.raises(CaptureError, match=r"1x1 pixels; a face needs at least"):
        check_frame(np.zeros((1, 1, 3), np.uint8), "video x.mp4")
    with pytest.raises(CaptureError, match="uint8 BGR"):
        check_frame(np.zeros((64, 64), np.uint8))
    assert check_frame(np.zeros((MIN_SIDE, MIN_SIDE, 3), np.uint8)).shape == (32, 32, 3)
