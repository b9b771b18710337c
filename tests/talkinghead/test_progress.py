"""Progress of long jobs (issue 20 item 16): a line with a count, a bar and the time left on a
terminal, nothing when stderr is not one. The line itself is checked with a fake clock and
a fake terminal; ``scan`` and an MP4 ``render`` run as real processes with stderr on a real
pseudo-terminal (python's ``pty``) and on a pipe. SIGTERM during a scan ends it as Ctrl-C
does: exit 130."""

from __future__ import annotations

import io
import json
import os
import pty
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from synthesis.types import Trajectory
from talkinghead.progress import Progress, Ticker, duration, on_terminal, set_quiet
from talkinghead.stages.simulator import server_for_head

CLI = [sys.executable, "-m", "talkinghead"]
ROOT = Path(__file__).resolve().parents[2]


class FakeTerminal(io.StringIO):
    """A stderr that says it is a terminal (what the progress line sees)."""

    def isatty(self) -> bool:
        return True


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_line_has_a_count_a_bar_and_the_time_left() -> None:
    clock, term = FakeClock(), FakeTerminal()
    bar = Progress("scan", 200, unit="IDs", stream=term, clock=clock)
    assert bar.enabled
    clock.now += 10.0
    bar.update(50)  # 50 in 10 s: 150 more take 30 s
    assert bar.line() == "scan  50/200 IDs  [#####...............]   25%  30 s left"
    clock.now += 0.05
    bar.update(60)  # within REDRAW_S of the last draw: not drawn
    assert term.getvalue().count("\r") == 1
    clock.now += 1.0
    bar.update(200)  # the end is always drawn
    assert "200/200 IDs" in term.getvalue() and "100%" in term.getvalue()
    longest = max(len(line) for line in term.getvalue().split("\r"))
    bar.close()
    assert term.getvalue().endswith("\r" + " " * longest + "\r")  # the line is cleared


def test_the_time_left_leaves_the_start_up_out() -> None:
    clock = FakeClock()
    bar = Progress("render", 100, unit="frames", stream=FakeTerminal(), clock=clock)
    clock.now += 60.0  # a renderer starting up: no frame yet
    bar.update(1)
    assert bar.line().endswith("1:39:00 h left")  # one frame a minute, so far
    clock.now += 2.0
    bar.update(3)  # two frames in 2 s since the first: 97 more take 97 s
    assert bar.line().endswith("1:37 min left")


def test_unknown_totals_show_the_count_and_the_time_so_far() -> None:
    clock = FakeClock()
    bar = Progress("say", unit="s", stream=FakeTerminal(), clock=clock)
    clock.now += 75.0
    bar.update(3.5, None, "queued")
    assert bar.line() == "say  3.5 s  1:15 min so far  queued"
    assert duration(3 * 3600 + 62) == "3:01:02 h"


def test_nothing_is_written_off_a_terminal_or_under_quiet() -> None:
    pipe = io.StringIO()  # isatty() is False
    with Progress("scan", 10, stream=pipe) as bar:
        for k in range(10):
            bar.update(k + 1)
    assert pipe.getvalue() == "" and not on_terminal(pipe)
    set_quiet(True)
    try:
        assert not on_terminal(FakeTerminal())
        assert not Progress("x", 1, stream=FakeTerminal()).enabled
    finally:
        set_quiet(False)


def test_a_ticker_polls_until_it_is_left() -> None:
    term = FakeTerminal()
    seen: list[int] = []

    def poll() -> tuple[float, float | None, str | None]:
        seen.append(1)
        return float(len(seen)), 1000.0, None

    with Ticker(Progress("say", unit="s", stream=term), poll):
        deadline = time.monotonic() + 10.0
        while len(seen) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
    n = len(seen)
    time.sleep(0.5)
    assert n >= 2 and len(seen) == n  # it stopped with the block
    assert "/1000 s" in term.getvalue() and term.getvalue().endswith("\r")


def test_say_server_waiting_shows_seconds_played_of_seconds_synthesized() -> None:
    from talkinghead.commands.say import _playing

    clock, term = FakeClock(), FakeTerminal()
    bar = Progress("say", unit="s of audio", stream=term, clock=clock)
    on_poll = _playing(bar)
    on_poll({"state": "queued", "audio_duration_s": None, "timelines": {"servo_s": None}})
    assert bar.line().startswith("say  0 s of audio  0 s so far  queued")
    clock.now += 10.0
    on_poll({"state": "speaking", "audio_duration_s": 40.0, "timelines": {"servo_s": 8.0}})
    assert bar.line() == "say  8/40 s of audio  [####................]   20%  40 s left  speaking"
    assert "speaking" in term.getvalue()


def test_a_job_without_steps_shows_the_time_so_far() -> None:
    clock = FakeClock()
    bar = Progress("train", stream=FakeTerminal(), clock=clock)
    clock.now += 12.0
    bar.update(0.0, None, "fitting cart to 300 recordings")
    assert bar.line() == "train  12 s so far  fitting cart to 300 recordings"


def run_with_stderr_on(
    cmd: list[str],
    terminal: bool,
    timeout: float = 120.0,
    when: Callable[[str], bool] | None = None,
    then: Callable[[subprocess.Popen[bytes]], None] | None = None,
) -> tuple[int, str, str]:
    """Run ``cmd`` with stderr on a new pty (``terminal``) or a pipe; (status, stdout,
    stderr). Once the stderr read so far satisfies ``when``, ``then(proc)`` is called."""
    master = slave = None
    if terminal:
        master, slave = pty.openpty()
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=slave if terminal else subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        cwd=ROOT,
    )
    if slave is not None:
        os.close(slave)
    err = proc.stderr.fileno() if proc.stderr is not None else master
    assert err is not None and proc.stdout is not None
    chunks: list[bytes] = []
    deadline = time.monotonic() + timeout
    fired = False
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([err], [], [], 0.1)
            if ready:
                try:
                    data = os.read(err, 65536)
                except OSError:  # EIO: the pty's other side is closed
                    data = b""
                if not data:
                    break
                chunks.append(data)
                text = b"".join(chunks).decode("utf-8", "replace")
                if not fired and when is not None and then is not None and when(text):
                    fired = True
                    then(proc)
            elif proc.poll() is not None and not terminal:
                break
        out = proc.stdout.read().decode("utf-8", "replace")
        status = proc.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if master is not None:
            os.close(master)
    return status, out, b"".join(chunks).decode("utf-8", "replace")


@pytest.fixture
def sim_pty():  # type: ignore[no-untyped-def]
    server = server_for_head(None)  # the default head: IDs 1..6, Protocol 2.0
    path = server.start()
    yield path
    server.stop()


@pytest.mark.slow
@pytest.mark.parametrize("terminal", [True, False])
def test_scan_shows_progress_on_a_terminal_only(sim_pty: str, terminal: bool) -> None:
    cmd = [*CLI, "scan", "--port", sim_pty, "--baud", "1000000", "--ids", "1-12", "--json"]
    status, out, err = run_with_stderr_on(cmd, terminal)
    assert status == 0, err
    assert sorted(s["id"] for s in json.loads(out)) == [1, 2, 3, 4, 5, 6]
    if terminal:
        assert "scan  1/24 IDs" in err and "24/24 IDs" in err and "left" in err, err
        assert "1000000 baud, protocol 2.0" in err and "protocol 1.0" in err  # both tried
    else:
        assert err == ""  # not a terminal: quiet


@pytest.mark.slow
def test_sigterm_during_a_scan_exits_130(sim_pty: str) -> None:
    # Protocol 1.0, ID by ID on a 2.0 bus: some 8 s of timeouts, stopped after the first.
    cmd = [*CLI, "scan", "--port", sim_pty, "--baud", "1000000", "--protocol", "1"]
    status, _out, err = run_with_stderr_on(
        cmd,
        True,
        when=lambda text: "/253 IDs" in text,
        then=lambda proc: proc.send_signal(signal.SIGTERM),
    )
    assert status == 130, err
    assert "interrupted" in err and "Traceback" not in err and "253/253" not in err


@pytest.mark.slow
@pytest.mark.parametrize("terminal", [True, False])
def test_mp4_render_shows_progress_on_a_terminal_only(tmp_path: Path, terminal: bool) -> None:
    t = np.arange(0.0, 1.0 + 1e-9, 0.04)  # 1 s: 26 video frames at 25 fps
    values = np.zeros((t.size, 4))
    values[:, 3] = 0.5 - 0.5 * np.cos(2 * np.pi * t)
    csv = tmp_path / "t.csv"
    Trajectory(t, values).to_csv(csv)
    out = tmp_path / "x.mp4"
    status, stdout, err = run_with_stderr_on(
        [*CLI, "render", "--trajectory", str(csv), "--out", str(out), "--width", "160",
         "--height", "120"],
        terminal,
        timeout=300.0,
    )  # fmt: skip
    assert status == 0, err
    assert out.is_file() and "26 frames" in stdout
    if terminal:
        assert "render  1/26 frames" in err and "26/26 frames" in err, err
    else:
        assert "frames" not in err
