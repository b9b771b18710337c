"""Input paths that are not regular files (issue 20 item 10): a FIFO given as a head file, a
calibration file, a trajectory CSV, a label file, a model file or a text file is refused at
once, naming what it is, instead of waiting forever for a writer. Real FIFOs (``mkfifo``);
each read runs in a thread with a deadline, and a reader stuck on the FIFO is released by
opening its write end, so a regression fails the test instead of hanging it."""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from synthesis.inputs import NotRegularFile, problem, read_bytes, read_text

DEADLINE_S = 20.0
"""A refusal takes microseconds; this only bounds a reader that blocks."""


def _fifo(tmp_path: Path, name: str = "input.fifo") -> Path:
    path = tmp_path / name
    os.mkfifo(path)
    return path


def finishes(fifo: Path, call: Callable[[], Any]) -> BaseException | None:
    """Run ``call``; the exception it raised (``None`` if it returned). Fails the test if it
    is still waiting after the deadline (then its FIFO's write end is opened to free it)."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as exc:
            outcome.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(DEADLINE_S)
    if thread.is_alive():
        with contextlib.suppress(OSError):
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)  # let the stuck reader go
            os.close(fd)
        thread.join(5.0)
        pytest.fail(f"reading the FIFO {fifo} blocked for {DEADLINE_S} s")
    return outcome[0]


def refused(fifo: Path, call: Callable[[], Any]) -> str:
    """The message of the error ``call`` raised on ``fifo``; it must name it a FIFO."""
    exc = finishes(fifo, call)
    assert exc is not None, "a FIFO was read as if it were a file"
    assert isinstance(exc, ValueError | OSError), repr(exc)
    assert "FIFO" in str(exc) and fifo.name in str(exc), str(exc)
    return str(exc)


def test_the_helpers_refuse_a_fifo_a_directory_and_a_device(tmp_path: Path) -> None:
    fifo = _fifo(tmp_path)
    for read in (read_bytes, read_text):
        exc = finishes(fifo, lambda read=read: read(fifo))  # type: ignore[misc]
        assert isinstance(exc, NotRegularFile) and "FIFO" in str(exc.strerror)
    assert problem(fifo) == "is a FIFO (named pipe), not a regular file; give a file"
    assert problem(tmp_path) is not None and "directory" in str(problem(tmp_path))
    assert problem(tmp_path / "none") == "does not exist"
    assert "character device" in str(problem("/dev/null"))
    with pytest.raises(NotRegularFile, match="character device"):
        read_bytes("/dev/zero", limit=10)  # would never end unbounded; refused unread
    regular = tmp_path / "a.txt"
    regular.write_text("abcdef", encoding="utf-8")
    assert problem(regular) is None
    assert read_text(regular, limit=3) == "abcd"  # limit + 1: the caller sees it is over
    assert read_bytes(regular) == b"abcdef"


def test_a_fifo_head_file_is_refused(tmp_path: Path) -> None:
    from controller.config import load_head

    fifo = _fifo(tmp_path, "head.toml")
    message = refused(fifo, lambda: load_head(fifo))
    assert "head file" in message


def test_a_fifo_calibration_file_named_by_the_head_is_refused(tmp_path: Path) -> None:
    from controller.config import default_head_path, load_head

    fifo = _fifo(tmp_path, "cal.toml")
    text = default_head_path().read_text(encoding="utf-8")
    assert "[head]\n" in text
    head = tmp_path / "head.toml"
    head.write_text(text.replace("[head]\n", '[head]\ncalibration = "cal.toml"\n', 1), "utf-8")
    message = refused(fifo, lambda: load_head(head))
    assert "calibration file" in message


def test_a_fifo_trajectory_csv_is_refused(tmp_path: Path) -> None:
    from synthesis.types import Trajectory
    from talkinghead.validate import read_trajectory

    fifo = _fifo(tmp_path, "t.csv")
    assert "trajectory CSV" in refused(fifo, lambda: Trajectory.from_csv(fifo))
    assert "trajectory CSV" in refused(fifo, lambda: read_trajectory(fifo))


def test_fifo_label_files_and_textgrids_are_refused(tmp_path: Path) -> None:
    from synthesis.frontend.labels import read_raw_labels

    for name in ("labels.lab", "labels.TextGrid"):
        fifo = _fifo(tmp_path, name)
        assert "label file" in refused(fifo, lambda fifo=fifo: read_raw_labels(fifo))  # type: ignore[misc]


def test_a_fifo_model_file_is_refused(tmp_path: Path) -> None:
    from synthesis.models import load_model
    from synthesis.models.files import read_model_file

    fifo = _fifo(tmp_path, "model.json")
    assert "model file" in refused(fifo, lambda: read_model_file(fifo))
    assert "model file" in refused(fifo, lambda: load_model(str(fifo)))


def test_a_fifo_text_file_is_refused_and_stdin_still_reads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import io

    from talkinghead.commands.say import read_text_file

    fifo = _fifo(tmp_path, "text.txt")
    assert "--text-file" in refused(fifo, lambda: read_text_file(fifo))
    monkeypatch.setattr("sys.stdin", io.StringIO("Dobrý den."))
    assert read_text_file(Path("-")) == "Dobrý den."


def test_a_fifo_corpus_is_named_for_what_it_is(tmp_path: Path) -> None:
    from synthesis.corpora import load_corpus

    fifo = _fifo(tmp_path, "rec.csv")
    assert "corpus" in refused(fifo, lambda: load_corpus(str(fifo)))


def test_a_fifo_feature_file_or_mesh_is_refused(tmp_path: Path) -> None:
    from face import load_face

    fifo = _fifo(tmp_path, "features.json")
    assert "feature file" in refused(fifo, lambda: load_face(fifo))
    mesh = _fifo(tmp_path, "head.obj")
    assert "mesh file" in refused(mesh, lambda: load_face("mediapipe", mesh))


def test_a_fifo_audio_for_render_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from talkinghead.cli import main

    fifo = _fifo(tmp_path, "speech.wav")
    csv = tmp_path / "t.csv"
    csv.write_text("t,jaw_rotation\n0,0\n0.5,0.5\n", encoding="utf-8")
    argv = ["render", "--trajectory", str(csv), "--audio", str(fifo), "--out", "x.mp4"]
    status: list[int] = []
    assert finishes(fifo, lambda: status.append(main(argv))) is None
    assert status == [2]
    assert f"--audio {fifo} is a FIFO" in capsys.readouterr().err
