"""Bad input to ``say`` is refused before the bus is touched (issue #14 items 5, 8, 11): one
line naming the input, exit 2, and the simulator (served on a real pty in this process,
driven by the real dynamixel-sdk) received not a single byte, so no servo was torqued. No
report and no temporary file or folder is left anywhere."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from sim import PtyServer
from talkinghead.cli import main
from talkinghead.commands.sim_setup import server_for_head
from talkinghead.limits import MAX_SAY_CHARS

HEADER = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"


@pytest.fixture
def sim() -> Iterator[PtyServer]:
    server = server_for_head(None)
    server.start()
    yield server
    server.stop()


@pytest.fixture
def scratch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty folder that stands for /tmp: ``tempfile`` hands out paths inside it."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _file(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


CASES: dict[str, tuple[Callable[[Path], list[str]], str]] = {
    # name: (argv after "say" given tmp_path, what the one error line must name)
    "unknown language": (lambda d: ["Ahoj.", "--lang", "xx-nope"], "xx-nope"),
    "emoji only": (lambda d: ["😀😀 🎉"], "nothing speakable"),
    "blank text": (lambda d: ["   "], "empty"),
    "unknown model": (lambda d: ["Ahoj.", "--model", "no-such-model"], "no-such-model"),
    "csv missing a column": (
        lambda d: [
            "--trajectory",
            str(_file(d, "m.csv", "t,lip_opening,lip_protrusion\n0,0,0\n1,0.5,0\n")),
        ],
        "no column upper_lip_raise, jaw_rotation",
    ),
    "csv not utf-8": (
        lambda d: ["--trajectory", str(_file(d, "latin.csv", HEADER.encode() + b"0,0,0,0,\xe9\n"))],
        "latin.csv is not UTF-8",
    ),
    "csv times all negative": (
        lambda d: ["--trajectory", str(_file(d, "neg.csv", HEADER + "-2,0,0,0,0\n-1,0,0,0,1\n"))],
        "t=-2",
    ),
    "csv with no frames": (
        lambda d: ["--trajectory", str(_file(d, "empty.csv", HEADER))],
        "no frames",
    ),
    "csv value 1e308": (
        lambda d: [
            "--trajectory",
            str(_file(d, "huge.csv", HEADER + "0,0,0,0,0\n1,1e308,0,0,0\n")),
        ],
        "lip_opening at t=1.0 is 1e+308",
    ),
    "csv lasting a year": (
        lambda d: ["--trajectory", str(_file(d, "long.csv", HEADER + "0,0,0,0,0\n3e7,0,0,0,1\n"))],
        "over the limit",
    ),
    "video not mp4": (lambda d: ["Ahoj.", "--video", str(d / "x.avi")], "x.avi: use a file"),
    "report a directory": (lambda d: ["Ahoj.", "--report", str(d)], "is a directory"),
    "audio a directory": (lambda d: ["Ahoj.", "--audio", str(d)], "is a directory"),
    "report not json": (lambda d: ["Ahoj.", "--report", str(d / "r.txt")], ".json"),
    "audio in no directory": (
        lambda d: ["Ahoj.", "--audio", str(d / "nope" / "a.wav")],
        "does not exist",
    ),
    "text over the limit": (
        lambda d: ["--text-file", str(_file(d, "long.txt", "a" * (MAX_SAY_CHARS + 1)))],
        f"more than {MAX_SAY_CHARS} characters",
    ),
}


def refused_untouched(
    command: str,
    argv: list[str],
    sim: PtyServer,
    capsys: pytest.CaptureFixture[str],
    named: str,
) -> None:
    """``command ARGV --bus SIM`` exits 2 with one line naming ``named``, and the simulator
    received not one byte."""
    status = main([command, *argv, "--bus", str(sim.path)])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"talkinghead {command}: error:"), err
    assert named in lines[0], lines[0]
    stats = sim.bus.stats()
    assert stats["bytes_received"] == 0 and stats["packets_received"] == 0  # untouched


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_before_the_bus_is_touched(
    case: str,
    sim: PtyServer,
    scratch: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    make_argv, named = CASES[case]
    outputs = tmp_path / "out"
    outputs.mkdir()
    argv = make_argv(outputs)
    report = tmp_path / "r.json"
    if "--report" not in argv:
        argv += ["--report", str(report)]
    refused_untouched("say", argv, sim, capsys, named)
    assert not report.exists()
    leftovers = [p.name for p in outputs.iterdir() if p.suffix not in (".csv", ".txt")]
    assert leftovers == []
    assert list(scratch.iterdir()) == []
