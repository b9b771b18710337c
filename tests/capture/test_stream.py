"""Live frames (capture.stream): a video file delivered at its own rate as a camera would, the
newest frame kept and older ones dropped (never queued), a camera (no camera exists here: a
clip played at a camera's pace stands in for ``cv2.VideoCapture``, named in the test), and
the reader thread's samples, which equal frame-by-frame capture of the same frames.

Timing is checked by invariants that hold at any machine speed: a frame is never delivered
before its time, every frame is delivered, skipped or dropped exactly once."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from capture import OUTPUTS, CaptureError, FaceCapture, frames
from capture.faces import fit_speaker, measure_video
from capture.stream import (
    CameraSource,
    FaceSample,
    Frame,
    LiveFaces,
    NewestFrame,
    VideoFileSource,
    first_face,
)

pytest.importorskip("cv2")
SAMPLES = Path(__file__).resolve().parents[2].parent / "shared" / "video-samples"
CLIP = SAMPLES / "bbaf2n.mpg"
pytestmark = pytest.mark.skipif(not CLIP.is_file(), reason="shared video samples not present")


def _frame(i: int) -> Frame:
    return Frame(i, float(i), np.zeros((40, 40, 3), np.uint8))


def test_the_newest_frame_replaces_an_untaken_one_and_close_wakes_the_reader() -> None:
    slot = NewestFrame()
    slot.put(_frame(0))
    slot.put(_frame(1))
    taken = slot.take()
    assert taken is not None and taken.index == 1 and slot.dropped == 1
    got: list[Frame | None] = []
    reader = threading.Thread(target=lambda: got.append(slot.take()))
    reader.start()
    time.sleep(0.05)
    slot.close(RuntimeError("gone"))
    reader.join(timeout=5)
    assert got == [None] and slot.closed and str(slot.error) == "gone"
    slot.put(_frame(2))  # after close: ignored
    assert slot.take(timeout=0) is None


def _drain(source: VideoFileSource, per_frame_s: float) -> tuple[list[Frame], NewestFrame]:
    slot = NewestFrame()
    source.start(slot, time.monotonic() + 0.05)
    taken = []
    while (frame := slot.take()) is not None:
        taken.append(frame)
        time.sleep(per_frame_s)
    source.stop()
    return taken, slot


def test_a_file_is_delivered_at_its_own_rate_every_frame_once() -> None:
    source = VideoFileSource(CLIP)
    assert source.fps == 25.0 and source.size == (360, 288)
    taken, slot = _drain(source, 0.0)
    n = 75
    assert source.delivered + source.skipped == n
    assert len(taken) + slot.dropped == source.delivered
    for f in taken:  # never before its time on the video's clock
        assert f.delivered >= source.t0 + f.index / source.fps - 1e-9
    assert [f.index for f in taken] == sorted({f.index for f in taken})


def test_a_slow_reader_gets_the_newest_frames_and_the_rest_are_dropped() -> None:
    source = VideoFileSource(CLIP)
    taken, slot = _drain(source, 0.1)  # 2.5 frames' time per frame read
    assert source.delivered + source.skipped == 75
    assert len(taken) + slot.dropped == source.delivered
    assert len(taken) <= 75 * 0.04 / 0.1 + 2  # it could read at most one frame per 0.1 s
    assert slot.dropped > 0
    gaps = np.diff([f.index for f in taken])
    assert gaps.max() >= 2  # it jumped ahead to the newest, not the next queued


@pytest.mark.parametrize(
    ("make", "named"),
    [
        (lambda d: d / "nothing.mp4", "does not exist"),
        (lambda d: d, "is not a regular file"),
        (lambda d: _text(d / "fake.mp4"), "cannot be opened"),
    ],
)
def test_a_file_that_is_not_a_video_is_one_error(make, named: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(CaptureError, match=named):
        VideoFileSource(make(tmp_path))


def _text(path: Path) -> Path:
    path.write_text("not a video\n", encoding="utf-8")
    return path


def test_no_camera_is_one_error_naming_it() -> None:
    with pytest.raises(CaptureError, match=r"camera 9 cannot be opened \(no /dev/video9"):
        CameraSource(9)
    with pytest.raises(CaptureError, match="camera number"):
        CameraSource(-1)


def clip_frames() -> list[np.ndarray]:
    """The shared clip's frames (BGR)."""
    _fps, stream = frames(CLIP)
    return list(stream)


class ClipCamera:
    """FAKE of ``cv2.VideoCapture(N)`` (no camera here): ``images`` (the shared clip's frames,
    over and over), each ``read`` blocking until the next frame's time at 25 fps, as a
    camera's does; ``stall_after`` frames in, it stops delivering (an unplugged camera)."""

    def __init__(self, images: list[np.ndarray], stall_after: int | None = None) -> None:
        self.frames = images
        self.i = 0
        self.t0: float | None = None
        self.stall_after = stall_after
        self.released = False

    def isOpened(self) -> bool:  # OpenCV's name
        return True

    def set(self, prop: int, value: float) -> bool:
        return True

    def get(self, prop: int) -> float:
        return 0.0  # like many USB cameras: no rate reported

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.stall_after is not None and self.i >= self.stall_after:
            time.sleep(0.01)
            return False, None
        if self.t0 is None:
            self.t0 = time.monotonic()
        wait = self.t0 + self.i / 25.0 - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        frame = self.frames[self.i % len(self.frames)]
        self.i += 1
        return True, frame

    def release(self) -> None:
        self.released = True


def test_a_camera_is_read_as_fast_as_it_delivers_newest_first() -> None:
    cams: list[ClipCamera] = []

    images = clip_frames()

    def opener(i: int) -> ClipCamera:
        cams.append(ClipCamera(images))
        return cams[-1]

    source = CameraSource(0, opener=opener)
    assert source.fps == 30.0  # none reported: the default
    slot = NewestFrame()
    source.start(slot, time.monotonic(), until=time.monotonic() + 1.0)
    taken = []
    while (frame := slot.take()) is not None:
        taken.append(frame)
        time.sleep(0.09)  # a reader slower than the camera
    source.stop()
    assert cams[0].released
    assert len(taken) + slot.dropped == source.delivered >= 10
    assert slot.dropped > 0 and np.diff([f.index for f in taken]).max() >= 2


def test_a_camera_that_stops_delivering_ends_with_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import capture.stream as stream

    monkeypatch.setattr(stream, "CAMERA_GIVES_UP_S", 0.3)
    images = clip_frames()
    source = CameraSource(0, opener=lambda i: ClipCamera(images, stall_after=5))
    slot = NewestFrame()
    source.start(slot, time.monotonic())
    while slot.take(timeout=5) is not None:
        pass
    source.stop()
    assert isinstance(slot.error, CaptureError) and "stopped delivering" in str(slot.error)


def test_first_face_finds_the_first_frame_with_one(tmp_path: Path) -> None:
    from capture import make_detector

    with make_detector() as det:
        assert first_face(CLIP, det) == 0
    blank = tmp_path / "blank.mp4"
    import cv2

    writer = cv2.VideoWriter(str(blank), cv2.VideoWriter.fourcc(*"mp4v"), 25.0, (160, 120))
    for _ in range(10):
        writer.write(np.full((120, 160, 3), 90, np.uint8))
    writer.release()
    with make_detector() as det:
        assert first_face(blank, det) is None


def _read_clip(
    capture: FaceCapture, warmup_frames: int = 0
) -> tuple[LiveFaces, list[FaceSample], list[BaseException | None]]:
    """The shared clip read live to its end: the reader, its samples, how it ended."""
    samples: list[FaceSample] = []
    ended: list[BaseException | None] = []
    faces = LiveFaces(VideoFileSource(CLIP), capture, samples.append, ended.append,
                      warmup_frames=warmup_frames)  # fmt: skip
    faces.start(time.monotonic() + 0.05)
    deadline = time.monotonic() + 60
    while not ended and time.monotonic() < deadline:
        time.sleep(0.05)
    faces.stop()
    capture.close()
    return faces, samples, ended


def test_live_samples_equal_frame_by_frame_capture_of_the_same_frames() -> None:
    track = measure_video(CLIP, smoothing=0.0)
    norm = fit_speaker(track)
    offline = track.normalized(norm).params  # (75, len(OUTPUTS))
    assert offline is not None
    faces, samples, ended = _read_clip(FaceCapture(normalizer=norm))
    assert ended == [None] and faces.processed == len(samples) > 0
    assert faces.processed + faces.dropped + faces.source.skipped == 75
    assert all(s.status == "face" and s.ready >= s.delivered for s in samples)
    got = np.array([s.values for s in samples])
    want = offline[[s.index for s in samples]]
    # The same detector on the same frames; a dropped frame changes what its video-mode
    # tracking starts the next one from, by a fraction of a millimetre.
    diff = np.abs(got - want)
    if faces.dropped == 0 and faces.source.skipped == 0:
        assert diff.max() <= 1e-9
    else:
        assert diff[:, OUTPUTS.index("lip_opening")].max() <= 0.06
        assert np.median(diff) <= 0.03


def test_without_calibration_the_first_frames_are_warm_up() -> None:
    faces, samples, _ended = _read_clip(FaceCapture(normalizer=None), warmup_frames=10)
    assert faces.capture.adapt
    status = [s.status for s in samples]
    # confident frames teach the normalizer; the first 9 it has learned from are warm-up
    assert status[:9] == ["warmup"] * 9 and "face" in status
    first = status.index("face")
    assert first == 9 or faces.dropped + faces.source.skipped > 0
    assert all(s == "face" for s in status[first:])
    assert all(s.values is not None for s in samples)  # measured, only not followed yet
    assert all(s.followed is None for s in samples[:first])
