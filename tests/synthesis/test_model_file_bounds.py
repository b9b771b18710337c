"""Model files that are valid JSON but not a model's numbers, or far too big (issue 20 items
10 and 11): refused in one line naming the field or the limit, before anything is built from
them. The files are the shipped default model with one field changed by hand."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from synthesis.models import load_model
from synthesis.models.files import (
    DEFAULT_FILE,
    MAX_MODEL_FILE_BYTES,
    MAX_MODEL_NUMBER,
    read_model_file,
)

DEFAULT = Path(__file__).resolve().parents[2] / "synthesis" / "data" / DEFAULT_FILE


def _with(tmp_path: Path, old: str, new: str, name: str = "m.json") -> Path:
    """The default model's text with ``old`` (which must occur once) replaced by ``new``."""
    text = DEFAULT.read_text(encoding="utf-8")
    assert text.count(old) == 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def _n_frames() -> str:
    """The ``"n_frames": N`` text of the default model, as written."""
    learned = json.loads(DEFAULT.read_text(encoding="utf-8"))["learned"]
    return f'"n_frames": {learned["n_frames"]}'


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        ("Infinity", "Infinity"),
        ("-Infinity", "-Infinity"),
        ("NaN", "NaN"),
        ("1e400", "1e400"),  # a float that parses to inf
        ("2e15", "2e15"),  # finite, beyond MAX_MODEL_NUMBER
        ("9" * 5000, "99999999999999999999..."),  # past Python's int-from-text limit
    ],
)
def test_non_finite_or_huge_numbers_are_refused_naming_the_field(
    tmp_path: Path, value: str, shown: str
) -> None:
    path = _with(tmp_path, _n_frames(), f'"n_frames": {value}')
    with pytest.raises(ValueError) as info:
        read_model_file(path)
    message = str(info.value)
    assert f"field learned.n_frames is {shown}" in message, message
    assert str(path) in message and f"{MAX_MODEL_NUMBER:g}" in message


def test_the_field_is_named_inside_lists_too(tmp_path: Path) -> None:
    data = json.loads(DEFAULT.read_text(encoding="utf-8"))
    data["learned"]["train_rmse"][2] = float("inf")  # json.dumps writes Infinity
    path = tmp_path / "m.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(ValueError, match=r"field learned\.train_rmse\[2\] is Infinity"):
        load_model(str(path))


def test_numbers_within_the_bound_still_load(tmp_path: Path) -> None:
    path = _with(tmp_path, _n_frames(), f'"n_frames": {int(MAX_MODEL_NUMBER)}')
    assert read_model_file(path).n_frames_ == int(MAX_MODEL_NUMBER)


def test_a_model_padded_past_the_size_limit_is_refused_unread(tmp_path: Path) -> None:
    data = json.loads(DEFAULT.read_text(encoding="utf-8"))
    data["info"]["padding"] = ""
    text = json.dumps(data)
    pad = MAX_MODEL_FILE_BYTES + 1 - len(text.encode("utf-8"))
    data["info"]["padding"] = "x" * pad
    path = tmp_path / "padded.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    assert path.stat().st_size == MAX_MODEL_FILE_BYTES + 1
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as info:
            read_model_file(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    message = str(info.value)
    assert "MAX_MODEL_FILE_BYTES" in message and str(MAX_MODEL_FILE_BYTES) in message
    assert peak < 1_000_000, peak  # refused from its size: not read, not parsed
    # The same padding a byte under the limit is a model file as any other.
    data["info"]["padding"] = "x" * (pad - 2)
    path.write_text(json.dumps(data), encoding="utf-8")
    assert read_model_file(path).n_frames_ > 0


def test_the_command_line_gives_one_line_and_exit_2(tmp_path: Path) -> None:
    path = _with(tmp_path, _n_frames(), '"n_frames": Infinity')
    proc = subprocess.run(
        [sys.executable, "-m", "talkinghead", "trajectory", "Ahoj", "--model", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "learned.n_frames" in proc.stderr
