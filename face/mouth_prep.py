"""Step 2 of loading a face: the mouth made ready to speak (:mod:`face.mouth`, :mod:`face.lips`).

:func:`prepare_mouth` finds the inner lip contours (as the feature file lists them under
``contours``, else from the inner-lip feature points), cuts the faces between them when
``open_mouth`` asks (and checks the count), closes a neutral mouth that is open
(``neutral_gap``), presses the lips at rest (``lip_press``), and adds a mouth cavity and teeth
where the head has none (``default_cavity``, ``default_teeth``). A head without a skin or
without inner lip points passes through untouched, unless it asks for ``open_mouth``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from face import lips, mouth
from face.featurefile import FeatureSpec, require, warn
from face.model import Attachment, FeaturePoint, MeshPart, Vec3, vec3

log = logging.getLogger("face.loader")

__all__ = ["MOUTH_POINTS", "MouthParts", "open_mouth_cut", "prepare_mouth"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

MOUTH_POINTS = ("2.2", "2.3", "2.4", "2.5", "2.6", "2.7", "2.8", "2.9")
"""The inner lip feature points (MPEG-4 group 2) that locate the contours."""


@dataclass(frozen=True)
class MouthParts:
    """What :func:`prepare_mouth` made: the skin (cut, closed, with the inner-lip groups;
    None when the head has none), the feature points on the closed skin, the lips' rest
    shifts, the default parts added (cavity, teeth) with their attachments, and its notes."""

    skin: MeshPart | None
    points: dict[str, FeaturePoint]
    rest: dict[str, Vec3] = field(default_factory=dict)
    parts: dict[str, MeshPart] = field(default_factory=dict)
    attachments: tuple[Attachment, ...] = ()
    notes: tuple[str, ...] = ()


def prepare_mouth(
    features: FeatureSpec,
    *,
    open_mouth: bool | None = None,
    neutral_gap: float | None = None,
) -> MouthParts:
    """Prepare the mouth of a parsed feature file (see the module docstring).

    ``open_mouth`` and ``neutral_gap`` (metres) override the file's settings. Raises
    ``ValueError`` when ``open_mouth`` is asked of a head without a skin or inner lip points.
    """
    spec = features.raw
    notes: list[str] = []
    skin = features.meshes.get("skin")
    contours = _contours(features, skin) if skin is not None else None
    want_open = spec.get("open_mouth", False) if open_mouth is None else open_mouth
    if want_open:
        if skin is None or contours is None:
            raise ValueError(
                "open_mouth needs a mesh named 'skin' with the inner lip feature points "
                f"{mouth.UPPER_ROUTE + mouth.LOWER_ROUTE[1:-1]}"
            )
        skin = _cut(skin, contours, notes)
    if skin is None or contours is None:
        return MouthParts(skin, dict(features.points))
    upper, lower = contours
    skin = MeshPart(
        skin.name,
        skin.vertices,
        skin.faces,
        skin.colors,
        skin.material,
        {**skin.groups, "inner_lip_upper": upper, "inner_lip_lower": lower},
    )
    frame = lips.mouth_frame(features.points)
    skin = _close(skin, upper, lower, frame, _gap_setting(features, neutral_gap), notes)
    points = {
        n: FeaturePoint(n, fp.mesh, vec3(skin.vertices[fp.vertex]), fp.vertex)
        if fp.mesh == "skin" and fp.vertex is not None
        else fp
        for n, fp in features.points.items()
    }
    press = float(spec.get("lip_press", lips.PRESS / features.scale)) * features.scale
    rest = lips.closure_rest(points, gap=0.0, press=press) if press > 0 else {}
    parts, attachments = _default_parts(features, skin, upper, lower, frame, notes)
    return MouthParts(skin, points, rest, parts, attachments, tuple(notes))


def _cut(skin: MeshPart, contours: tuple[IntArray, IntArray], notes: list[str]) -> MeshPart:
    """``skin`` with the faces between the contours removed (open_mouth), noted."""
    skin, cut, expected = mouth.cut_between(skin, *contours)
    note = (
        f"open_mouth: cut {cut} faces between the inner lip contours "
        f"({len(contours[0])} and {len(contours[1])} vertices)"
    )
    notes.append(note)
    log.info(note)
    if cut != expected:
        warn(
            notes,
            f"open_mouth cut {cut} faces where a strip between the two contours has "
            f"{expected}: the contours may not follow the lips (list them under "
            "'contours' in the feature file)",
        )
    return skin


def _gap_setting(features: FeatureSpec, neutral_gap: float | None) -> float | None:
    """The neutral gap to close to, in metres, or None to measure it ("measure")."""
    setting = features.raw.get("neutral_gap", "measure") if neutral_gap is None else neutral_gap
    if setting == "measure":
        return None
    # The file's value is in its units; the override is in metres already.
    return float(float(setting) * (features.scale if neutral_gap is None else 1.0))


def _close(
    skin: MeshPart,
    upper: IntArray,
    lower: IntArray,
    frame: tuple[FloatArray, FloatArray],
    gap: float | None,
    notes: list[str],
) -> MeshPart:
    """``skin`` with its neutral mouth closed (:func:`face.lips.close_neutral`), noted."""
    closed, measured = lips.close_neutral(skin.vertices, skin.faces, upper, lower, frame, gap=gap)
    if measured > lips.CLOSED:
        notes.append(f"neutral mouth open by {measured * 1000:.1f} mm: closed in the neutral mesh")
    return MeshPart(skin.name, closed, skin.faces, skin.colors, skin.material, skin.groups)


def _default_parts(
    features: FeatureSpec,
    skin: MeshPart,
    upper: IntArray,
    lower: IntArray,
    frame: tuple[FloatArray, FloatArray],
    notes: list[str],
) -> tuple[dict[str, MeshPart], tuple[Attachment, ...]]:
    """The default mouth cavity and teeth the head lacks and the file does not refuse."""
    spec, meshes = features.raw, features.meshes
    parts: dict[str, MeshPart] = {}
    attachments = []
    if "mouth_cavity" not in meshes and spec.get("default_cavity", True):
        part, att = mouth.default_cavity(skin, upper, lower, frame)
        parts[part.name] = part
        attachments.append(att)
        notes.append("added a default mouth cavity at the inner lip contour")
    if not ({"upper_teeth", "lower_teeth"} & set(meshes)) and spec.get("default_teeth", True):
        up_t, lo_t = mouth.default_teeth(skin, upper, lower, frame)
        parts.update({up_t.name: up_t, lo_t.name: lo_t})
        notes.append("added default teeth behind the lips")
    return parts, tuple(attachments)


def _contours(features: FeatureSpec, skin: MeshPart) -> tuple[IntArray, IntArray] | None:
    """The inner lip rows: as the file lists them under 'contours', else found from the
    inner-lip feature points; None when the head has not enough of them."""
    given = features.raw.get("contours")
    if given is not None:
        rows = []
        for key in ("inner_upper", "inner_lower"):
            row = np.asarray(require(given, key, "'contours'"), dtype=np.int64)
            if row.ndim != 1 or len(row) < 3 or row.min() < 0 or row.max() >= skin.n_vertices:
                raise ValueError(
                    f"contours {key!r} must list 3 or more skin vertex indices "
                    f"(0..{skin.n_vertices - 1}), right corner first"
                )
            rows.append(row)
        if rows[0][0] != rows[1][0] or rows[0][-1] != rows[1][-1]:
            raise ValueError("contours 'inner_upper' and 'inner_lower' must share both corners")
        return rows[0], rows[1]
    try:
        return mouth.inner_contours(skin, features.points)
    except ValueError:
        return None


def open_mouth_cut(part: MeshPart, points: dict[str, FeaturePoint]) -> tuple[MeshPart, int]:
    """Remove the faces of ``part`` between its inner lip contours; returns (mesh, faces cut).

    The contours are found from the inner-lip feature points (:func:`face.mouth.inner_contours`);
    vertices stay, so indices and feature points stay valid.
    """
    missing = [p for p in MOUTH_POINTS if p not in points]
    if missing:
        raise ValueError(
            f"open_mouth needs the inner lip feature points {MOUTH_POINTS}; missing {missing}"
        )
    upper, lower = mouth.inner_contours(part, points)
    out, cut, _ = mouth.cut_between(part, upper, lower)
    return out, cut
