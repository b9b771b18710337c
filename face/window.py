"""The head live in a window, fed from any thread: the on-screen mirror of a physical head.

pyrender's viewer (pyglet, on a real display) draws in its own thread. :meth:`LiveWindow.show`
only stores the newest parameter vector; the viewer's own draw deforms the head and writes
the vertex buffers in place, in its GL context. So a caller such as the servo player pays
nothing per frame, and frames the window cannot keep up with are dropped (the newest wins),
never queued. Automatic blinks (on by default, seeded) are laid over whatever ``blink`` the
shown parameters hold, on the window's own clock; ``blink=False`` turns them off.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterable
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from face.animator import Animator
from face.model import FaceModel


def _check_display() -> None:
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise RuntimeError(
            "no display: a window needs DISPLAY set (render to PNG or MP4 without one)"
        )
    if os.environ.get("PYOPENGL_PLATFORM") == "egl":
        raise RuntimeError(
            "PYOPENGL_PLATFORM=egl selects offscreen rendering; unset it to open a window"
        )


class LiveWindow:
    """An interactive window showing ``head``; :meth:`show` may be called from any thread.

    ``view`` is a camera of :data:`face.render.VIEWS`; ``size`` the window's (width, height).
    :attr:`draws` counts the window's completed draws. ``blink`` adds automatic blinks
    (seeded by ``seed``) where the head has a ``blink`` parameter. Use as a context manager or
    call :meth:`close`; the window also closes when the user closes it (then :attr:`is_open`
    turns false and :meth:`show` is a no-op).
    """

    def __init__(
        self,
        head: FaceModel,
        view: str = "front",
        size: tuple[int, int] = (640, 480),
        title: str = "talkinghead",
        *,
        animator: Animator | None = None,
        blink: bool = True,
        seed: int = 0,
    ) -> None:
        _check_display()
        from face import render
        from face.expressions import BlinkClock

        self.head = head
        self.animator = animator if animator is not None else Animator(head)
        self._lock = threading.Lock()
        self._pending: NDArray[np.float64] | None = None
        self._shown: NDArray[np.float64] | None = None
        self._blink_index = (
            self.animator.parameters.index("blink")
            if blink and "blink" in self.animator.parameters
            else -1
        )
        self._blinks = BlinkClock(seed) if self._blink_index >= 0 else None
        self._last_lids = 0.0
        self._t0 = time.monotonic()
        self.draws = 0
        scene = render.pyrender.Scene(
            bg_color=(*render.BACKGROUND, 1.0), ambient_light=(0.2, 0.19, 0.19)
        )
        pose = render.camera_pose(head, view)
        scene.add(render.pyrender.PerspectiveCamera(yfov=render.YFOV), pose=pose)
        render.add_lights(scene, pose)
        self._incidence = {
            n: render.vertex_normals_operator(m.n_vertices, m.faces) for n, m in head.meshes.items()
        }
        self._meshes: dict[str, Any] = {}
        self._buffers: dict[str, NDArray[np.float32]] = {}
        for name, part in head.meshes.items():
            mesh = render.pyrender_mesh(part, part.vertices, self._incidence[name])
            scene.add(mesh, name=name)
            self._meshes[name] = mesh
            self._buffers[name] = render.interleaved_buffer(mesh)
        viewer_cls = _viewer_class(render.pyrender.Viewer)
        self._viewer = viewer_cls(
            scene,
            self,
            viewport_size=size,
            run_in_thread=True,
            window_title=title,
            use_raymond_lighting=False,
        )

    @property
    def is_open(self) -> bool:
        """True until the window is closed (by :meth:`close` or by the user)."""
        return bool(self._viewer.is_active)

    def show(self, params: ArrayLike) -> None:
        """Show the head at parameter vector ``params`` (k,) on the window's next draw."""
        p = self.animator.full_params(params)  # checks shape and values now, not in the viewer
        with self._lock:
            self._pending = p

    def _draw_pending(self) -> None:
        """Called by the viewer's draw, in its thread, with its GL context current."""
        from face import render

        with self._lock:
            params, self._pending = self._pending, None
        if params is not None:
            self._shown = params
        lids = self._lids(time.monotonic() - self._t0)
        if params is None and (self._shown is None or lids == self._last_lids):
            return
        self._last_lids = lids
        params = (
            self._shown.copy()
            if self._shown is not None
            else self.animator.full_params(np.zeros(len(self.animator.parameters)))
        )
        if self._blink_index >= 0:
            params[self._blink_index] = max(params[self._blink_index], lids)
        for name, v in self.animator.deform(params).items():
            part = self.head.meshes[name]
            normals = render.vertex_normals(v, part.faces, self._incidence[name])
            render.upload_vertices(self._meshes[name], self._buffers[name], v, normals)

    def _lids(self, t: float) -> float:
        """The automatic blink's lid closure at ``t`` seconds after the window opened."""
        return self._blinks.value(t) if self._blinks is not None else 0.0

    def close(self) -> None:
        """Close the window and stop its thread."""
        if self._viewer.is_active:
            self._viewer.close_external()

    def __enter__(self) -> LiveWindow:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _viewer_class(base: type) -> type:
    """pyrender's viewer with our buffer upload at the start of each draw."""

    class _LiveViewer(base):
        def __init__(self, scene: Any, live: LiveWindow, **kwargs: Any) -> None:
            self._live = live
            super().__init__(scene, **kwargs)

        def on_draw(self) -> None:
            if self._renderer is None:  # not set up yet: pyrender draws nothing either
                return
            with self.render_lock:
                self.switch_to()
                self._live._draw_pending()
            super().on_draw()
            self._live.draws += 1

    return _LiveViewer


def show_in_window(
    head: FaceModel,
    frames: Iterable[ArrayLike],
    fps: float = 25.0,
    view: str = "front",
    blink: bool = True,
) -> None:
    """Play parameter vectors ``frames`` in a window at ``fps``, on the wall clock."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    with LiveWindow(head, view, blink=blink) as window:
        t0 = time.monotonic()
        for k, params in enumerate(frames):
            if not window.is_open:
                break
            window.show(params)
            time.sleep(max(0.0, t0 + (k + 1) / fps - time.monotonic()))
