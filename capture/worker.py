"""Face capture in a worker process: frames in, parameters out, the caller's timing kept.

MediaPipe's Face Mesh holds the GIL for tens of milliseconds a frame. In the process that
also runs a servo loop (goals, reads with a per-frame budget) and an in-process simulator's
pty server, those threads miss their deadlines while it runs: reads time out and a bus that
is fine looks flaky to the fault policy. :class:`FaceWorker` runs the per-frame work of
:func:`capture.stream.read_face` (landmarks, head pose, the speaker's normalization) in a
process of its own, so only the wait for its answer is left in the caller.

The worker is ``python -m capture.worker`` started fresh (not ``multiprocessing``'s spawn,
which runs the caller's ``__main__`` again in the child, so a script without a main guard
would start its run twice, and starts a resource tracker process beside it), talking over
a socket pair wrapped as a :class:`multiprocessing.connection.Connection`.

Protocol: one request at a time (``(op, *args)`` in,
``("ok", value)`` or ``("error", kind, message)`` out). The caller sends a frame only once
the last one's answer is in, so nothing queues: the frames that arrive meanwhile replace each
other in :class:`capture.stream.NewestFrame`, and the newest one is sent next.

The worker dies with its parent: Linux kills it when the parent's thread that started it
dies (``PR_SET_PDEATHSIG``: a ``kill -9``, the OOM killer), a parent already gone by the
time it starts is checked for, and a closed pipe (the parent's end gone) ends its loop. It
ignores SIGINT (a Ctrl-C at the terminal reaches the whole process group): the parent stops
it as it shuts down. Its errors come back as :class:`~capture.templates.CaptureError` with
the worker's message (a model that will not load, a detector that failed); a worker that
died is one too, naming its exit code.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from capture.detector import make_detector
from capture.faces import FaceCapture
from capture.normalize import SpeakerNormalizer
from capture.stream import FaceRead, first_face, read_face
from capture.templates import CaptureError

log = logging.getLogger(__name__)

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
START_S = 120.0
"""The most a worker may take to start and load its models (a loaded machine: tens of s)."""
ANSWER_S = 0.5
"""How often a caller waiting for an answer checks that the worker still lives."""
STOP_S = 5.0
"""How long :meth:`FaceWorker.close` waits for the worker to end before killing it."""


def _die_with(parent: int) -> None:
    """The worker's start: death with the parent, and no KeyboardInterrupt of its own.

    Its priority stays the caller's. On this 2-core machine under others' load (6 to 10),
    a lower one (nice 10) and pinning the worker off one core were tried: the servo reads a
    run lost did not get measurably fewer (the load's share dominates), and at nice 10 the
    capture got 31 of 75 frames where it got 56 at the caller's priority.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def main(argv: list[str]) -> None:
    """``python -m capture.worker FD PARENT``: serve the connection on fd ``FD`` for the
    process ``PARENT``; its first message is ``(normalizer, detector)``."""
    fd, parent = int(argv[1]), int(argv[2])
    _die_with(parent)
    conn = Connection(fd)
    try:
        normalizer, detector = conn.recv()
    except (EOFError, OSError):
        return
    _serve(conn, normalizer, detector)


def _serve(conn: Connection, normalizer: SpeakerNormalizer | None, detector: str) -> None:
    """The worker's loop: requests from ``conn`` until ``close`` or the connection closes."""
    try:
        capture = FaceCapture(make_detector(detector), normalizer)
    except Exception as exc:
        conn.send(("error", type(exc).__name__, str(exc)))
        return
    ops: dict[str, Callable[..., Any]] = {
        "ready": lambda: None,
        "first_face": lambda path: first_face(path, capture.detector),
        "detect": lambda image: capture.detector.detect(image) is not None,
        "reset": capture.detector.reset,
        "read": lambda image, warmup: (*read_face(capture, image, warmup), capture.learned_frames),
    }
    try:  # the caller's first request (``ready``) is answered once the models are loaded
        while True:
            try:
                op, *args = conn.recv()
            except (EOFError, OSError):  # the parent's end is closed: it is gone
                return
            if op == "close":
                return
            try:
                answer: tuple[Any, ...] = ("ok", ops[op](*args))
            except Exception as exc:  # the caller raises it as the run's error
                answer = ("error", type(exc).__name__, str(exc))
            try:
                conn.send(answer)
            except OSError:
                return
    finally:
        capture.close()


class FaceWorker:
    """:class:`~capture.faces.FaceCapture` (``detector`` by name, ``normalizer`` or an
    adapting one) in a worker process; a :class:`capture.stream.FaceReader`.

    Construction starts the worker and waits until its models are loaded (a
    :class:`CaptureError` if they cannot be). Not thread safe: one caller at a time.
    Attributes: ``adapt`` (no calibration given), ``window`` (the adapting normalizer's),
    ``pid``, ``exitcode`` (once closed), ``learned_frames`` (as of the last frame read).
    """

    def __init__(
        self, normalizer: SpeakerNormalizer | None = None, detector: str = "mediapipe"
    ) -> None:
        self.adapt = normalizer is None
        self.window = (normalizer if normalizer is not None else SpeakerNormalizer()).window
        self.learned_frames = 0 if normalizer is None else int(getattr(normalizer, "n_frames_", 0))
        self.exitcode: int | None = None
        ours, theirs = socket.socketpair()
        root = str(Path(__file__).resolve().parents[1])  # where ``capture`` is imported from
        path = os.environ.get("PYTHONPATH")
        env = {**os.environ, "PYTHONPATH": root if not path else os.pathsep.join((root, path))}
        try:
            self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                [sys.executable, "-m", "capture.worker", str(theirs.fileno()), str(os.getpid())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,  # the caller's stdout is its own (mimic's JSON line)
                env=env,
            )
        finally:
            theirs.close()  # only the worker holds its end: its death closes ours
        self._conn = Connection(ours.detach())
        self.pid: int = self._proc.pid
        try:
            self._conn.send((normalizer, detector))
            self._call(START_S, "ready")
        except BaseException:
            self.close()
            raise
        log.info("face capture runs in worker process %d", self.pid)

    def _call(self, timeout: float | None, op: str, *args: Any) -> Any:
        """Send one request; its answer, or the worker's error raised here."""
        if self._proc is None:
            raise CaptureError("the face capture worker is closed; start another")
        try:
            self._conn.send((op, *args))
            waited = 0.0
            while not self._conn.poll(ANSWER_S):
                waited += ANSWER_S
                if self._proc.poll() is not None or (timeout is not None and waited >= timeout):
                    break
            else:
                answer = self._conn.recv()
                if answer[0] == "ok":
                    return answer[1]
                raise CaptureError(answer[2])
        except (EOFError, OSError):
            pass  # the pipe closed: the worker is gone, said below
        try:
            code: int | None = self._proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            code = None
        raise CaptureError(
            f"the face capture worker process {self.pid} "
            + ("did not answer" if code is None else f"died (exit code {code})")
            + "; run again, and check the machine's memory"
        )

    def first_face(self, path: str | Path) -> int | None:
        """:func:`capture.stream.first_face` of the video at ``path``, in the worker."""
        found: int | None = self._call(None, "first_face", str(path))
        return found

    def detect(self, image: NDArray[np.uint8]) -> bool:
        """Whether ``image`` shows a face (the models run once: loaded now, not later)."""
        return bool(self._call(None, "detect", image))

    def reset(self) -> None:
        """Forget the detector's tracking (a run starts untracked, as capture does)."""
        self._call(None, "reset")

    def read_face(self, image: NDArray[np.uint8], warmup_frames: int) -> FaceRead:
        """:func:`capture.stream.read_face` of ``image`` in the worker."""
        values, status, conf, learned = self._call(None, "read", image, warmup_frames)
        self.learned_frames = int(learned)
        return values, status, conf

    @property
    def alive(self) -> bool:
        """True while the worker process runs."""
        return self._proc is not None and self._proc.poll() is None

    def close(self) -> None:
        """Stop the worker (killed if it does not end within :data:`STOP_S`); idempotent."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        with contextlib.suppress(OSError):  # gone already
            self._conn.send(("close",))
        try:
            proc.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=STOP_S)
        self.exitcode = proc.returncode
        self._conn.close()

    def __enter__(self) -> FaceWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


if __name__ == "__main__":
    main(sys.argv)
