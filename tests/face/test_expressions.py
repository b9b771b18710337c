"""The expression layer (blink, gaze, brows, smile, frown) and automatic blinks."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from face import Animator, expressions, lips
from face.model import FaceModel
from synthesis.types import EXPRESSIONS
from talkinghead.cli import main

TEN_SECONDS = (
    "Dobrý den, jak se máte? Dnes je krásný den a já vám povím, jak se mluví česky. "
    "Ušij mi modrou košili a přines mi kus chleba. Zítra pojedeme vlakem do Prahy."
)


def _p(anim: Animator, **kw: float) -> np.ndarray:
    p = np.zeros(len(anim.parameters))
    for k, v in kw.items():
        p[anim.parameters.index(k)] = v
    return p


def test_expression_parameters_are_the_shared_names(default_head: FaceModel) -> None:
    assert EXPRESSIONS == ("blink", "gaze_x", "gaze_y", "brow_raise", "smile", "frown")
    assert set(EXPRESSIONS) <= set(default_head.parameters)
    assert set(expressions.EXPRESSION_UNITS) == set(EXPRESSIONS)


def test_blink_closes_the_lids_over_the_iris(
    default_head: FaceModel, default_animator: Animator
) -> None:
    from face.model import Framing
    from face.render import Renderer

    eye = default_head.meshes["eye_left"].vertices.mean(axis=0)
    framing = Framing((float(eye[0]), float(eye[1]), float(eye[2])), 0.04)
    with Renderer(default_head, 120, 90, animator=default_animator, framing=framing) as r:
        shots = [r.render(_p(default_animator, blink=b)).astype(int) for b in (0.0, 0.5, 1.0)]
    # The iris is blue-grey (blue above red); skin and lids are red above blue.
    iris = [int(((s[..., 2] - s[..., 0]) > 20).sum()) for s in shots]
    assert iris[0] > 150 and iris[1] < iris[0] and iris[2] < 0.05 * iris[0], iris


def test_gaze_turns_the_eyes_and_the_lids_follow(
    default_head: FaceModel, default_animator: Animator
) -> None:
    a = default_animator
    eye = default_head.meshes["eye_left"]
    front = int(np.argmax(eye.vertices[:, 2]))  # the pupil's centre
    for name, axis, sign in (("gaze_x", 0, 1.0), ("gaze_x", 0, -1.0), ("gaze_y", 1, 1.0)):
        out = a.deform(_p(a, **{name: sign}))["eye_left"]
        moved = out[front] - eye.vertices[front]
        assert sign * moved[axis] > 0.002, (name, sign, moved)
        # Rigid: every vertex keeps its distance from the centre it turns about.
        c = np.asarray(next(r.pivot for r in default_head.rotations if "eye_left" in r.meshes))
        np.testing.assert_allclose(
            np.linalg.norm(out - c, axis=1), np.linalg.norm(eye.vertices - c, axis=1), atol=1e-9
        )


def test_brows_smile_and_frown_move_their_features(
    default_head: FaceModel, default_animator: Animator
) -> None:
    a = default_animator
    rest = a.rest_vertices()["skin"]
    fp = default_head.feature_points
    corner = fp["8.3"].vertex
    smile = a.deform(_p(a, smile=1.0))["skin"]
    frown = a.deform(_p(a, frown=1.0))["skin"]
    assert smile[corner, 1] - rest[corner, 1] > 0.003 and smile[corner, 0] > rest[corner, 0]
    assert frown[corner, 1] - rest[corner, 1] < -0.002
    raised = a.deform(_p(a, brow_raise=1.0))["skin"] - rest
    # The brows go up; the lips stay where they are.
    assert raised[:, 1].max() > 0.004
    lip_rows = np.concatenate(
        [default_head.meshes["skin"].groups[g] for g in ("upper_lip", "lower_lip")]
    )
    assert np.abs(raised[lip_rows]).max() < 1e-6


def test_a_smile_during_u_still_rounds(default_head: FaceModel, default_animator: Animator) -> None:
    a = default_animator
    width = {
        name: lips.mouth_width(default_head, a.deform(_p(a, **kw)))
        for name, kw in {
            "rest": {},
            "u": {"lip_protrusion": 0.8, "lip_opening": 0.15},
            "smile": {"smile": 0.7},
            "smile+u": {"smile": 0.7, "lip_protrusion": 0.8, "lip_opening": 0.15},
            "smile+i": {"smile": 0.7, "lip_protrusion": -0.6, "lip_opening": 0.2},
        }.items()
    }
    rounding = width["rest"] - width["u"]
    assert rounding > 0.008
    # The smile widens the mouth, and the rounding narrows it just as much on top of that.
    assert width["smile"] > width["rest"]
    assert width["smile"] - width["smile+u"] == pytest.approx(rounding, rel=1e-6)
    assert width["smile+u"] <= 0.85 * width["smile+i"]


def test_blink_track_is_seeded_natural_and_smooth() -> None:
    t = np.arange(0, 120, 0.01)
    a, b = expressions.blink_track(t, seed=3), expressions.blink_track(t, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, expressions.blink_track(t, seed=4))
    starts = expressions.blink_starts(120.0, seed=3)
    assert 15 <= len(starts) <= 60  # 7.5-30 a minute around the resting rate
    assert np.diff(starts).min() >= expressions.MIN_INTERVAL_S
    assert a.min() == 0.0 and a.max() == pytest.approx(1.0, abs=1e-3)
    assert np.abs(np.diff(a)).max() < 0.25  # eased at 100 frames per second
    assert expressions.blink_track(t[t < 1.0], seed=3).max() == 0.0  # not at the very start


def test_blink_clock_gives_the_track_on_a_running_clock() -> None:
    clock = expressions.BlinkClock(seed=5, horizon=60.0)
    t = np.arange(0.0, 60.0, 0.037)
    np.testing.assert_allclose(
        [clock.value(x) for x in t], expressions.blink_track(t, seed=5, duration=60.0), atol=1e-12
    )


def _frames(path: Path, size: tuple[int, int]) -> np.ndarray:
    gen = imageio_ffmpeg.read_frames(str(path))
    next(gen)
    return np.stack([np.frombuffer(f, np.uint8).reshape(size[1], size[0], 3) for f in gen])


@pytest.mark.slow
def test_blinks_in_the_mp4_of_a_ten_second_text_and_no_blink_removes_only_them(
    tmp_path: Path, default_head: FaceModel, default_animator: Animator
) -> None:
    from face.render import Renderer

    w, h = 320, 240
    # One trajectory for both videos: espeak-ng's timing of a text differs slightly from call
    # to call, and a mouth a frame apart between the two would be counted as "something else
    # that changed". The encoder-noise bound below was set on the hand table's movements.
    traj = tmp_path / "ten.csv"
    argv = ["trajectory", TEN_SECONDS, "--model", "cohen-massaro-table", "--out", str(traj)]
    assert main(argv) == 0
    wav = tmp_path / "ten.wav"  # the sound track (only its presence is checked below)
    assert main(["phones", TEN_SECONDS, "--out", str(wav)]) == 0
    out = {}
    for flag in ("blink", "no-blink"):
        path = tmp_path / f"{flag}.mp4"
        argv = ["render", "--trajectory", str(traj), "--audio", str(wav), "--out", str(path)]
        argv += ["--width", str(w), "--height", str(h)]
        assert main(argv + (["--no-blink"] if flag == "no-blink" else [])) == 0
        out[flag] = _frames(path, (w, h)).astype(int)
    # A ten-second clip (the decoder may drop the last frame of one of them).
    n = min(len(out["blink"]), len(out["no-blink"]))
    assert abs(len(out["blink"]) - len(out["no-blink"])) <= 1 and n >= 9.5 * 25
    a, b = out["blink"][:n], out["no-blink"][:n]
    with Renderer(default_head, w, h, animator=default_animator) as r:
        eyes = np.concatenate(
            [r.project(default_head.meshes[m].vertices) for m in ("eye_left", "eye_right")]
        )
    x0, y0 = (eyes.min(axis=0) - 8).astype(int)
    x1, y1 = (eyes.max(axis=0) + 8).astype(int)
    diff = np.abs(a - b).mean(axis=3)  # (frames, h, w)
    in_eyes = diff[:, y0:y1, x0:x1].mean(axis=(1, 2))
    blinking = in_eyes > 4.0
    # Blinks happen (each a few frames), at a natural rate ...
    runs = np.flatnonzero(np.diff(blinking.astype(int)) == 1)
    assert 1 <= len(runs) <= 6, in_eyes.round(1)
    # ... and nothing else in the frame changes (beyond the encoder's noise).
    outside = diff.copy()
    outside[:, y0:y1, x0:x1] = 0
    assert outside.mean() < 0.3 and np.percentile(outside, 99.9) < 12
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(tmp_path / "blink.mp4")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert "Audio: aac" in probe.stderr
