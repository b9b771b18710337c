"""``WS /control``: a client's parameter frames, checked, and the timeline the head plays them on.

A client sends JSON text messages, each one frame::

    {"t": 12.34, "params": {"lip_opening": 0.4, "gaze_x": -0.2}}

``params`` is any non-empty subset of the service's columns (:data:`CONTROL_RANGES`: the
four articulatory parameters, blink and gaze, the names ``/live`` uses), each a finite
number within the column's range (units in :mod:`synthesis.types`). ``t`` (optional) is
the client's own time in seconds; it must not go backwards on one connection. A column
once set keeps its value until the control is handed back; the columns never set follow
the idle motion. ``{"release": true}`` hands back at once. :func:`parse_frame` checks a
message; each refusal is a :class:`ControlError` naming the field, and the socket stays open.

:class:`ControlSource` is the service's one control state, fed from the event loop: the
merged values of every client (the newest frame wins, column by column) pushed into a
:class:`controller.follow.FollowTimeline` at the service-clock time they arrived. With no
frame for :data:`TIMEOUT_S`, or after a release or the last client's disconnect, the
values ease back to the idle motion (smoothstep over :data:`EASE_S`).

:class:`ControlTimeline` is what the motion thread plays while control is on: per column
``base + r * (a - w * base)``, where ``a`` and ``w`` are the follow's premultiplied value
and weight (``w`` 1 for a set column, easing to 0 at hand-back), ``base`` the idle motion
(breathing, blinks, gaze; the rest pose with idle off) and ``r`` a smoothstep over
:data:`RETURN_S` from the episode's start. So take-over starts exactly where idle was,
hand-back ends exactly where idle goes on, and every goal still passes the limiter.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.follow import EASE_S, RETURN_S, FollowTimeline
from synthesis.idle import IdleMotion
from synthesis.timeline import Timeline
from synthesis.types import PARAMETER_RANGES
from talkinghead.serve.live import NAMES

if TYPE_CHECKING:  # the facade (service.py) speaks no HTTP: Starlette only in the route
    from starlette.websockets import WebSocket

Array = NDArray[np.float64]

CONTROL_RANGES: dict[str, tuple[float, float]] = {
    **PARAMETER_RANGES,
    # The expressions' units (synthesis.types' docstring): blink 0 open ... 1 closed,
    # gaze -1 ... 1 (about ±15 degrees across, ±10 up and down).
    "blink": (0.0, 1.0),
    "gaze_x": (-1.0, 1.0),
    "gaze_y": (-1.0, 1.0),
}
"""The columns a client may set and each one's range, in :data:`NAMES` order."""

assert tuple(CONTROL_RANGES) == NAMES, "one range per service column"

TIMEOUT_S = 0.5
"""No frame for this long: the control hands back to idle."""

MAX_MESSAGE_BYTES = 4096
"""A message larger than this is refused (a frame of every column is ~200 bytes)."""

PRIORITY = "speech"
"""Speech has priority: an utterance plays over control, which resumes after it."""


class ControlError(ValueError):
    """A refused message: ``message`` names the problem, ``field`` the key (if one)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field

    def as_json(self) -> dict[str, Any]:
        """The error reply sent on the socket."""
        return {"type": "error", "error": self.message, "field": self.field}


@dataclass(frozen=True)
class ControlFrame:
    """One checked message: ``params`` by name (or ``release``), the client's ``t``."""

    params: dict[str, float]
    t: float | None = None
    release: bool = False


def _number(value: object, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ControlError(f"{field} must be a number, got {value!r}", field)
    if not math.isfinite(value):
        raise ControlError(f"{field} must be finite, got {value!r}", field)
    return float(value)


def parse_frame(message: str | bytes) -> ControlFrame:
    """Check one ``WS /control`` message (see the module docstring); raises ControlError."""
    size = len(message.encode() if isinstance(message, str) else message)
    if size > MAX_MESSAGE_BYTES:
        raise ControlError(f"message is {size} bytes; a frame takes at most {MAX_MESSAGE_BYTES}")
    try:
        # NaN and Infinity are not JSON: refuse them as such, not as numbers.
        data = json.loads(message, parse_constant=_no_constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ControlError(f'message is not JSON ({exc}); send {{"params": {{...}}}}') from exc
    except ValueError as exc:
        raise ControlError(str(exc)) from exc
    if not isinstance(data, dict):
        raise ControlError(f"message must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - {"t", "params", "release"})
    if unknown:
        raise ControlError(f"unknown field '{unknown[0]}'; a frame has t, params or release",
                           unknown[0])  # fmt: skip
    t = None if data.get("t") is None else _number(data["t"], "t")
    if data.get("release") is not None:
        if data["release"] is not True or "params" in data:
            raise ControlError("release must be true, and alone with t", "release")
        return ControlFrame({}, t, release=True)
    params = data.get("params")
    if not isinstance(params, dict) or not params:
        raise ControlError(f"params must be a non-empty object of name: value, got {params!r}",
                           "params")  # fmt: skip
    out: dict[str, float] = {}
    for name, value in params.items():
        if name not in CONTROL_RANGES:
            raise ControlError(
                f"unknown parameter '{name}'; control takes {', '.join(CONTROL_RANGES)}",
                f"params.{name}",
            )
        v = _number(value, f"params.{name}")
        lo, hi = CONTROL_RANGES[name]
        if not lo <= v <= hi:
            raise ControlError(f"params.{name} = {v!r} is outside [{lo:g}, {hi:g}]",
                               f"params.{name}")  # fmt: skip
        out[name] = v
    return ControlFrame(out, t)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number; send finite numbers")


class ControlSource:
    """The service's control state: clients, the merged values and the follow timeline.

    ``clock`` and ``epoch`` are the service's: samples are pushed at ``clock() - epoch``.
    Thread safe (the event loop feeds it, the motion thread reads it).
    """

    def __init__(
        self,
        clock: Callable[[], float],
        epoch: float,
        timeout_s: float = TIMEOUT_S,
        on_take_over: Callable[[], None] | None = None,
    ) -> None:
        """``on_take_over`` is called when a frame arrives while none was streaming (it
        wakes the motion thread out of idle)."""
        self.clock = clock
        self.epoch = epoch
        self.timeout_s = timeout_s
        self.on_take_over = on_take_over
        k = len(NAMES)
        # Values and weights as one sample (2k,): they hold and ease on one schedule. A
        # release is deliberate: it eases at once (no hold, unlike a face lost for a frame).
        self.follow = FollowTimeline(
            NAMES + tuple(f"{n}:weight" for n in NAMES),
            hold_s=0.0, ease_s=EASE_S, return_s=RETURN_S, stall_s=timeout_s,
        )  # fmt: skip
        self._lock = threading.Lock()
        self._values = np.zeros(k)
        self._mask = np.zeros(k)
        self._clients: dict[int, float | None] = {}  # id -> its last t
        self._next = 0
        self._last: float | None = None  # service clock of the last frame
        self._released = True
        self.frames = 0
        self.refused = 0
        self.playing = False  # set by the motion thread while a control episode plays

    def connect(self) -> int:
        """A new client's id."""
        with self._lock:
            self._next += 1
            self._clients[self._next] = None
            return self._next

    def disconnect(self, client: int) -> None:
        """A client left; the last one leaving hands back."""
        with self._lock:
            self._clients.pop(client, None)
            last = not self._clients
        if last:
            self.release()

    def receive(self, client: int, frame: ControlFrame) -> None:
        """One checked frame from ``client`` (raises ControlError if its ``t`` went back)."""
        was = self.streaming()
        now = self.clock() - self.epoch
        with self._lock:
            before = self._clients.get(client)
            if frame.t is not None:
                if before is not None and frame.t < before:
                    raise ControlError(f"t went backwards, from {before!r} to {frame.t!r}", "t")
                self._clients[client] = frame.t
            if frame.release:
                self.frames += 1
                push = False
            else:
                for name, v in frame.params.items():
                    i = NAMES.index(name)
                    self._values[i], self._mask[i] = v, 1.0
                self.frames += 1
                self._last, self._released = now, False
                sample = np.concatenate([self._values * self._mask, self._mask])
                tag = self.frames
                push = True
        if frame.release:
            self.release()
        elif push:
            self.follow.push(now, sample, tag)
            if not was and self.on_take_over is not None:
                self.on_take_over()

    def refuse(self) -> None:
        """Count a refused message."""
        with self._lock:
            self.refused += 1

    def release(self) -> None:
        """Hand back now (the values ease to the idle motion)."""
        with self._lock:
            if self._released:
                return
            self._released = True
            tag = self.frames
        self.follow.push(self.clock() - self.epoch, None, tag)

    def streaming(self) -> bool:
        """Whether a client is driving the head: a frame within the timeout, no release."""
        with self._lock:
            if self._released or self._last is None:
                return False
            return self.clock() - self.epoch - self._last < self.timeout_s

    def handed_back(self) -> None:
        """The head is back on idle: the next take-over starts with no column set."""
        with self._lock:
            if (
                self._released
                or self._last is None
                or (self.clock() - self.epoch - self._last >= self.timeout_s)
            ):
                self._mask[:] = 0.0

    def status(self) -> dict[str, Any]:
        """``/status``'s ``control``."""
        with self._lock:
            age = None if self._last is None else self.clock() - self.epoch - self._last
            controlled = [n for n, m in zip(NAMES, self._mask, strict=True) if m]
            clients = len(self._clients)
        return {
            "active": self.playing,
            "streaming": self.streaming(),
            "clients": clients,
            "frames": self.frames,
            "refused": self.refused,
            "last_frame_age_s": age,
            "controlled": controlled,
            "timeout_s": self.timeout_s,
            "priority": PRIORITY,
        }

    def hello(self) -> dict[str, Any]:
        """The first message a ``/control`` client gets: what it may send."""
        return {
            "type": "hello",
            "names": list(NAMES),
            "ranges": {n: list(r) for n, r in CONTROL_RANGES.items()},
            "timeout_s": self.timeout_s,
            "ease_s": EASE_S,
            "max_message_bytes": MAX_MESSAGE_BYTES,
            "priority": PRIORITY,
        }


class ControlTimeline(Timeline):
    """A control episode's timeline: the follow's values over the idle motion.

    ``origin`` is the service-clock time of t = 0 (set when the episode is scheduled),
    ``since`` the service-clock time the control took over (the take-over blend starts
    there; an episode resumed after a wake-up keeps it) and ``breathing_since`` when the
    idle breathing faded in. With ``idle`` off the base is the rest pose.
    """

    def __init__(
        self,
        follow: FollowTimeline,
        idle: IdleMotion,
        *,
        idle_on: bool,
        since: float,
        breathing_since: float,
        return_s: float = RETURN_S,
    ) -> None:
        super().__init__(names=NAMES)
        self.follow = follow
        self.idle = idle
        self.idle_on = idle_on
        self.since = since
        self.breathing_since = breathing_since
        self.return_s = return_s
        self.origin = 0.0
        self.weight = 0.0  # the largest column weight at the last scalar query

    def base(self, ts: Array) -> Array:
        """What idle would play at service-clock times ``ts`` (n,): (n, len(NAMES))."""
        if not self.idle_on:
            return np.zeros((ts.size, len(NAMES)))
        return self.idle.expressions(ts) + self.idle.breathing(ts, since=self.breathing_since)

    def at(self, t: float | ArrayLike) -> Array:
        """Values (k,) at ``t`` or (m, k) at (m,), timeline time."""
        ts = self.origin + np.atleast_1d(np.asarray(t, dtype=np.float64))
        k = len(NAMES)
        follow = np.atleast_2d(self.follow.at(ts))
        a, w = follow[:, :k], follow[:, k:]
        base = self.base(ts)
        x = np.clip((ts - self.since) / self.return_s, 0.0, 1.0) if self.return_s > 0 else 1.0
        r = np.asarray(x * x * (3.0 - 2.0 * x)).reshape(-1, 1)
        out = base + r * (a - w * base)
        if np.ndim(t) == 0:
            self.weight = float(np.max(w[0] * r[0]))
            return out[0]
        return out


async def control_socket(websocket: WebSocket, source: ControlSource) -> None:
    """``WS /control``: hello, then one frame per message; a bad one gets an ``error``
    reply and the connection stays open. Leaving hands back (the last client's)."""
    from starlette.websockets import WebSocketDisconnect

    await websocket.accept()
    client = source.connect()
    try:
        await websocket.send_json(source.hello())
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            try:
                text = message.get("text")
                if text is None:
                    raise ControlError("binary message; send each frame as a JSON text message")
                source.receive(client, parse_frame(text))
            except ControlError as exc:
                source.refuse()
                await websocket.send_json(exc.as_json())
    except (WebSocketDisconnect, RuntimeError, OSError):
        pass
    finally:
        source.disconnect(client)
