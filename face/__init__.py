"""The virtual head: meshes, MPEG-4 feature points, spline-curve animation, rendering, video.

Public API (paper §3; see each module for details)::

    from face import load_default_face, load_face, save_face, Animator, Renderer
    head = load_default_face()              # MakeHuman hm08 (CC0), built once per process
    head = load_face("features.json", mesh="scan.ply", open_mouth=True)   # a user's head
    head = load_face("mediapipe", mesh="face.obj", open_mouth=True)       # MediaPipe topology
    anim = Animator(head)                   # precomputes zones, weights, the linear map
    anim.deform(params)                     # (4,) in PARAMETERS order -> {mesh: (n_i, 3)}
    anim.linear_map(), anim.rotations       # the map itself (for export as morph targets)
    anim.deform_feature_points({"8.2": (0, -0.005, 0)})   # the schema below the basis
    r = Renderer(head, width=640, height=480, view="front")  # or "three_quarter"
    r.render(params) -> (h, w, 3) uint8;  r.close()

    from face.video import write_video, write_wav, probe
    write_video(path, trajectories, audio_wav, fps=25, labels=None, width=640, height=480)
    from face.contact_sheet import contact_sheet
    contact_sheet(path, trajectory, phones)
    from face.window import LiveWindow, show_in_window   # needs a display
    with LiveWindow(head) as w: w.show(params)            # from any thread; newest wins

Modules: :mod:`face.model` (dataclasses; the parts in :mod:`face.model_types`),
:mod:`face.default_head` (with :mod:`face.hm08`, :mod:`face.makehuman`, :mod:`face.parts`),
:mod:`face.expressions`, :mod:`face.lips`, :mod:`face.mouth`, :mod:`face.loader` (with
:mod:`face.featurefile` and :mod:`face.mouth_prep`), :mod:`face.mediapipe`, :mod:`face.facefile`,
:mod:`face.splines`, :mod:`face.zones`, :mod:`face.weights`, :mod:`face.animator`,
:mod:`face.render`, :mod:`face.video`, :mod:`face.contact_sheet`, :mod:`face.window`.

``Renderer`` is imported lazily (it pulls in OpenGL); on a machine without a display set
``PYOPENGL_PLATFORM=egl`` (the render module does when no ``DISPLAY`` is set).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from face.animator import Animator
from face.default_head import load_default_face
from face.loader import load_face, save_face
from face.model import Curve, FaceModel, FeaturePoint, JawRotation, MeshPart, Rotation

if TYPE_CHECKING:
    from face.render import Renderer

__all__ = [
    "Animator",
    "Curve",
    "FaceModel",
    "FeaturePoint",
    "JawRotation",
    "MeshPart",
    "Renderer",
    "Rotation",
    "load_default_face",
    "load_face",
    "save_face",
]


def __getattr__(name: str) -> Any:
    if name == "Renderer":
        from face.render import Renderer

        return Renderer
    raise AttributeError(f"module 'face' has no attribute {name!r}")
