"""What the service plays, and how its frames reach ``WS /live``.

:class:`LiveTimeline` is a :class:`~synthesis.timeline.Timeline` on the service's columns
(the four articulatory parameters, then blink and gaze). Speech segments carry the
articulation; the expression columns a segment lacks come from the idle motion at the
service's own clock, so blinks and gaze run on through speech without a seam. An idle
episode is the same class over one rest segment with breathing laid on top.

:class:`LiveHub` hands frames from the motion thread to any number of WebSocket clients:
each has a bounded queue on the event loop, and a slow client loses its oldest frames
instead of growing the service's memory. :class:`FramePublisher` makes each servo frame
one ``frame`` message: the commanded parameters and the measured twin
(:func:`controller.mirror.twin`), the phone being said; for a client that asked
(``WS /live?arkit=1``) also the commanded face's 52 ARKit weights (:class:`ArkitFrames`).
As each word of an utterance starts being spoken it sends a ``word`` event (for subtitles).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.mapping import ServoMap
from controller.mirror import twin
from synthesis.idle import IDLE_EXPRESSIONS, IdleMotion
from synthesis.timeline import Segment, Timeline
from synthesis.types import PARAMETERS, Trajectory, Utterance, Word

NAMES: tuple[str, ...] = PARAMETERS + IDLE_EXPRESSIONS
"""The service's parameter columns: articulation, then the expressions idle motion drives."""

FRAME_QUEUE = 100
"""Frames a WebSocket client may fall behind by (2 s at 50 Hz) before old ones are dropped."""


def widen(trajectory: Trajectory, names: tuple[str, ...]) -> tuple[Trajectory, set[str]]:
    """``trajectory`` on the columns ``names`` (missing ones 0), and the names it lacked."""
    missing = {n for n in names if n not in trajectory.names}
    if not missing:
        return trajectory.select(names), set()
    cols = [
        trajectory.column(n) if n in trajectory.names else np.zeros(len(trajectory.times))
        for n in names
    ]
    return Trajectory(trajectory.times, np.stack(cols, axis=1), names), missing


class LiveTimeline(Timeline):
    """One episode's timeline; the idle motion fills the expression columns it lacks.

    ``origin`` is the service-clock time of this timeline's t = 0, set when playback is
    scheduled. With ``breathing`` the idle breathing is laid over the articulation too,
    faded in from ``since`` (service clock; default ``origin``): an idle episode.
    ``notify`` is called when a segment arrives or the timeline closes (it wakes the
    motion thread).
    """

    def __init__(
        self,
        idle: IdleMotion,
        *,
        notify: Callable[[], None] | None = None,
        breathing: bool = False,
        expressions: bool = True,
    ) -> None:
        super().__init__(names=idle.names)
        self.idle = idle
        self.origin = 0.0
        self.since: float | None = None
        self.breathing = breathing
        self.expressions = expressions
        self._notify = notify
        self._overlay: set[str] = set()
        self._overlay_idx: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self.on_close: Callable[[], None] | None = None

    def append(
        self,
        trajectory: Trajectory,
        utterance: Utterance | None = None,
        not_before: float = 0.0,
        ready: float | None = None,
    ) -> Segment:
        """Append a segment; columns it lacks are filled by the idle motion."""
        wide, missing = widen(trajectory, self.names)
        self._overlay |= missing
        self._overlay_idx = np.array(
            [i for i, n in enumerate(self.names) if n in self._overlay], dtype=np.int64
        )
        seg = super().append(wide, utterance, not_before, ready)
        if self._notify is not None:
            self._notify()
        return seg

    def close(self, error: BaseException | None = None) -> None:
        """No more segments; wakes the motion thread and calls ``on_close``."""
        super().close(error)
        if self._notify is not None:
            self._notify()
        if self.on_close is not None:
            self.on_close()

    def at(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """The timeline's values at ``t`` (k,) or (m, k), the idle motion laid over."""
        out = super().at(t)
        ts = self.origin + np.atleast_1d(np.asarray(t, dtype=np.float64))
        rows = np.atleast_2d(out)
        if self.expressions and self._overlay_idx.size:
            extra = self.idle.expressions(ts)
            rows[:, self._overlay_idx] = extra[:, self._overlay_idx]
        if self.breathing:
            since = self.origin if self.since is None else self.since
            rows += self.idle.breathing(ts, since=since)
        return rows[0] if np.ndim(t) == 0 else rows


def rest_timeline(
    idle: IdleMotion, duration: float, *, breathing: bool, expressions: bool = True
) -> LiveTimeline:
    """A closed timeline at the rest pose for ``duration`` s (with idle motion if asked)."""
    timeline = LiveTimeline(idle, breathing=breathing, expressions=expressions)
    rest = Trajectory(np.array([0.0, duration]), np.zeros((2, 4)))
    timeline.append(rest)
    timeline.close()
    return timeline


class LiveHub:
    """Fan-out of JSON frames from any thread to the WebSocket clients on one event loop."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._clients: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Queue[str], bool]] = {}
        self._next = 0
        self._arkit = 0

    @property
    def clients(self) -> int:
        """How many clients are connected."""
        with self._lock:
            return len(self._clients)

    @property
    def arkit_clients(self) -> int:
        """How many of them asked for the ARKit weights."""
        return self._arkit

    def subscribe(self, arkit: bool = False) -> tuple[int, asyncio.Queue[str]]:
        """A new client's id and queue (call from the event loop); ``arkit``: its frames
        carry the extra fields :meth:`publish` is given."""
        queue: asyncio.Queue[str] = asyncio.Queue(maxsize=FRAME_QUEUE)
        with self._lock:
            self._next += 1
            self._clients[self._next] = (asyncio.get_running_loop(), queue, arkit)
            self._arkit += arkit
            return self._next, queue

    def unsubscribe(self, client: int) -> None:
        """Forget a client."""
        with self._lock:
            gone = self._clients.pop(client, None)
            if gone is not None:
                self._arkit -= gone[2]

    def publish(self, message: dict[str, Any], arkit: dict[str, Any] | None = None) -> None:
        """Send ``message`` to every client, with the fields ``arkit`` to those that asked
        for them (thread safe; encoded at most twice; never blocks)."""
        with self._lock:
            targets = list(self._clients.values())
        if not targets:
            return
        texts: dict[bool, str] = {}
        for loop, queue, wants in targets:
            extra = wants and arkit is not None
            if extra not in texts:
                body = {**message, **arkit} if extra and arkit is not None else message
                texts[extra] = json.dumps(body, separators=(",", ":"), allow_nan=False)
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(_put_newest, queue, texts[extra])


def _put_newest(queue: asyncio.Queue[str], text: str) -> None:
    if queue.full():
        with contextlib.suppress(asyncio.QueueEmpty):
            queue.get_nowait()
    queue.put_nowait(text)


def rounded(values: np.ndarray) -> dict[str, float | None]:
    """Parameter values (len(NAMES),) by name for JSON (4 decimals; NaN as null)."""
    return {
        n: round(float(v), 4) if np.isfinite(v) else None
        for n, v in zip(NAMES, values, strict=True)
    }


class ArkitFrames:
    """The 52 ARKit weights of the service's parameter rows, by the map ``trajectory
    --arkit`` uses (:func:`face.arkit.default_arkit_map`, fitted once per process).

    The map's columns are picked once for :data:`NAMES` (a parameter the service does not
    drive stays at rest, as in ``trajectory --arkit``), so a frame is one small matrix
    product."""

    def __init__(self, names: tuple[str, ...] = NAMES) -> None:
        from face.arkit import ARKIT_NAMES, default_arkit_map

        self.map = default_arkit_map()
        self.arkit_names = ARKIT_NAMES
        shared = [n for n in self.map.parameters if n in names]
        self._src = np.array([names.index(n) for n in shared], dtype=np.int64)
        self._dst = np.array([self.map.parameters.index(n) for n in shared], dtype=np.int64)
        self._k = len(names)

    def weights(self, values: np.ndarray) -> NDArray[np.float64]:
        """ARKit weights (52,) in [0, 1] of parameter values (len(names),) (NaN at rest)."""
        if values.shape != (self._k,):
            raise ValueError(f"need {self._k} parameter values, got shape {values.shape}")
        vec = np.zeros(len(self.map.parameters))
        vec[self._dst] = values[self._src]
        return self.map.weights(vec)

    def rounded(self, values: np.ndarray) -> dict[str, float]:
        """The weights by ARKit name for JSON (4 decimals, like the parameters)."""
        w = self.weights(values)
        return {n: round(float(v), 4) for n, v in zip(self.arkit_names, w, strict=True)}


class FramePublisher:
    """Servo frames as ``WS /live`` ``frame`` messages on ``hub`` (none while no one listens).

    ``extras()`` gives the fields read from the rest of the service at each frame
    (``servos``, ``lost``, ``loop``). While a client that asked for them is connected, the
    frame also carries ``arkit``: the commanded face's ARKit weights (:class:`ArkitFrames`;
    the measured twin's are not sent: a client applies the map to ``measured`` itself)."""

    def __init__(
        self,
        hub: LiveHub,
        servo_map: ServoMap,
        clock: Callable[[], float],
        epoch: float,
        extras: Callable[[], dict[str, Any]],
    ) -> None:
        self.hub = hub
        self.servo_map = servo_map
        self.clock = clock
        self.epoch = epoch
        self.extras = extras
        self._arkit: ArkitFrames | None = None

    def frame(
        self,
        job_id: str | None,
        timeline: Timeline,
        t: float,
        commanded: np.ndarray,
        measured: np.ndarray,
    ) -> None:
        """One frame at ``t`` on ``timeline``: ``commanded`` (len(NAMES),) parameters and the
        ``measured`` (n_servos,) ticks they became; ``job_id`` None while idle."""
        if not self.hub.clients:
            return
        params = twin(self.servo_map, measured[None, :], commanded[None, :])[0]
        phone = None
        if job_id is not None:
            for p in timeline.phones():
                if p.start <= t < p.end:
                    phone = p.symbol
                    break
        arkit = None
        if self.hub.arkit_clients:
            # The map is fitted before such a client subscribes (app.py), so this is quick.
            if self._arkit is None:
                self._arkit = ArkitFrames()
            arkit = {"arkit": self._arkit.rounded(commanded)}
        self.hub.publish(
            {
                "type": "frame",
                "t": round(float(t), 4),
                "clock": round(self.clock() - self.epoch, 4),
                "state": "speaking" if job_id is not None else "idle",
                "id": job_id,
                "phone": phone,
                "commanded": rounded(commanded),
                "measured": rounded(params),
                **self.extras(),
            },
            arkit,
        )

    def word(self, job_id: str, word: Word, index: int, origin: float) -> None:
        """A ``word`` event: ``word`` (the ``index``-th of utterance ``job_id``, its times on
        the timeline) began; ``origin`` is the timeline's t = 0 on the service clock, so
        ``start`` and ``end`` are on the clock of the frames' ``clock``."""
        self.hub.publish(
            {
                "type": "word",
                "text": word.text,
                "start": round(origin + word.start, 4),
                "end": round(origin + word.end, 4),
                "t": round(word.start, 4),
                "index": index,
                "utterance": job_id,
            }
        )
