"""Rendering the head with pyrender: offscreen (EGL, also on Mesa's llvmpipe) or in a window.

Each frame the deformed vertices and their normals are written into the meshes' existing
vertex buffers (``glBufferSubData``); pyrender itself would not notice new positions (see
NOTES.md). ``in_place=False`` rebuilds the mesh nodes every frame instead, the slow path the
benchmark compares against.

What makes a frame fast on a software renderer (Mesa's llvmpipe, 2 cores here):

- **shading per vertex** (``shading="vertex"``, the default): ``face/shaders/mesh.vert``
  evaluates pyrender's metallic-roughness lighting once per vertex and the fragments only
  interpolate it; fragments are most of a frame's cost, and the head's triangles are a few
  pixels wide. ``shading="pbr"`` keeps pyrender's per-fragment shader;
- **normals from a precomputed linear map** (:class:`NormalMap`): like the vertices, the
  normals of the moving vertices are ``N0 + J @ params`` (J by finite differences, as a
  glTF morph target's normal deltas), turned by the rotations; the shader normalizes;
- **colour only, straight into a reused buffer**: pyrender's own readback also reads and
  converts the depth buffer and blits twice.

``Renderer.timings`` accumulates where the time goes (deform, normals, upload, raster,
readback), for the benchmark.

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

import time
from pathlib import Path

import pyrender
import pyrender.renderer as pyrender_renderer
from OpenGL import GL
from pyrender.shader_program import ShaderProgramCache

from face.animator import Animator
from face.model import FaceModel, Framing, MeshPart

FloatArray = NDArray[np.float64]

VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 4.0),
    "three_quarter": (38.0, 6.0),
    "profile": (90.0, 3.0),
}
"""Camera azimuth and elevation in degrees by view name (azimuth toward the subject's left)."""

BACKGROUND = (0.36, 0.40, 0.46)
YFOV = math.radians(20.0)
SHADINGS = ("vertex", "pbr")
SHADER_DIR = Path(__file__).resolve().parent / "shaders"
STAGES = ("deform", "normals", "upload", "raster", "readback")
"""The stages of a frame that :attr:`Renderer.timings` accounts for."""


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


def default_framing(head: FaceModel) -> Framing:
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


def camera_pose(head: FaceModel, view: str, framing: Framing | None = None) -> FloatArray:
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


class NormalMap:
    """Vertex normals of an animated head as a precomputed linear map of the parameters.

    For each mesh the animator moves, ``N(p) = N0 + J @ p`` over the vertices whose normals
    change (those that move and their neighbours): ``N0`` the normals at rest, column k of
    ``J`` the change at parameter k = 1 (what a glTF morph target stores as normal deltas).
    The result is not normalized (the shaders do it); rigidly turned meshes get their normals
    turned by the same rotation.
    """

    def __init__(self, animator: Animator, incidence: Mapping[str, csr_matrix]) -> None:
        head = animator.head
        self.animator = animator
        q = len(animator.parameters)
        rest = animator.rest_vertices()
        self._rest: dict[str, NDArray[np.float32]] = {}
        self._maps: dict[str, tuple[NDArray[np.int64], NDArray[np.float32]]] = {}
        linear = animator.linear_map()
        for name, part in head.meshes.items():
            n0 = vertex_normals(rest[name], part.faces, incidence[name])
            self._rest[name] = n0
            if name not in linear:
                continue
            moves, a, _ = linear[name]
            cols = []
            for k in range(q):
                if not np.any(a[..., k]):
                    cols.append(np.zeros_like(n0))
                    continue
                v = rest[name].copy()
                v[moves] += a[..., k]
                cols.append(vertex_normals(v, part.faces, incidence[name]) - n0)
            j = np.stack(cols, axis=-1)  # (n, 3, q)
            rows = np.flatnonzero(np.abs(j).max(axis=(1, 2)) > 1e-6)
            self._maps[name] = (rows, np.ascontiguousarray(j[rows].reshape(-1, q), np.float32))

    def normals(
        self, name: str, params: NDArray[np.float64], turn: FloatArray | None
    ) -> NDArray[np.float32]:
        """Normals (n, 3) of mesh ``name`` for full ``params``; ``turn`` its (4, 4) rotation."""
        n = self._rest[name]
        if name in self._maps:
            rows, j = self._maps[name]
            n = n.copy()
            n[rows] += (j @ params.astype(np.float32)).reshape(-1, 3)
        if turn is not None:
            n = n @ turn[:3, :3].T.astype(np.float32)
        return n


class Renderer:
    """Renders a head for parameter vectors, offscreen, at a fixed size and view.

    ``render(params)`` returns an (height, width, 3) uint8 image. ``in_place`` (default) keeps
    the meshes and rewrites their vertex buffers; ``False`` rebuilds the mesh nodes each
    frame. ``samples`` is the multisampling (4 is pyrender's own; 0 turns it off, which
    halves the frame time on Mesa's software renderer). ``shading`` is ``"vertex"`` (lit per
    vertex, fast on a software renderer) or ``"pbr"`` (pyrender's per-fragment shader). Use
    as a context manager or call :meth:`close`.
    """

    def __init__(
        self,
        head: FaceModel,
        width: int = 640,
        height: int = 480,
        view: str = "front",
        *,
        animator: Animator | None = None,
        in_place: bool = True,
        samples: int = 4,
        background: tuple[float, float, float] = BACKGROUND,
        framing: Framing | None = None,
        shading: str = "vertex",
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int) or not 16 <= value <= 8192:
                raise ValueError(
                    f"{name} must be an integer pixel count in [16, 8192], got {value!r}"
                )
        if samples not in (0, 2, 4, 8):
            raise ValueError(f"samples must be 0 (off), 2, 4 or 8 (multisampling), got {samples!r}")
        if shading not in SHADINGS:
            raise ValueError(f"shading must be one of {SHADINGS}, got {shading!r}")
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
        self._normal_map = NormalMap(self.animator, self._incidence)
        self.timings: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        self.frames = 0
        self._image = np.empty((height, width, 3), dtype=np.uint8)
        try:
            self._renderer = pyrender.OffscreenRenderer(width, height)
        except Exception as exc:  # the GL platform's own errors vary by backend
            raise RuntimeError(
                f"cannot open an offscreen OpenGL context ({type(exc).__name__}: {exc}); "
                "on a machine without a display set PYOPENGL_PLATFORM=egl and install Mesa's EGL"
            ) from exc
        inner = self._renderer._renderer
        if shading == "vertex":
            inner._program_cache = ShaderProgramCache(shader_dir=str(SHADER_DIR))
        # pyrender's readback also reads and converts depth; this one reads colour only.
        inner._read_main_framebuffer = self._read_color
        self.shading = shading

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
        t0 = time.perf_counter()
        p = self.animator.full_params(params)
        verts = self.animator.deform(p)
        t1 = time.perf_counter()
        self.timings["deform"] += t1 - t0
        if not self.in_place:
            return self.render_vertices(verts)
        turns = self.animator.rotation_matrices(p)
        changed = {}
        for name, v in verts.items():
            if v is self._current[name]:
                continue
            changed[name] = (v, self._normal_map.normals(name, p, turns.get(name)))
        t2 = time.perf_counter()
        self.timings["normals"] += t2 - t1
        if changed:
            self._renderer._platform.make_current()
        for name, (v, normals) in changed.items():
            upload_vertices(self._nodes[name].mesh, self._interleaved[name], v, normals)
            self._current[name] = v
        self.timings["upload"] += time.perf_counter() - t2
        return self._draw()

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
        return self._draw()

    def _draw(self) -> NDArray[np.uint8]:
        t0 = time.perf_counter()
        read_before = self.timings["readback"]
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
        read = self.timings["readback"] - read_before
        self.timings["raster"] += time.perf_counter() - t0 - read
        self.frames += 1
        return color

    def _read_color(self, scene: pyrender.Scene, flags: int) -> tuple[NDArray[np.uint8], None]:
        """pyrender's hook after its forward pass: the colour buffer, flipped upright."""
        inner = self._renderer._renderer
        w, h = inner._main_fb_dims
        GL.glFinish()  # the rasterization ends here, so the readback is timed alone
        t0 = time.perf_counter()
        if self.samples:
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb_ms)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, inner._main_fb)
            GL.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb)
        else:
            # Without multisampling the render target is an ordinary buffer: read it as is.
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb_ms)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        flipped = self._image
        GL.glReadPixels(0, 0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, flipped)  # type: ignore[arg-type]
        out = np.ascontiguousarray(flipped[::-1])
        self.timings["readback"] += time.perf_counter() - t0
        return out, None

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
