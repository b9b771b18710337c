"""Core types: validation, interpolation, CSV and TextGrid round trips."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from synthesis.types import PARAMETERS, PAUSE, Phone, Trajectory, Utterance


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("", 0.0, 1.0), "non-empty"),
        ((" a", 0.0, 1.0), "whitespace"),
        (("a", -0.1, 1.0), "negative"),
        (("a", 1.0, 1.0), "after start"),
        (("a", 0.0, math.nan), "finite"),
        (("a", 0.0, math.inf), "finite"),
    ],
)
def test_phone_rejects_bad_values(args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Phone(*args)


def test_phone_properties() -> None:
    p = Phone("a", 0.2, 0.6)
    assert p.duration == pytest.approx(0.4)
    assert p.centre == pytest.approx(0.4)
    assert not p.is_pause and Phone(PAUSE, 0, 1).is_pause


def test_utterance_rejects_overlap_and_bad_energy() -> None:
    with pytest.raises(ValueError, match="overlapping"):
        Utterance("x", "cs", (Phone("a", 0, 0.5), Phone("b", 0.4, 0.8)))
    with pytest.raises(ValueError, match="sorted"):
        Utterance("x", "cs", (Phone("a", 0.5, 0.6), Phone("b", 0.0, 0.4)))
    with pytest.raises(ValueError, match="one value per phone"):
        Utterance("x", "cs", (Phone("a", 0, 0.5),), energy=np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="no phones"):
        Utterance("x", "cs", ())
    with pytest.raises(ValueError, match="shape"):
        Utterance("x", "cs", (Phone("a", 0, 0.5),), audio=np.zeros((2, 3)))


def test_utterance_duration_and_symbols() -> None:
    u = Utterance("ma", "cs", (Phone("m", 0, 0.1), Phone("a", 0.1, 0.3)), audio=np.zeros(10))
    assert u.duration == pytest.approx(0.3)
    assert u.symbols == ("m", "a")
    assert u.audio is not None and u.audio.dtype == np.float32


def _traj() -> Trajectory:
    t = np.array([0.0, 0.1, 0.3])
    v = np.array([[0, 0, 0, 0], [1, -1, 0.5, 0.2], [0, 1, 1, 1]], dtype=float)
    return Trajectory(t, v)


def test_trajectory_validation() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        Trajectory(np.array([0.0, 0.0]), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="rows"):
        Trajectory(np.array([0.0, 1.0]), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="names"):
        Trajectory(np.array([0.0]), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="lip_protrusion at t=1.0 is nan"):
        v = np.zeros((2, 4))
        v[1, 1] = np.nan
        Trajectory(np.array([0.0, 1.0]), v)
    with pytest.raises(ValueError, match="unique"):
        Trajectory(np.array([0.0]), np.zeros((1, 2)), ("a", "a"))


def test_trajectory_at_is_linear_between_frames_and_holds_outside() -> None:
    tr = _traj()
    # t = 0.2 is halfway between frames 1 and 2: the mean of the two rows.
    np.testing.assert_allclose(tr.at(0.2), [0.5, 0.0, 0.75, 0.6], atol=1e-12)
    np.testing.assert_allclose(tr.at(0.05), [0.5, -0.5, 0.25, 0.1], atol=1e-12)
    np.testing.assert_allclose(tr.at(-1.0), tr.values[0])
    np.testing.assert_allclose(tr.at(9.0), tr.values[-1])
    assert tr.at(np.array([0.0, 0.1])).shape == (2, 4)
    with pytest.raises(ValueError):
        tr.at(math.nan)


def test_trajectory_sample_grid() -> None:
    tr = _traj()
    s = tr.sample(100)
    assert len(s) == 31  # 0 .. 0.30 s in 10 ms steps, both ends included
    np.testing.assert_allclose(np.diff(s.times), 0.01)
    np.testing.assert_allclose(s.values, tr.at(s.times))
    assert s.names == PARAMETERS
    with pytest.raises(ValueError, match="fps"):
        tr.sample(0)


def test_csv_round_trip(tmp_path: Path) -> None:
    tr = _traj()
    path = tmp_path / "t.csv"
    text = tr.to_csv(path)
    assert text.splitlines()[0] == "t," + ",".join(PARAMETERS)
    back = Trajectory.from_csv(path)
    np.testing.assert_allclose(back.times, tr.times)
    np.testing.assert_allclose(back.values, tr.values, atol=1e-6)
    assert back.names == tr.names


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("", "empty"),
        ("x,a\n0,1\n", "header"),
        ("t,a\n0,1\n1\n", "line 3 has 1 fields"),
        ("t,a\n0,zz\n", "line 2 has a non-numeric"),
        ("t,a\n", "no frames"),
        ("t,a\n1,0\n0,1\n", "strictly increasing"),
    ],
)
def test_csv_errors_name_the_problem(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        Trajectory.from_csv(path)


def test_textgrid_round_trip(tmp_path: Path) -> None:
    tr = _traj()
    phones = [Phone("m", 0.0, 0.1), Phone("a", 0.1, 0.3)]
    path = tmp_path / "t.TextGrid"
    tr.to_textgrid(path, phones)
    back = Trajectory.from_textgrid(path)
    assert back.names == PARAMETERS
    np.testing.assert_allclose(back.values, tr.values)
    np.testing.assert_allclose(back.times, tr.times)
    only = Trajectory.from_textgrid(path, ["jaw_rotation"])
    np.testing.assert_allclose(only.values[:, 0], tr.column("jaw_rotation"))
    with pytest.raises(ValueError, match="no point tier 'tongue'"):
        Trajectory.from_textgrid(path, ["tongue"])


def test_from_csv_refuses_huge_values_negative_times_and_names_a_non_utf8_file(
    tmp_path: Path,
) -> None:
    header = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"
    with pytest.raises(ValueError, match=r"within ±1e\+06; jaw_rotation at t=1.0 is 1e\+308"):
        Trajectory.from_csv(header + "0,0,0,0,0\n1,0,0,0,1e308\n")
    with pytest.raises(ValueError, match="line 2 has t=-1; times start at 0"):
        Trajectory.from_csv(header + "-1,0,0,0,0\n1,0,0,0,1\n")
    latin = tmp_path / "latin.csv"
    latin.write_bytes(header.encode() + "0,0,0,0,0\n# é\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"latin\.csv is not UTF-8 text \(byte 0xe9"):
        Trajectory.from_csv(latin)
    edge = Trajectory(np.array([0.0]), np.array([[1e6, -1e6, 0.0, 0.0]]))
    assert edge.values.max() == 1e6  # the bound itself is allowed
