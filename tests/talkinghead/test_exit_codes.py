"""One exit-status table for every subcommand (issue 20 items 13 and 18): the README's table
is ``cli.EXIT_CODES``; each subcommand given a bad input exits 2 with one line and no
traceback; each one that opens the bus exits 1 for a port another process holds, naming
the holder's pid and program name and never its arguments (the holder here is a real
process that locks the simulator's real pty, with a ``--token`` on its command line).
Also: ``-v``/``-q`` before and after the subcommand, and ``--version``."""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from importlib.metadata import version
from pathlib import Path

import pytest

from talkinghead.cli import EXIT_CODES, configure_logging, log_level, main
from talkinghead.commands import COMMAND_MODULES
from talkinghead.stages.simulator import server_for_head

ROOT = Path(__file__).resolve().parents[2]
SECRET = "s3cret-token-value"
CLIP = ROOT.parent / "shared" / "video-samples" / "bbaf2n.mpg"
HEADER = "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation\n"


def test_the_readme_table_is_the_one_the_cli_uses() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| (\d+) \| (.+) \|$", text, flags=re.MULTILINE)
    assert [int(code) for code, _ in rows] == [0, 1, 2, 130]
    assert {int(code): meaning for code, meaning in rows} == EXIT_CODES


# (argv given a scratch folder, a word the one error line must hold)
BAD_INPUT: dict[str, tuple[Callable[[Path], list[str]], str]] = {
    "phones": (lambda d: ["phones", "Ahoj.", "--lang", "xx-nope"], "xx-nope"),
    "say": (lambda d: ["say", "--trajectory", str(d / "none.csv")], "none.csv"),
    "scan": (lambda d: ["scan", "--port", "/dev/null", "--baud", "12345"], "12345"),
    "calibrate": (lambda d: ["calibrate", "--out", str(d / "no" / "c.toml")], "does not exist"),
    "torque": (lambda d: ["torque", "status", "--head", str(d / "none.toml")], "none.toml"),
    "sim": (lambda d: ["sim", "--fault", "boom=1"], "boom=1"),
    "trajectory": (lambda d: ["trajectory", "--labels", str(d / "none.lab")], "none.lab"),
    "train": (lambda d: ["train", "synthetic:3", "--out", str(d / "m.joblib")], "m.joblib"),
    "evaluate": (lambda d: ["evaluate", str(d / "none"), "--model", "cart"], "none"),
    "render": (lambda d: ["render", "Ahoj."], "nothing to do"),
    "align": (lambda d: ["align", str(d / "none.wav"), "--text", "Ahoj"], "none.wav"),
    "capture": (lambda d: ["capture", str(d / "none.mp4"), "--templates", str(d)], "templates"),
    "templates": (lambda d: ["templates", "--out", str(d / "file.txt")], "file.txt"),
    "corpus": (
        lambda d: ["corpus", str(d / "none"), "--templates", str(d), "--out", str(d / "c")],
        "none",
    ),
    "serve": (lambda d: ["serve", "--host", "0.0.0.0"], "token"),
    "export": (lambda d: ["export", "--gltf", str(d / "head.obj")], "head.obj"),
    "mimic": (lambda d: ["mimic", str(d / "none.mp4")], "none.mp4"),
}


def test_every_subcommand_has_a_bad_input_case() -> None:
    assert set(BAD_INPUT) == set(COMMAND_MODULES)


@pytest.mark.parametrize("command", sorted(BAD_INPUT))
def test_bad_input_exits_2_with_one_line(
    command: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("TALKINGHEAD_TOKEN", raising=False)
    (tmp_path / "file.txt").write_text("a file, not a folder", encoding="utf-8")
    argv, word = BAD_INPUT[command]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv(tmp_path)) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1].startswith(f"talkinghead {command}: error: "), err
    assert word in lines[-1], err
    assert len(lines) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


@pytest.fixture
def held_port() -> Iterator[tuple[str, subprocess.Popen[str]]]:
    """The simulator's pty, locked by another process that has a token in its argv."""
    server = server_for_head(None)
    path = server.start()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from controller.dxl.serial_port import open_exclusive; "
            "p = open_exclusive(sys.argv[1], 1000000); print('held', flush=True); "
            "sys.stdin.read()",
            path,
            "--token",
            SECRET,
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        yield path, holder
    finally:
        holder.communicate("", timeout=30)
        server.stop()


PORT_USERS: dict[str, Callable[[str, Path], list[str]]] = {
    "say": lambda port, d: [
        "say",
        "--trajectory",
        str(d / "t.csv"),
        "--bus",
        port,
        "--report",
        str(d / "r.json"),
    ],
    "scan": lambda port, d: ["scan", "--port", port, "--ids", "1-2"],
    "torque": lambda port, d: ["torque", "status", "--port", port],
    "calibrate": lambda port, d: ["calibrate", "--out", str(d / "c.toml"), "--port", port],
    "serve": lambda port, d: ["serve", "--bus", port, "--port", "0"],
    "mimic": lambda port, d: ["mimic", str(CLIP), "--bus", port],
}


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(PORT_USERS))
def test_a_port_in_use_exits_1_naming_the_holder_without_its_arguments(
    command: str,
    held_port: tuple[str, subprocess.Popen[str]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    port, holder = held_port
    (tmp_path / "t.csv").write_text(HEADER + "0,0,0,0,0\n0.5,0,0,0,0.5\n", encoding="utf-8")
    comm = Path(f"/proc/{holder.pid}/comm").read_text(encoding="utf-8").strip()
    assert main(PORT_USERS[command](port, tmp_path)) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"port {port} is in use by pid {holder.pid} ({comm})" in err, err
    assert SECRET not in err and "--token" not in err
    if command == "say":
        report = (tmp_path / "r.json").read_text(encoding="utf-8")
        assert SECRET not in report and f"pid {holder.pid}" in report
        assert json.loads(report)["faults"]["counts"] == {"port_in_use": 1}
    if command == "calibrate":
        assert not (tmp_path / "c.toml").exists()


def test_levels_from_v_and_q_counts() -> None:
    assert [log_level(v) for v in (-3, -2, -1, 0, 1, 2, 3)] == [
        logging.CRITICAL,
        logging.CRITICAL,
        logging.ERROR,
        logging.WARNING,
        logging.INFO,
        logging.DEBUG,
        logging.DEBUG,
    ]


@pytest.mark.parametrize(
    ("flags", "level"),
    [
        (["-v", "phones"], logging.INFO),
        (["phones", "-v"], logging.INFO),
        (["-v", "phones", "-v"], logging.DEBUG),
        (["phones", "-vv"], logging.DEBUG),
        (["phones", "--quiet"], logging.ERROR),
        (["-q", "phones", "-q"], logging.CRITICAL),
        (["phones"], logging.WARNING),
    ],
)
def test_v_and_q_work_before_and_after_the_subcommand(
    flags: list[str], level: int, capsys: pytest.CaptureFixture[str]
) -> None:
    root = logging.getLogger()
    try:
        assert main([*flags, "Ahoj.", "--json"]) == 0
        assert root.level == level
        assert json.loads(capsys.readouterr().out)["language"] == "cs"
    finally:
        configure_logging(0)


def test_v_shows_info_lines_and_q_hides_notes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = tmp_path / "t.csv"
    csv.write_text(HEADER + "0,0,0,0,0\n0.3,0,0,0,0.4\n", encoding="utf-8")
    report = tmp_path / "r.json"
    try:
        assert main(["say", "--trajectory", str(csv), "--report", str(report), "-v"]) == 0
        err = capsys.readouterr().err
        assert "INFO talkinghead.stages.bus: exit policy" in err, err
        assert f"talkinghead say: wrote {report} (report)" in err
        assert main(["-q", "say", "--trajectory", str(csv), "--report", str(report)]) == 0
        assert capsys.readouterr().err == ""  # no info, no note, no list of files
    finally:
        configure_logging(0)


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"talkinghead {version('talkinghead')}"
