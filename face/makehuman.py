"""The default head's geometry from the committed MakeHuman asset (CC0; see data/MAKEHUMAN.md).

:func:`asset` reads ``face/data/makehuman_head.npz`` (built by
``tools/build_makehuman_head.py``); the builders here turn it into meshes: the skin with
colours from the region masks, a hair cap and brows riding on the skin, the project's own
teeth and eyes placed where hm08's helper meshes are, and hm08's tongue. Lengths are metres
in the hm08 frame (y up, z forward, +x the figure's left).
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from face import parts
from face.model import Attachment, Material, MeshPart

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

ASSET = "makehuman_head.npz"

SKIN = (0.80, 0.60, 0.50)
FACE_TINT = (0.83, 0.59, 0.51)
LIP = (0.70, 0.36, 0.38)
MOUTH = (0.30, 0.09, 0.10)
MOUTH_DEEP = (0.07, 0.02, 0.025)
EYELID = (0.76, 0.55, 0.48)
EAR = (0.80, 0.56, 0.48)
HAIR = (0.16, 0.10, 0.07)
BROW = (0.20, 0.13, 0.09)
"""Colours (linear RGB 0..1) laid on the mask regions."""

HAIR_THICKNESS = 0.005
"""The hair cap stands up to 5 mm off the scalp, thinning to nothing at the hairline."""


@functools.lru_cache(maxsize=1)
def asset() -> dict[str, Any]:
    """The asset's arrays, read once per process (``ValueError`` if it is missing)."""
    path = resources.files("face") / "data" / ASSET
    try:
        with resources.as_file(path) as p, np.load(p) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ValueError(
            f"the default head's asset face/data/{ASSET} is missing; rebuild it with "
            "python tools/build_makehuman_head.py"
        ) from None


class Hm08Index:
    """Where base.obj's vertex numbers (the hm08 table's) lie in the asset's meshes."""

    def __init__(self, arrays: dict[str, Any], meshes: tuple[str, ...]) -> None:
        self._where: dict[int, tuple[str, int]] = {}
        for mesh in meshes:
            for local, base in enumerate(arrays[f"{mesh}_index"].tolist()):
                self._where[int(base)] = (mesh, local)

    def __call__(self, base_index: int) -> tuple[str, int]:
        """``(asset mesh, local index)`` of base.obj vertex ``base_index``."""
        try:
            return self._where[int(base_index)]
        except KeyError:
            raise ValueError(f"base.obj vertex {base_index} is not in the head's asset") from None

    def local(self, mesh: str, base_indices: IntArray) -> tuple[IntArray, NDArray[np.bool_]]:
        """Local indices in ``mesh`` of ``base_indices`` (k,), and which of them are there."""
        got = [self._where.get(int(b)) for b in base_indices]
        keep = np.array([g is not None and g[0] == mesh for g in got], dtype=bool)
        idx = np.array([g[1] for g in got if g is not None and g[0] == mesh], dtype=np.int64)
        return idx, keep


def _mix(col: FloatArray, target: tuple[float, float, float], amount: FloatArray) -> None:
    a = np.clip(amount, 0.0, 1.0)[:, None]
    col[:] = col * (1 - a) + np.asarray(target) * a


def skin_colors(
    arrays: dict[str, Any], hair: FloatArray, brows: FloatArray, mouth_depth: FloatArray
) -> NDArray[np.float32]:
    """Vertex colours (n, 4) of the skin from the masks, the hair and brow weights (n,) and
    each vertex's depth inside the mouth (n,) (metres from where the lips meet; < 0 outside):
    the inner side of the lips darkens into the mouth's colour, deeper still darker."""
    n = len(arrays["skin_vertices"])
    col = np.tile(np.asarray(SKIN), (n, 1))
    m = {k: arrays[f"mask_{k}"].astype(np.float64) / 255.0 for k in ("face", "lips", "eyelids")}
    m["ears"] = arrays["mask_ears"].astype(np.float64) / 255.0
    inside = arrays["mask_inside_mouth"].astype(np.float64) / 255.0
    _mix(col, FACE_TINT, 0.6 * m["face"])
    _mix(col, EAR, 0.5 * m["ears"])
    _mix(col, EYELID, 0.5 * m["eyelids"])
    _mix(col, LIP, m["lips"])
    within = (mouth_depth >= 0).astype(np.float64)
    _mix(col, MOUTH, np.maximum(inside, within * np.clip(mouth_depth / 0.004, 0.0, 1.0)))
    _mix(col, MOUTH_DEEP, within * np.clip((mouth_depth - 0.004) / 0.015, 0.0, 1.0))
    _mix(col, HAIR, hair)
    _mix(col, BROW, 0.92 * brows)
    rgba = np.ones((n, 4), dtype=np.float32)
    rgba[:, :3] = col
    return rgba


HAIRLINE = (
    (0.0, 0.062),
    (40.0, 0.052),
    (70.0, 0.036),
    (92.0, None),
    (118.0, -0.012),
    (180.0, -0.072),
)
"""The hairline: (azimuth from the front in degrees, height above the eyes in metres); None
is just above the ear's top."""


def hair_weight(v: FloatArray, eye_y: float, ear_top: float, ear_z: float) -> FloatArray:
    """How much hair (0..1) each skin vertex (n, 3) carries: a cap above a hairline.

    The hairline (:data:`HAIRLINE`) is a height per azimuth about the vertical axis through
    the ears: over the forehead, down the temples, over the ears and down to the nape, with
    a soft edge (12 mm over the forehead, 32 mm behind the temples, wider than the skin's
    triangles there).
    """
    theta = np.degrees(np.abs(np.arctan2(v[:, 0], v[:, 2] - ear_z)))
    az = [a for a, _ in HAIRLINE]
    heights = [eye_y + h if h is not None else ear_top + 0.008 for _, h in HAIRLINE]
    line = np.interp(theta, az, heights)
    # The skin's triangles are large over the ears and the back: a wider edge there keeps
    # the colour's ramp from showing their zigzag.
    soft = 0.012 + 0.02 * np.clip((theta - 40.0) / 60.0, 0.0, 1.0)
    return np.asarray(np.clip((v[:, 1] - line) / soft, 0.0, 1.0))


def brow_weight(v: FloatArray, eyes: FloatArray) -> FloatArray:
    """How much brow (0..1) each skin vertex (n, 3) carries, for eye centres (2, 3)."""
    out = np.zeros(len(v))
    for ex, ey, ez in eyes:
        side = np.sign(ex)
        u = (v[:, 0] - ex) * side  # + toward the temple
        centre = (
            ey
            + 0.0165
            + 0.0035 * (1 - ((u - 0.001) / 0.022) ** 2)
            - 0.002 * np.clip(u, 0, None) / 0.02
        )
        half = 0.0045 * np.clip(1.0 - (u + 0.012) / 0.045, 0.5, 1.0)
        band = np.clip((half - np.abs(v[:, 1] - centre)) / 0.002 + 0.5, 0.0, 1.0)
        along = np.clip((0.024 - np.abs(u - 0.003)) / 0.004, 0.0, 1.0)
        front = np.clip((v[:, 2] - (ez - 0.005)) / 0.01, 0.0, 1.0)
        out = np.maximum(out, band * along * front)
    return out


def vertex_normals(v: FloatArray, f: IntArray) -> FloatArray:
    """Area-weighted unit normals (n, 3) of triangles ``f`` over vertices ``v``."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


def hair_cap(skin: MeshPart, weight: FloatArray) -> tuple[MeshPart, Attachment]:
    """A cap over the skin's faces where ``weight`` (n,) > 0, standing off along the normals,
    attached to the skin so it follows what moves the scalp and forehead."""
    f = skin.faces
    keep = (weight[f] > 0).any(axis=1)
    used = np.unique(f[keep])
    local = np.full(skin.n_vertices, -1, dtype=np.int64)
    local[used] = np.arange(len(used))
    normals = vertex_normals(skin.vertices, f)
    lift = HAIR_THICKNESS * np.sqrt(weight[used])
    verts = skin.vertices[used] + normals[used] * lift[:, None]
    # The cap takes the skin's own colours (hair blended in by the same weight), so its
    # zero-thickness border faces fade into the skin instead of showing their zigzag.
    colors = np.ones((len(used), 4), dtype=np.float32)
    if skin.colors is not None:
        colors[:] = skin.colors[used]
    else:
        colors[:, :3] = np.asarray(HAIR)
    part = MeshPart("hair", verts, local[f[keep]], colors, Material(roughness=0.8))
    w = csr_matrix(
        (np.ones(len(used)), (np.arange(len(used)), used)), shape=(len(used), skin.n_vertices)
    )
    return part, Attachment("hair", "skin", w)


TEETH_SCALE = (0.0117, 0.011, 0.012)
"""Metres per centimetre of :func:`face.parts.teeth` along x, y, z: its arch widened to hm08's
helper teeth (6.2 cm across)."""


def teeth(upper: bool, arrays: dict[str, Any]) -> MeshPart:
    """The project's teeth (:func:`face.parts.teeth`) set where hm08's helper teeth are.

    The upper incisors' front goes to the upper helper's front, their edge 3 mm below where
    the lips meet; both rows keep the procedural bite (lower edge 1.7 mm above the upper one,
    3 mm behind it).
    """
    pv, pf, pc = parts.teeth(upper)
    helper = arrays["upper_teeth_vertices"].astype(np.float64)
    front = float(helper[:, 2].max()) - 0.0006
    edge_y = LIP_LINE_Y - 0.003
    sx, sy, sz = TEETH_SCALE
    v = np.column_stack(
        [
            pv[:, 0] * sx,
            edge_y + (pv[:, 1] - parts.UPPER_EDGE_Y) * sy,
            front + (pv[:, 2] - parts.UPPER_TEETH_Z) * sz,
        ]
    )
    name = "upper_teeth" if upper else "lower_teeth"
    colors = pc.astype(np.float32)
    colors[:, :3] *= mouth_shade(v, front)[:, None]
    return MeshPart(name, v, pf, colors, Material(roughness=0.35))


LIP_LINE_Y = 0.66045
"""Height (metres) where hm08's lips meet at the midline (between vertices 474 and 493)."""


def eyes(arrays: dict[str, Any]) -> tuple[MeshPart, MeshPart, FloatArray]:
    """Both eyeballs (sclera, iris, pupil: :func:`face.parts.eye`) at hm08's helper eyes.

    Returns the left and right eye meshes and their centres (2, 3).
    """
    out = []
    centres = []
    for side, name in (("l", "eye_left"), ("r", "eye_right")):
        hv = arrays[f"eye_{side}_vertices"].astype(np.float64)
        centre = hv.mean(axis=0)
        radius = float(np.linalg.norm(hv - centre, axis=1).mean())
        v, f, c = parts.eye(tuple(centre), radius)
        out.append(MeshPart(name, v, f, c.astype(np.float32), Material(roughness=0.15)))
        centres.append(centre)
    return out[0], out[1], np.asarray(centres)


def mouth_shade(v: FloatArray, front_z: float) -> FloatArray:
    """A colour factor (n,) for parts inside the mouth: 1 just behind the lips, darker deeper.

    The renderer has no shadows, so the inside of the mouth would be lit like the face;
    this stands in for the light the lips and cheeks keep out.
    """
    return np.asarray(np.clip(1.0 - (front_z - v[:, 2]) / 0.035, 0.3, 1.0))


TONGUE_DROP = (0.0, -0.008, -0.003)
"""hm08's helper tongue rises above the lips' line; a tongue at rest lies behind the lower
teeth, so it is set 8 mm lower and 3 mm back (otherwise it fills an open mouth)."""


def tongue(arrays: dict[str, Any]) -> MeshPart:
    """hm08's helper tongue, lowered to rest behind the lower teeth, shaded tip to root."""
    v = arrays["tongue_vertices"].astype(np.float64) + np.asarray(TONGUE_DROP)
    z = v[:, 2]
    back = np.clip((z.max() - z) / (z.max() - z.min()), 0.0, 1.0)[:, None]
    colors = np.ones((len(v), 4), dtype=np.float32)
    colors[:, :3] = (
        np.asarray(parts.TONGUE[:3]) * (1 - back) + np.asarray(parts.TONGUE_BACK[:3]) * back
    ) * (0.62 * mouth_shade(v, float(z.max()) + 0.006))[:, None]
    return MeshPart(
        "tongue", v, arrays["tongue_faces"].astype(np.int64), colors, Material(roughness=0.4)
    )
