"""Rendering the head with pyrender: offscreen (EGL, also on Mesa's llvmpipe) or in a window.

Each frame the deformed vertices and their normals are written into the meshes' existing
vertex buffers (``glBufferSubData``); pyrender itself would not notice new positions (see
NOTES.md). ``in_place=False`` rebuilds the mesh nodes every frame instead, the slow path the
benchmark compares against.

Set ``PYOPENGL_PLATFORM=egl`` before anything imports OpenGL on a machine without a display;
this module sets it when the variable is unset and no display is present.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from types import TracebackType

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix

if "PYOPENGL_PLATFORM" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["PYOPENGL_PLATFORM"] = "egl"

import pyrender
import pyrender.renderer as pyrender_renderer
from OpenGL import GL

from face.animator import Animator
from face.model import Framing, Head, MeshPart

FloatArray = NDArray[np.float64]

VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 4.0),
    "three_quarter": (38.0, 6.0),
    "profile": (90.0, 3.0),
}
"""Camera azimuth and elevation in degrees by view name (azimuth toward the subject's left)."""

BACKGROUND = (0.36, 0.40, 0.46)
YFOV = math.radians(20.0)


def vertex_normals_operator(n_vertices: int, faces: NDArray[np.int64]) -> csr_matrix:
    """Sparse (n, m) float32 incidence matrix: summing face normals onto their vertices."""
    m = len(faces)
    rows = faces.ravel()
    cols = np.repeat(np.arange(m), 3)
    return csr_matrix((np.ones(3 * m, dtype=np.float32), (rows, cols)), shape=(n_vertices, m))


def vertex_normals(
    vertices: FloatArray, faces: NDArray[np.int64], incidence: csr_matrix
) -> NDArray[np.float32]:
    """Area-weighted unit vertex normals (n, 3), in float32 as the GPU takes them."""
    v = vertices.astype(np.float32)
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    e1, e2 = b - a, c - a
    fn = np.empty_like(e1)
    # The cross product written out: np.cross is several times slower on (m, 3) arrays.
    fn[:, 0] = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    fn[:, 1] = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    fn[:, 2] = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    vn = np.asarray(incidence @ fn)
    norm = np.sqrt(np.einsum("ij,ij->i", vn, vn))[:, None]
    return np.asarray(vn / np.where(norm > 0, norm, 1.0), dtype=np.float32)


def _look_at(eye: FloatArray, target: FloatArray) -> FloatArray:
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, up, -forward, eye
    return pose


def default_framing(head: Head) -> Framing:
    """The head's framing, or one fitted to the bounding box of all its meshes."""
    if head.framing is not None:
        return head.framing
    allv = np.concatenate([m.vertices for m in head.meshes.values()])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    centre = (lo + hi) / 2
    return Framing(
        target=(float(centre[0]), float(centre[1]), float(hi[2] - 0.3 * (hi[2] - lo[2]))),
        height=float(1.15 * (hi[1] - lo[1])),
    )


def camera_pose(head: Head, view: str, framing: Framing | None = None) -> FloatArray:
    """The (4, 4) camera pose for a named view, framing the head's face (or ``framing``)."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; choose one of {sorted(VIEWS)}")
    framing = framing if framing is not None else default_framing(head)
    az, el = (math.radians(a) for a in VIEWS[view])
    dist = framing.height / 2 / math.tan(YFOV / 2)
    target = np.asarray(framing.target)
    eye = target + dist * np.array(
        [math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)]
    )
    return _look_at(eye, target)


def _material(part: MeshPart) -> pyrender.MetallicRoughnessMaterial:
    m = part.material
    return pyrender.MetallicRoughnessMaterial(
        baseColorFactor=m.base_color,
        metallicFactor=m.metallic,
        roughnessFactor=m.roughness,
        doubleSided=m.double_sided,
    )


def pyrender_mesh(part: MeshPart, vertices: FloatArray, incidence: csr_matrix) -> pyrender.Mesh:
    """A pyrender mesh of ``part`` at ``vertices`` (n, 3), with normals and vertex colours."""
    normals = vertex_normals(vertices, part.faces, incidence)
    colors = (
        part.colors
        if part.colors is not None
        else np.tile(part.material.base_color, (part.n_vertices, 1))
    )
    prim = pyrender.Primitive(
        positions=vertices.astype(np.float32),
        normals=normals,
        color_0=np.asarray(colors, dtype=np.float32),
        indices=part.faces.astype(np.uint32),
        material=_material(part),
    )
    return pyrender.Mesh([prim], name=part.name)


def add_lights(scene: pyrender.Scene, camera: FloatArray) -> None:
    """The head's lighting for a camera at pose ``camera`` (4, 4)."""
    # Key light from the upper left, a softer fill from the right, a weak one from below the
    # camera that lifts the shadow under the nose and shows the teeth inside the mouth.
    eye = camera[:3, 3]
    target = eye - camera[:3, 2]
    right, up = camera[:3, 0], camera[:3, 1]
    for offset, intensity in (((-0.6, 0.7), 2.3), ((0.8, 0.15), 0.8), ((0.0, -0.5), 0.45)):
        source = eye + (offset[0] * right + offset[1] * up) * np.linalg.norm(eye - target)
        scene.add(
            pyrender.DirectionalLight(color=np.ones(3), intensity=intensity),
            pose=_look_at(source, target),
        )


def interleaved_buffer(mesh: pyrender.Mesh) -> NDArray[np.float32]:
    """A host copy (n, 10) of the mesh's vertex buffer layout: position, normal, colour."""
    prim = mesh.primitives[0]
    buf = np.zeros((len(prim.positions), 10), dtype=np.float32)
    buf[:, 6:] = prim.color_0
    return buf


def upload_vertices(
    mesh: pyrender.Mesh, buf: NDArray[np.float32], vertices: FloatArray, normals: ArrayLike
) -> None:
    """Write new positions (n, 3) and normals (n, 3) into the mesh's GPU vertex buffer.

    The GL context that drew the mesh must be current. Before its first draw the mesh has no
    buffer yet, and pyrender uploads whatever the primitive holds, so those are set instead.
    """
    prim = mesh.primitives[0]
    if prim._vaid is None:
        prim.positions = vertices.astype(np.float32)
        prim.normals = np.asarray(normals, dtype=np.float32)
        return
    buf[:, 0:3] = vertices
    buf[:, 3:6] = normals
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, prim._buffers[0])
    GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, buf.nbytes, buf)
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)


class Renderer:
    """Renders a head for parameter vectors, offscreen, at a fixed size and view.

    ``render(params)`` returns an (height, width, 3) uint8 image. ``in_place`` (default) keeps
    the meshes and rewrites their vertex buffers; ``False`` rebuilds the mesh nodes each
    frame. ``samples`` is the multisampling (4 is pyrender's own; 0 turns it off, which
    halves the frame time on Mesa's software renderer). Use as a context manager or call
    :meth:`close`.
    """

    def __init__(
        self,
        head: Head,
        width: int = 640,
        height: int = 480,
        view: str = "front",
        *,
        animator: Animator | None = None,
        in_place: bool = True,
        samples: int = 4,
        background: tuple[float, float, float] = BACKGROUND,
        framing: Framing | None = None,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int) or not 16 <= value <= 8192:
                raise ValueError(
                    f"{name} must be an integer pixel count in [16, 8192], got {value!r}"
                )
        if samples not in (0, 2, 4, 8):
            raise ValueError(f"samples must be 0 (off), 2, 4 or 8 (multisampling), got {samples!r}")
        self.head = head
        self.samples = samples
        self._framebuffer_made = False
        self.width, self.height, self.view = width, height, view
        self.animator = animator if animator is not None else Animator(head)
        self.in_place = in_place
        self._scene = pyrender.Scene(bg_color=(*background, 1.0), ambient_light=(0.2, 0.19, 0.19))
        pose = camera_pose(head, view, framing)
        self._scene.add(
            pyrender.PerspectiveCamera(yfov=YFOV, aspectRatio=width / height, znear=0.05, zfar=5.0),
            pose=pose,
        )
        add_lights(self._scene, pose)
        self._incidence = {
            n: vertex_normals_operator(m.n_vertices, m.faces) for n, m in head.meshes.items()
        }
        self._nodes: dict[str, pyrender.Node] = {}
        self._interleaved: dict[str, NDArray[np.float32]] = {}
        for name, part in head.meshes.items():
            mesh = self._make_mesh(part, part.vertices)
            self._nodes[name] = self._scene.add(mesh, name=name)
            self._interleaved[name] = interleaved_buffer(mesh)
        self._current: dict[str, FloatArray] = {n: m.vertices for n, m in head.meshes.items()}
        try:
            self._renderer = pyrender.OffscreenRenderer(width, height)
        except Exception as exc:  # the GL platform's own errors vary by backend
            raise RuntimeError(
                f"cannot open an offscreen OpenGL context ({type(exc).__name__}: {exc}); "
                "on a machine without a display set PYOPENGL_PLATFORM=egl and install Mesa's EGL"
            ) from exc

    def _make_mesh(self, part: MeshPart, vertices: FloatArray) -> pyrender.Mesh:
        return pyrender_mesh(part, vertices, self._incidence[part.name])

    def project(self, points: ArrayLike) -> FloatArray:
        """Pixel coordinates (n, 2) as (column, row) of world points (n, 3) in the image."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        cam_node = self._scene.main_camera_node
        view = np.linalg.inv(self._scene.get_pose(cam_node))
        proj = cam_node.camera.get_projection_matrix(self.width, self.height)
        h = np.column_stack([p, np.ones(len(p))]) @ (proj @ view).T
        ndc = h[:, :2] / h[:, 3:4]
        return np.column_stack(
            [(ndc[:, 0] + 1) / 2 * self.width, (1 - ndc[:, 1]) / 2 * self.height]
        )

    def render(self, params: ArrayLike) -> NDArray[np.uint8]:
        """The image (height, width, 3) for a parameter vector (see :meth:`Animator.deform`)."""
        return self.render_vertices(self.animator.deform(params))

    def render_vertices(self, vertices: Mapping[str, FloatArray]) -> NDArray[np.uint8]:
        """The image for explicit per-mesh vertices ``{name: (n_i, 3)}`` (others stay)."""
        for name, v in vertices.items():
            if name not in self._nodes:
                raise ValueError(f"unknown mesh {name!r}; the head has {sorted(self._nodes)}")
            if v is self._current[name]:
                continue
            part = self.head.meshes[name]
            if np.shape(v) != (part.n_vertices, 3):
                raise ValueError(
                    f"mesh {name!r}: vertices must have shape ({part.n_vertices}, 3), "
                    f"got {np.shape(v)}"
                )
            self._update(name, part, np.asarray(v, dtype=np.float64))
            self._current[name] = v
        if self._framebuffer_made:
            color, _ = self._renderer.render(self._scene)
        else:
            # pyrender makes its framebuffer on the first draw with 4 samples hard-wired; for
            # that one call its GL function is wrapped to ask for ``samples`` instead.
            original = pyrender_renderer.glRenderbufferStorageMultisample

            def storage(target: int, _samples: int, fmt: int, w: int, h: int) -> None:
                original(target, self.samples, fmt, w, h)

            pyrender_renderer.glRenderbufferStorageMultisample = storage
            try:
                color, _ = self._renderer.render(self._scene)
            finally:
                pyrender_renderer.glRenderbufferStorageMultisample = original
            self._framebuffer_made = True
        return np.ascontiguousarray(color[:, :, :3])

    def _update(self, name: str, part: MeshPart, v: FloatArray) -> None:
        if not self.in_place:
            self._scene.remove_node(self._nodes[name])
            self._nodes[name] = self._scene.add(self._make_mesh(part, v), name=name)
            return
        normals = vertex_normals(v, part.faces, self._incidence[name])
        self._renderer._platform.make_current()
        upload_vertices(self._nodes[name].mesh, self._interleaved[name], v, normals)

    def close(self) -> None:
        """Release the OpenGL context (other renderers in the process keep working)."""
        renderer = getattr(self, "_renderer", None)
        if renderer is None:
            return
        self._renderer = None
        platform = renderer._platform
        platform.make_current()
        renderer._renderer.delete()
        display = getattr(platform, "_egl_display", None)
        context = getattr(platform, "_egl_context", None)
        if display is not None and context is not None:
            # pyrender's own delete_context() also calls eglTerminate on the display, which
            # every EGL context of the process shares: it would break the other renderers.
            from OpenGL import EGL

            EGL.eglMakeCurrent(display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
            EGL.eglDestroyContext(display, context)
            # Forget both, so pyrender's __del__ hooks find nothing left to terminate.
            platform._egl_context = None
            platform._egl_display = None
        else:
            platform.delete_context()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
