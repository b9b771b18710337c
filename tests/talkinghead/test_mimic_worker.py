"""``mimic``'s face capture runs in a worker process (:mod:`capture.worker`): the servo loop
and the in-process simulator keep their timing, and the worker never outlives ``mimic``.

Real parts throughout: MediaPipe on a shared GRID clip, the in-process simulator on its pty,
dynamixel-sdk. What is checked:
- the servo process does no capture work: a mimic run costs it no more CPU than ``say``
  playing the same face's trajectory (``capture`` of the clip, offline) on the same head and
  simulator just before (``<= 1.3 x say's + 0.1 s``; CPU time, not wall time, so the
  machine's load barely moves it). With MediaPipe in the process (the code before the
  worker) it was 1.6 and 1.2 s against say's 0.9 and 0.6 s; with the worker 0.62 to 0.72 s
  against 0.62 to 0.80 s. Its GIL is then free for the reads and the simulator's replies;
- reads: the share of servo reads the mimic run loses (NaN positions) is within 20 points of
  the ``say`` run's. On this 2-core machine at load 6 to 10 (others' work) both lose reads
  to the load: ``say`` 0 to 16 %, mimic with the worker 2 to 19 % (mean 10 %), mimic before
  it 6 to 36 % (frame-to-goal p50 up to 184 ms, servo frames skipped). A bound on the share
  alone would test the machine's load, not the code;
- the worker: gone once the run is over (exit code 0), after SIGTERM of a ``talkinghead
  mimic`` process (exit 130), and after ``kill -9`` of it (PR_SET_PDEATHSIG);
- its errors: one that fails to start names why (a ``CaptureError``); one killed mid-run
  ends the run as an input failure with the head's ``on_exit`` carried out.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from capture import CaptureError, SpeakerNormalizer
from capture.faces import fit_speaker, measure_video
from capture.worker import FaceWorker
from talkinghead.stages.mimic import MimicOptions, mimic
from talkinghead.stages.say import SayOptions, say
from tests.harness.clips import CLIP, edited_clip
from tests.talkinghead.test_cli_sim import _killed_on_exit, _wait_for

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not CLIP.is_file(), reason="shared video samples not present"),
]
pytest.importorskip("mediapipe")

CLI = [sys.executable, "-m", "talkinghead"]
STARTED = "face capture runs in worker process "


@pytest.fixture(scope="module")
def calib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The clip's speaker calibration (capture's JSON), fitted on the whole clip."""
    path = tmp_path_factory.mktemp("mimic-worker") / "speaker.json"
    fit_speaker(measure_video(CLIP, smoothing=0.0)).save(path)
    return path


def _worker_runs(pid: int) -> bool:
    """Whether process ``pid`` is a running capture worker (a zombie has ended)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="utf-8")
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (FileNotFoundError, ProcessLookupError):
        return False
    state = stat.rsplit(")", 1)[1].split()[0]
    return state != "Z" and b"capture.worker" in cmdline


def _gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while _worker_runs(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def _cpu_s() -> float:
    """This process's CPU time so far (all its threads), seconds."""
    used = resource.getrusage(resource.RUSAGE_SELF)
    return used.ru_utime + used.ru_stime


def _nan_share(measured: np.ndarray) -> float:
    """The share of servo reads (frames x servos) that gave no position."""
    return float(np.isnan(measured).mean())


def test_the_servo_loop_loses_no_more_reads_than_without_capture_and_the_worker_ends(
    calib: Path, tmp_path: Path
) -> None:
    offline = tmp_path / "offline.csv"  # the face's trajectory, as capture measures it
    measure_video(CLIP, smoothing=0.0).normalized(SpeakerNormalizer.load(calib)).to_csv(offline)
    c0 = _cpu_s()
    control = say(SayOptions(trajectory=offline))
    c1 = _cpu_s()
    result = mimic(MimicOptions(video=CLIP, calibration=str(calib)))
    c2 = _cpu_s()
    assert control.error is None and control.recording is not None, control.error
    assert result.error is None and result.recording is not None, result.error
    assert result.report["input"]["frames"]["face"] >= 30  # the face was captured, and
    assert c2 - c1 <= 1.3 * (c1 - c0) + 0.1, (c2 - c1, c1 - c0)  # not in this process
    base = _nan_share(control.recording.array("measured"))
    nan = _nan_share(result.recording.array("measured"))
    assert result.report["frames"]["sent"] >= 100  # most of the clip's 3 s at 50 Hz were sent
    assert nan <= base + 0.20, (nan, base, result.report["faults"]["counts"])
    worker = result.report["input"]["worker"]
    assert worker["pid"] > 0 and worker["pid"] != os.getpid()
    assert worker["exitcode"] == 0  # it ended when asked
    assert not _worker_runs(worker["pid"])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_the_worker_dies_with_a_signalled_mimic(
    sig: signal.Signals, calib: Path, tmp_path: Path
) -> None:
    long = edited_clip(CLIP, tmp_path / "long.mp4", repeat=5)  # 15 s
    proc = subprocess.Popen(
        [*CLI, "-v", "mimic", str(long), "--calibration", str(calib),
         "--report", str(tmp_path / "r.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    with _killed_on_exit(proc):
        lines = _wait_for(proc, "following")
        pid = int(next(ln for ln in lines if STARTED in ln).split(STARTED)[1].split()[0])
        assert _worker_runs(pid)  # capturing, in a process of its own
        time.sleep(1.0)
        proc.send_signal(sig)
        proc.communicate(timeout=60)
    assert proc.returncode == (130 if sig == signal.SIGTERM else -signal.SIGKILL)
    assert _gone_within(pid, 10.0), f"worker {pid} outlived mimic ({sig.name})"


def test_a_worker_that_cannot_start_says_why() -> None:
    with pytest.raises(CaptureError, match="unknown landmark detector 'nope'"):
        FaceWorker(detector="nope")


def test_a_worker_killed_mid_run_ends_it_as_an_input_failure(
    calib: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    long = edited_clip(CLIP, tmp_path / "long.mp4", repeat=3)  # 9 s
    caplog.set_level("INFO", logger="capture.worker")
    killed: list[int] = []

    def kill_the_worker() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            found = [r.getMessage() for r in caplog.records if STARTED in r.getMessage()]
            if found:
                pid = int(found[0].split(STARTED)[1])
                time.sleep(2.0)  # following by now
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_the_worker, daemon=True)
    killer.start()
    result = mimic(MimicOptions(video=long, calibration=str(calib)))
    killer.join(timeout=10)
    assert killed, "the worker never started"
    assert isinstance(result.error, CaptureError), result.error
    assert f"worker process {killed[0]} died (exit code -9)" in str(result.error)
    rep = result.report
    assert rep["exit"] == {"ended": "input_failed", "action": "neutral"}  # the head is fine
    assert rep["torque"]["action"] == "neutral" and not rep["torque"]["unconfirmed"]
    assert rep["input"]["worker"] == {"pid": killed[0], "exitcode": -9}
    assert rep["frames"]["sent"] < 9 * 50 * 0.8  # it stopped early
