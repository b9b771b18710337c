"""Following live samples: a timeline whose values are the newest sample, eased where none is.

:class:`FollowTimeline` is what the :class:`~controller.player.Player` plays when the head
follows a live source (a face on a camera): samples are pushed from another thread as they
are measured, each at the timeline time its frame was delivered, and every servo frame
takes the newest one. Nothing is interpolated toward a future that is not known yet, so a
sample goes out with the first servo frame after it arrives.

- **Per frame, one sample.** The first query of a servo frame adopts the newest sample; the
  frame's other queries (the player asks once per servo, then for the commanded row) see the
  same one. :meth:`frame_sent`, called once the frame is out, closes the frame and says which
  sample went out with it for the first time (frame-to-goal latency).
- **No face**: a sample without values. The last face's values are held for ``hold_s`` (a
  detector missing a frame or two does not move the head), then eased to ``rest`` over
  ``ease_s`` (smoothstep: the velocity is continuous, its peak ``1.5 / ease_s`` of the
  distance a second). No sample at all for ``stall_s`` (a source that stalled) eases the
  same way.
- **A face again** after the values had left it: the output blends from where it was to the
  face over ``return_s`` (smoothstep), so the head never jumps back.

The ease is a function of the timeline time, so the player's per-servo lead times see it
ahead exactly (it is scheduled). Thread safe: one thread pushes, the player's queries.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.timeline import Timeline

Array = NDArray[np.float64]

HOLD_S = 0.3
"""The last face is held this long after a frame without one (a few frames at 25 fps)."""
EASE_S = 0.6
"""Then the values ease to rest over this long."""
RETURN_S = 0.2
"""A face that comes back is blended in over this long."""
STALL_S = 1.0
"""No sample at all for this long (the source stalled) eases to rest as well."""


def _smoothstep(x: Array) -> Array:
    s = np.clip(x, 0.0, 1.0)
    return np.asarray(s * s * (3.0 - 2.0 * s))


@dataclass(frozen=True)
class _Sample:
    t: float
    values: Array | None
    tag: int


class FollowTimeline(Timeline):
    """The newest live sample on the columns ``names``, eased to ``rest`` (k,) without one.

    Use :meth:`push` (any thread), :meth:`close` (the source ended at timeline time
    ``end``); the player reads :meth:`at`, ``closed`` and ``end``. Segments are not used:
    :meth:`append` refuses.
    """

    def __init__(
        self,
        names: Sequence[str],
        rest: ArrayLike | None = None,
        *,
        hold_s: float = HOLD_S,
        ease_s: float = EASE_S,
        return_s: float = RETURN_S,
        stall_s: float = STALL_S,
    ) -> None:
        super().__init__(names=tuple(names))
        k = len(self.names)
        self.rest: Array = np.zeros(k) if rest is None else np.asarray(rest, dtype=np.float64)
        if self.rest.shape != (k,) or not np.all(np.isfinite(self.rest)):
            raise ValueError(f"rest must be {k} finite values, got {rest!r}")
        for label, value in (
            ("hold_s", hold_s), ("ease_s", ease_s), ("return_s", return_s), ("stall_s", stall_s)
        ):  # fmt: skip
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{label} must be seconds >= 0, got {value!r}")
        self.hold_s, self.ease_s, self.return_s, self.stall_s = hold_s, ease_s, return_s, stall_s
        self._flock = threading.Lock()
        self._pending: _Sample | None = None
        self._current: _Sample | None = None  # the sample this frame uses
        self._adopted = False  # this frame has adopted its sample
        self._face: _Sample | None = None  # the last sample with values
        self._away: float | None = None  # when the face was lost (first sample without one)
        self._blend: tuple[float, Array] | None = None  # a face's return: (since, from values)
        self._last_sent: int | None = None  # tags grow with the samples' order
        self._end: float | None = None
        self.pushed = 0
        self.adopted = 0

    # --- the source's side ------------------------------------------------------------

    def push(self, t: float, values: ArrayLike | None, tag: int) -> None:
        """A sample at timeline time ``t``: the values (k,), or ``None`` (no face); ``tag``
        names it in :meth:`frame_sent` (tags grow: a source's frame index)."""
        v = None
        if values is not None:
            v = np.asarray(values, dtype=np.float64).copy()
            if v.shape != (len(self.names),):
                raise ValueError(f"values must have shape ({len(self.names)},), got {v.shape}")
            v = np.where(np.isfinite(v), v, self.rest)  # a broken measure is no measure
        with self._flock:
            self._pending = _Sample(float(t), v, int(tag))
            self.pushed += 1

    def close(self, error: BaseException | None = None, end: float | None = None) -> None:
        """No more samples; playing ends at timeline time ``end`` (default: the last one's)."""
        with self._flock:
            last = self._pending or self._current
            self._end = end if end is not None else (last.t if last is not None else 0.0)
        super().close(error)

    def append(self, *args: object, **kwargs: object) -> object:  # type: ignore[override]
        raise TypeError("a FollowTimeline takes samples (push), not segments")

    @property
    def end(self) -> float:
        """Where playing ends once closed (before that, the last sample's time)."""
        with self._flock:
            if self._end is not None:
                return self._end
            last = self._pending or self._current
            return last.t if last is not None else 0.0

    # --- the player's side ------------------------------------------------------------

    def at(self, t: float | ArrayLike) -> Array:
        """Values at timeline time(s) ``t``: (k,) for a scalar, (m, k) for (m,)."""
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        with self._flock:
            if not self._adopted:
                self._adopt(float(ts.min()))
            out = self._values(ts)
        return out[0] if np.ndim(t) == 0 else out

    def frame_sent(self) -> int | None:
        """The frame that used the adopted sample is out: the sample's tag the first time one
        goes out (``None`` otherwise: no new sample, or one without values)."""
        with self._flock:
            self._adopted = False
            cur = self._current
            if cur is None or cur.values is None:
                return None
            if self._last_sent is not None and cur.tag <= self._last_sent:
                return None
            self._last_sent = cur.tag
            return cur.tag

    def _adopt(self, now: float) -> None:
        self._adopted = True
        new, self._pending = self._pending, None
        if new is None:
            return
        self._current = new
        self.adopted += 1
        if new.values is None:
            if self._face is not None and self._away is None:
                self._away = new.t
            return
        if self._face is None or self._leaving(max(now, new.t)):
            # The values had left the face (or never met it): blend in from where they are.
            self._blend = (new.t, self._values(np.array([new.t]))[0])
        self._face, self._away = new, None

    def _leaving(self, t: float) -> bool:
        """Whether the output has started toward rest by ``t`` (the face lost long enough)."""
        face = self._face
        if face is None:
            return True
        if self._away is not None:
            return t > self._away + self.hold_s
        return t > face.t + self.stall_s

    def _values(self, ts: Array) -> Array:
        """The output (n, k) at times ``ts`` (n,) from the state (lock held)."""
        k = len(self.names)
        face = self._face
        if face is None or face.values is None:
            return np.tile(self.rest, (ts.size, 1))
        # The ease starts a hold after the face was lost, or a stall after the last sample.
        start = self._away + self.hold_s if self._away is not None else face.t + self.stall_s
        if self.ease_s > 0:
            e = _smoothstep((ts - start) / self.ease_s)
        else:
            e = (ts >= start).astype(np.float64)
        out = face.values[None, :] * (1.0 - e[:, None]) + self.rest[None, :] * e[:, None]
        if self._blend is not None:
            since, origin = self._blend
            r = _smoothstep((ts - since) / self.return_s) if self.return_s > 0 else np.ones(ts.size)
            out = origin[None, :] * (1.0 - r[:, None]) + out * r[:, None]
        return out.reshape(ts.size, k)
