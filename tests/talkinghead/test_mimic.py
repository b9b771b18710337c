"""``talkinghead mimic``: the head follows a real face (a shared GRID clip standing in for a
camera) on the simulated head, in-process and over an external ``talkinghead sim --pty``,
through the real dynamixel-sdk and MediaPipe.

What is checked, each against something derived apart from mimic:
- the measured twin follows what was commanded (``r``, and ``r`` once the servos' lag is
  taken out), every goal inside its servo's range and rate limit;
- what was commanded is what ``capture`` measures offline on the same frames (same
  calibration, no smoothing);
- frames without a face: reported as a span, the head held, then eased to rest (no step over
  the smoothstep's steepest), and following again once the face is back;
- bad input (not a video, no face at all, no camera) is one line, exit 2, the bus untouched;
- Ctrl-C mid-run exits 130 with the head file's ``on_exit`` carried out (read back);
- a head with lids, eyes and brows on servos: they follow the face's blinks, gaze and brows.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capture import OUTPUTS
from capture.faces import fit_speaker, measure_video
from controller.config import load_head
from controller.dxl import DynamixelBus
from controller.follow import EASE_S, HOLD_S, RETURN_S
from sim import PtyServer
from synthesis.types import Trajectory
from talkinghead.cli import main
from talkinghead.stages.mimic import MimicOptions, MimicResult, mimic
from talkinghead.stages.simulator import server_for_head
from tests.harness.clips import CLIP, ClipCamera, blank_clip, clip_frames, edited_clip
from tests.harness.sim import MACHINE_MADE_FAULTS
from tests.talkinghead.test_bad_input import refused_untouched
from tests.talkinghead.test_cli_sim import _killed_on_exit, _wait_for

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not CLIP.is_file(), reason="shared video samples not present"),
]
pytest.importorskip("mediapipe")

CLI = [sys.executable, "-m", "talkinghead"]
ARTICULATION = ("lip_opening", "lip_protrusion", "upper_lip_raise", "jaw_rotation")


@pytest.fixture(scope="module")
def calib(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The clip's speaker calibration (capture's JSON), fitted on the whole clip."""
    path = tmp_path_factory.mktemp("mimic") / "speaker.json"
    fit_speaker(measure_video(CLIP, smoothing=0.0)).save(path)
    return path


def _run(video: Path, calibration: Path | None, **kw: Any) -> MimicResult:
    opts = MimicOptions(video=video, calibration=None if calibration is None else str(calibration),
                        **kw)  # fmt: skip
    return mimic(opts)


def _check_goals_are_safe(result: MimicResult, head_path: Path | None = None) -> None:
    """Every goal in its servo's [min, max], every step within velocity_limit x its time."""
    head = load_head(head_path)
    rec = result.recording
    assert rec is not None
    goals = rec.array("goals")
    times = np.asarray(rec.times)
    lo = np.array([s.min for s in head.servos])
    hi = np.array([s.max for s in head.servos])
    vmax = np.array([s.velocity_limit for s in head.servos])
    assert np.all(goals >= lo) and np.all(goals <= hi)
    dt = np.diff(times)[:, None]
    assert np.all(np.abs(np.diff(goals, axis=0)) <= vmax * dt + 1.0)


def test_the_twin_follows_a_real_face_in_process(calib: Path, tmp_path: Path) -> None:
    out = tmp_path / "live.csv"
    result = _run(CLIP, calib, out=out, report=tmp_path / "r.json")
    assert result.error is None, result.error
    rep = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert rep["exit"] == {"ended": "finished", "action": "neutral"}
    assert rep["input"]["kind"] == "video" and rep["input"]["fps"] == 25.0
    assert rep["input"]["frames"]["no_face"] == 0 and rep["input"]["frames"]["warmup"] == 0
    n_read = rep["input"]["read"]
    assert n_read + rep["input"]["dropped"] + rep["input"]["skipped"] == 75
    assert rep["normalization"]["source"] == f"calibration {calib}"
    assert 140 <= rep["frames"]["sent"] + rep["frames"]["skipped"] <= 152  # 3 s at 50 Hz
    # No fault injected: only what a loaded machine makes, never a servo's own error.
    assert set(rep["faults"]["counts"]) <= MACHINE_MADE_FAULTS, rep["faults"]["counts"]
    fid = rep["fidelity"]["parameters"]
    assert set(fid) == set(ARTICULATION)  # what the default head's servos determine
    for name in ARTICULATION:
        # A live head cannot lead: the twin trails by a frame (goal to read-back) plus the
        # servo's 20 ms position loop; with that lag taken out it follows the shape.
        assert fid[name]["r"] >= 0.6, (name, fid[name])
        assert fid[name]["r_at_lag"] >= 0.85, (name, fid[name])
        assert 0.0 <= fid[name]["lag_s"] <= 0.15, (name, fid[name])
    lat = rep["latency"]
    assert lat["goal_ms"] == pytest.approx(60.0)
    assert lat["followed"] >= n_read - 2 and lat["frame_to_goal_ms"]["n"] == lat["followed"]
    assert 0 < lat["capture_ms"]["p50"] <= lat["frame_to_goal_ms"]["p50"]
    _check_goals_are_safe(result)
    # What mimic commanded is what capture measures offline on the same frames.
    offline = tmp_path / "offline.csv"
    done = subprocess.run(
        [*CLI, "capture", str(CLIP), "--calibration", str(calib), "--smooth", "0",
         "--out", str(offline)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    live, ref = Trajectory.from_csv(out), Trajectory.from_csv(offline)
    frames = np.round(live.times * 25.0).astype(int)
    assert len(frames) == n_read and np.all(np.diff(frames) >= 1)
    exact = rep["input"]["dropped"] + rep["input"]["skipped"] == 0
    for name in OUTPUTS:
        diff = np.abs(live.column(name) - ref.column(name)[frames])
        # Equal but for the CSV's 5 digits; a dropped frame moves what MediaPipe's video-mode
        # tracking starts the next frame from (the run itself starts untracked: reset).
        assert np.median(diff) <= (1e-4 if exact else 0.03), (name, np.median(diff))
        assert diff.max() <= (1e-4 if exact else 0.6), (name, diff.max())


def _commanded(result: MimicResult) -> tuple[np.ndarray, np.ndarray]:
    rec = result.recording
    assert rec is not None
    return np.asarray(rec.times), rec.array("commanded")


def test_frames_without_a_face_hold_then_ease_to_rest_and_are_reported(
    calib: Path, tmp_path: Path
) -> None:
    clip = edited_clip(CLIP, tmp_path / "gap.mp4", blank=(25, 55))  # 1.0 .. 2.2 s: no face
    result = _run(clip, calib, report=tmp_path / "r.json")
    assert result.error is None, result.error
    rep = result.report
    spans = rep["input"]["no_face_spans"]
    assert len(spans) == 1 and rep["input"]["no_face_spans_total"] == 1
    start, end = spans[0]
    frame = 1 / 25
    assert start == pytest.approx(1.0, abs=2 * frame) and end == pytest.approx(2.2, abs=2 * frame)
    assert (
        rep["input"]["frames"]["no_face"] + rep["input"]["frames"]["face"] == rep["input"]["read"]
    )
    times, cmd = _commanded(result)
    lost = times[times >= start][0]  # the first servo frame that could know
    held = (times >= lost + 0.06) & (times <= start + HOLD_S)
    before = cmd[np.flatnonzero(times < start)[-1]]
    assert np.allclose(cmd[held], before)  # held where the face was
    easing = (times > start) & (times <= end)
    steps = np.abs(np.diff(cmd[easing], axis=0))
    peak = np.abs(before) * 1.5 * 0.02 / EASE_S  # the smoothstep's steepest frame-to-frame step
    assert np.all(steps <= peak + 1e-9)
    rested = (times >= start + HOLD_S + EASE_S + 0.02) & (times <= end)
    assert rested.any() and np.allclose(cmd[rested], 0.0)  # at rest
    # Following again once the face is back: each frame commands a sample's values as read.
    back = times >= end + RETURN_S + 0.1
    assert back.sum() >= 10
    log = result.samples
    assert log is not None
    read = np.asarray(log.values)[len(log) // 2 :]
    for row in cmd[back]:
        assert np.any(np.all(np.isclose(read, row), axis=1))
    _check_goals_are_safe(result)
    # At rest, the servos were sent to neutral (the map of all-zero parameters).
    rec = result.recording
    assert rec is not None
    head = load_head()
    neutral = np.array([s.neutral for s in head.servos])
    at_rest = np.flatnonzero(rested)[-1]
    assert np.abs(rec.array("goals")[at_rest] - neutral).max() <= 1


@pytest.fixture
def sim() -> Iterator[PtyServer]:
    server = server_for_head(None)
    server.start()
    yield server
    server.stop()


BAD: dict[str, tuple[Callable[[Path], list[str]], str]] = {
    "not a video": (lambda d: [str(_text(d / "fake.mp4"))], "cannot be opened"),
    "a directory": (lambda d: [str(d)], "is not a regular file"),
    "no face at all": (lambda d: [str(blank_clip(d / "blank.mp4"))], "no face in any frame"),
    "no camera": (lambda d: ["--camera", "7"], "camera 7 cannot be opened"),
    "video and camera": (lambda d: [str(CLIP), "--camera", "0"], "not both"),
    "not a calibration": (
        lambda d: [str(CLIP), "--calibration", str(_text(d / "c.json"))],
        "c.json",
    ),
    "report not json": (lambda d: [str(CLIP), "--report", str(d / "r.txt")], ".json"),
    "negative warm-up": (lambda d: [str(CLIP), "--warmup", "-1"], "--warmup"),
}


def _text(path: Path) -> Path:
    path.write_text("not a video\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_before_the_bus_is_touched(
    case: str, sim: PtyServer, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, named = BAD[case]
    argv = make(tmp_path)
    report = tmp_path / "r.json"
    if "--report" not in argv:
        argv += ["--report", str(report)]
    refused_untouched("mimic", argv, sim, capsys, named)
    assert not report.exists()


def _read_back(port: str) -> tuple[dict[str, bool], dict[str, float]]:
    head = load_head().with_bus(port=port, latency_timer_ms=8.0)
    bus = DynamixelBus.for_head(head, torque_off_on_close=False)
    try:
        return bus.read_torque(), {n: s.position for n, s in bus.read_states().items()}
    finally:
        bus.close()


def test_over_an_external_sim_pty_the_twin_follows(calib: Path, tmp_path: Path) -> None:
    simproc = subprocess.Popen([*CLI, "sim", "--pty"], stdout=subprocess.PIPE, text=True)
    try:
        assert simproc.stdout is not None
        port = simproc.stdout.readline().strip()
        assert port.startswith("/dev/")
        report = tmp_path / "r.json"
        done = subprocess.run(
            [*CLI, "mimic", str(CLIP), "--bus", port, "--calibration", str(calib),
             "--report", str(report)],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        line = json.loads(done.stdout.strip().splitlines()[-1])
        assert line["ended"] == "finished" and line["faces"]["face"] >= 60
        rep = json.loads(report.read_text(encoding="utf-8"))
        assert rep["bus"]["kind"] == "serial" and rep["bus"]["port"] == port
        for name in ARTICULATION:
            entry = rep["fidelity"]["parameters"][name]
            assert entry["r"] >= 0.6 and entry["r_at_lag"] >= 0.85, (name, entry)
        torque, positions = _read_back(port)
        head = load_head()
        assert all(torque.values())  # on_exit = "neutral": torque on, at neutral
        for s in head.servos:
            assert abs(positions[s.name] - s.neutral) <= 3, s.name
    finally:
        simproc.send_signal(signal.SIGINT)
        simproc.wait(timeout=30)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_mid_mimic_exits_130_with_on_exit_carried_out(
    sig: signal.Signals, calib: Path, tmp_path: Path
) -> None:
    long = edited_clip(CLIP, tmp_path / "long.mp4", repeat=5)  # 15 s
    server = server_for_head(None)
    port = server.start()
    try:
        report = tmp_path / "r.json"
        proc = subprocess.Popen(
            [*CLI, "-v", "mimic", str(long), "--bus", port, "--calibration", str(calib),
             "--report", str(report)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with _killed_on_exit(proc):
            _wait_for(proc, "following")
            time.sleep(1.5)  # the mouth is moving by now
            proc.send_signal(sig)
            _out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert "Traceback" not in err and "interrupted" in err
        rep = json.loads(report.read_text(encoding="utf-8"))
        assert rep["exit"] == {"ended": "interrupted", "action": "neutral"}
        assert rep["frames"]["sent"] >= 50  # it was following when stopped
        assert rep["torque"]["action"] == "neutral" and not rep["torque"]["unconfirmed"]
        torque, positions = _read_back(port)
        assert all(torque.values())
        for s in load_head().servos:
            assert abs(positions[s.name] - s.neutral) <= 3, s.name
    finally:
        server.stop()


def _servo(name: str, dxl_id: int, low: int, high: int, param: str) -> str:
    return (
        f'[[servos]]\nname = "{name}"\nid = {dxl_id}\nmodel = "XL330-M288-T"\nneutral = 2048\n'
        f"min = {low}\nmax = {high}\ndirection = 1\nvelocity_limit = 5000.0\n"
        f"acceleration_limit = 150000.0\nmap = {{ {param} = 1.0 }}\n"
    )


# Lids (closing toward max), eyes turning both ways, brows lifting: four more XL330s.
EYES = "\n".join(
    (
        _servo("lids", 7, 2048, 2400, "blink"),
        _servo("eyes_x", 8, 1848, 2248, "gaze_x"),
        _servo("eyes_y", 9, 1900, 2196, "gaze_y"),
        _servo("brows", 10, 2048, 2300, "brow_raise"),
    )
)


def test_lids_eyes_and_brows_on_servos_follow_the_face(
    calib: Path, head_file: Callable[..., Path], tmp_path: Path
) -> None:
    head_path = head_file(EYES)
    result = _run(CLIP, calib, head=head_path, out=tmp_path / "live.csv")
    assert result.error is None, result.error
    fid = result.report["fidelity"]["parameters"]
    assert {"blink", "gaze_x", "gaze_y", "brow_raise"} <= set(fid)
    assert "smile" not in fid  # no servo of this head determines it
    # The clip's speaker blinks (lids closed: blink 1): the lid servo closes with it.
    assert fid["blink"]["r_at_lag"] >= 0.85, fid["blink"]
    rec = result.recording
    assert rec is not None
    head = load_head(head_path)
    lids = head.names.index("lids")
    cmd = rec.array("commanded")[:, OUTPUTS.index("blink")]
    assert cmd.max() == pytest.approx(1.0)
    measured = rec.array("measured")[:, lids]
    # nanmax: with ten servos a frame's budget may defer a read (no reading that frame)
    assert np.nanmax(measured) >= head.servo("lids").max - 60  # it got (nearly) shut
    _check_goals_are_safe(result, head_path)


def test_video_shows_commanded_and_twin_with_the_clips_sound(calib: Path, tmp_path: Path) -> None:
    video = tmp_path / "m.mp4"
    done = subprocess.run(
        [*CLI, "mimic", str(CLIP), "--calibration", str(calib), "--video", str(video),
         "--report", str(tmp_path / "r.json")],
        capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYOPENGL_PLATFORM": "egl"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    from face.video import probe

    info = probe(video)
    assert info["frames"] == pytest.approx(75, abs=2)
    assert info["audio_s"] == pytest.approx(3.0, abs=0.1)  # the clip's sound track
    import cv2

    cap = cv2.VideoCapture(str(video))
    ok, frame = cap.read()
    cap.release()
    assert ok and frame.shape == (480, 1280, 3)  # two panels of 640x480
    rep = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))
    assert rep["outputs"]["video"] == str(video)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.fixture
def fake_camera(monkeypatch: pytest.MonkeyPatch) -> Callable[[int | None], None]:
    """Camera N of OpenCV replaced by the FAKE ClipCamera (no camera exists here): the shared
    clip at a camera's pace; a file path still opens the real way."""
    import cv2

    images = clip_frames()
    real = cv2.VideoCapture

    def install(stall_after: int | None = None) -> None:
        def opener(what: Any, *args: Any) -> Any:
            return ClipCamera(images, stall_after) if isinstance(what, int) else real(what, *args)

        monkeypatch.setattr(cv2, "VideoCapture", opener)

    return install


def test_a_camera_is_followed_from_a_live_start_until_the_duration(
    fake_camera: Callable[[int | None], None], tmp_path: Path
) -> None:
    fake_camera(None)
    result = mimic(MimicOptions(camera=0, duration=3.0, warmup=0.5))
    assert result.error is None, result.error
    rep = result.report
    assert rep["input"]["kind"] == "camera" and rep["input"]["name"] == "camera 0"
    assert rep["input"]["fps"] == 30.0  # the fake reports none, like many USB cameras
    assert rep["normalization"]["source"] == "adaptive"
    assert rep["normalization"]["warmup_frames"] == 15  # 0.5 s at the assumed 30 fps
    frames = rep["input"]["frames"]
    assert frames["warmup"] >= 14 and frames["face"] >= 30  # it delivers 25 a second
    assert rep["frames"]["sent"] + rep["frames"]["skipped"] == pytest.approx(150, abs=5)
    assert rep["exit"] == {"ended": "finished", "action": "neutral"}
    fid = rep["fidelity"]["parameters"]
    assert fid["jaw_rotation"]["r_at_lag"] >= 0.85, fid
    _check_goals_are_safe(result)


def test_a_camera_that_stops_ends_the_run_with_exit_1_and_on_exit(
    fake_camera: Callable[[int | None], None],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
) -> None:
    import capture.stream

    monkeypatch.setattr(capture.stream, "CAMERA_GIVES_UP_S", 0.5)
    fake_camera(40)
    report = tmp_path / "r.json"
    assert main(["mimic", "--camera", "0", "--report", str(report)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("talkinghead mimic: error: camera 0 stopped delivering frames")
    rep = json.loads(report.read_text(encoding="utf-8"))
    assert rep["exit"] == {"ended": "input_failed", "action": "neutral"}  # the head is fine
    assert "stopped delivering" in rep["error"]
    assert rep["torque"]["action"] == "neutral" and not rep["torque"]["unconfirmed"]


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="no Xvfb (make install adds it)")
def test_the_window_shows_the_twin_on_a_display(calib: Path, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    report = tmp_path / "r.json"
    done = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1024x768x24", *CLI, "mimic", str(CLIP),
         "--calibration", str(calib), "--window", "--report", str(report)],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rep = json.loads(report.read_text(encoding="utf-8"))
    assert rep["window"]["mode"] == "measured" and rep["window"]["draws"] > 0
