"""Stated limits (issue #14 items 7, 9, 11): ``trajectory --fps`` within its range, frame
counts bounded before anything is allocated, ``render --audio`` of a non-audio file, a video
name without ``.mp4``. Each command runs in a subprocess whose address space is capped at
3 GB, so a regression fails the test instead of swapping the machine."""

from __future__ import annotations

import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from synthesis.types import Trajectory
from talkinghead.limits import FPS_RANGE, MAX_FRAMES

CAP_BYTES = 3 * 1024**3


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP_BYTES, CAP_BYTES))


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "talkinghead", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        preexec_fn=_capped,
    )


def error_line(proc: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.parametrize("fps", ["1e9", "0.5", "inf", "nan"])
def test_trajectory_fps_outside_the_range_is_named(fps: str, tmp_path: Path) -> None:
    proc = run(["trajectory", "mama", "--backend", "czech-rules", "--fps", fps], tmp_path)
    assert proc.returncode == 2
    assert f"[{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}]" in error_line(proc)


def test_trajectory_at_the_top_of_the_range_works(tmp_path: Path) -> None:
    proc = run(["trajectory", "mama", "--backend", "czech-rules", "--fps", "1000"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    times = [float(r.split(",")[0]) for r in proc.stdout.splitlines()[1:]]
    assert np.allclose(np.diff(times), 1e-3, atol=1e-6)  # really 1000 frames a second


def test_a_label_file_ending_at_1e12_s_is_one_line(tmp_path: Path) -> None:
    labels = tmp_path / "long.lab"
    labels.write_text("0 0.5 sil\n0.5 1e12 a\n", encoding="utf-8")
    proc = run(["trajectory", "--labels", str(labels)], tmp_path)
    assert proc.returncode == 2
    assert str(labels) in error_line(proc)  # refused by the label reader's or our limit


def test_frames_over_the_limit_are_refused_before_the_model_runs(tmp_path: Path) -> None:
    # 50 minutes of labels at 1000 fps: 3 M frames, over MAX_FRAMES (within every other limit)
    labels = tmp_path / "long.lab"
    labels.write_text("0 0.5 sil\n0.5 3000 a\n", encoding="utf-8")
    proc = run(["trajectory", "--labels", str(labels), "--fps", "1000"], tmp_path)
    assert proc.returncode == 2
    line = error_line(proc)
    assert str(labels) in line and "3000001 frames" in line and f"limit of {MAX_FRAMES}" in line


def test_render_audio_that_is_not_audio_is_one_line(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(np.random.default_rng(1).bytes(5000))
    csv = tmp_path / "t.csv"
    Trajectory(np.array([0.0, 1.0]), np.array([[0, 0, 0, 0], [0.5, 0, 0, 0.5]])).to_csv(csv)
    out = tmp_path / "x.mp4"
    proc = run(
        ["render", "--trajectory", str(csv), "--audio", str(garbage), "--out", str(out)], tmp_path
    )
    assert proc.returncode == 2
    assert "garbage.bin" in error_line(proc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.bin", "t.csv"]


def test_render_video_name_without_mp4_is_refused(tmp_path: Path) -> None:
    csv = tmp_path / "t.csv"
    Trajectory(np.array([0.0, 1.0]), np.zeros((2, 4))).to_csv(csv)
    proc = run(["render", "--trajectory", str(csv), "--out", str(tmp_path / "x.avi")], tmp_path)
    assert proc.returncode == 2
    assert "x.avi" in error_line(proc)


def test_a_column_that_is_no_parameter_is_named_not_played(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``capture`` writes a match_score column; a typo like jaw_rotaton is a column too. Both
    are left out of what plays, and the note on stderr names them (nothing dropped silently)."""
    from talkinghead.validate import read_trajectory

    csv_path = tmp_path / "take.csv"
    csv_path.write_text(
        "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation,match_score\n"
        "0,0.1,0,0,0.1,0.9\n0.5,0.6,0,0,0.4,0.8\n"
    )
    traj = read_trajectory(csv_path)
    assert traj.names == ("lip_opening", "lip_protrusion", "upper_lip_raise", "jaw_rotation")
    assert np.allclose(traj.column("jaw_rotation"), [0.1, 0.4])
    assert "match_score" in capsys.readouterr().err

    typo = tmp_path / "typo.csv"
    typo.write_text("t,lip_opening,jaw_rotaton\n0,0.1,0.2\n1,0.3,0.4\n")
    traj = read_trajectory(typo, complete=False)
    assert traj.names == ("lip_opening",)
    err = capsys.readouterr().err
    assert "jaw_rotaton" in err and "not played" in err
