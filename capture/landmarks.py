"""Head pose and face measures from landmarks: pure, vectorized numpy.

Landmarks come in pixels (x right, y down, z toward the camera negative). They are turned
into head-like axes (x toward the speaker's left, y up, z toward the camera), the rigid
landmarks (:data:`capture.reference.RIGID`) are fitted to the reference by a similarity
transform (Umeyama 1991: rotation, scale, translation by SVD), and every landmark is brought
into the reference's frame, in its millimetres. A measure taken there does not change when
the head turns, tilts, moves or comes closer to the camera: only the face's own motion is
left. :func:`measure` takes the raw measures (:data:`MEASURES`) from the aligned landmarks.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from capture import reference as ref

FloatArray = NDArray[np.float64]

MEASURES: tuple[str, ...] = (
    "lip_gap_mm",
    "lip_forward_mm",
    "mouth_width_mm",
    "upper_lip_mm",
    "jaw_drop_mm",
    "eye_open",
    "iris_x",
    "iris_y",
    "brow_mm",
    "corner_mm",
)
"""The raw measures, in the reference's millimetres unless named otherwise:

- ``lip_gap_mm``: the inner lips' vertical distance (mean over ``INNER_GAP_PAIRS``);
- ``lip_forward_mm``: how far forward the lips' midline lies;
- ``mouth_width_mm``: corner to corner (outer);
- ``upper_lip_mm``: the upper lip's height (outer midline);
- ``jaw_drop_mm``: how far the chin lies below the rigid face (grows as the jaw opens);
- ``eye_open``: the lids' distance over the eye's width (mean of both eyes);
- ``iris_x``, ``iris_y``: the irises' offset from the eye corners' midpoint, in eye widths
  (+x the speaker's left, +y up);
- ``brow_mm``: the brows' height; ``corner_mm``: the mouth corners' height."""

_REF = np.array([ref.REFERENCE_MM[i] for i in ref.RIGID], dtype=np.float64)
_AXES = np.array([1.0, -1.0, -1.0])
"""Pixels (x right, y down, z away) to head-like axes (x speaker's left, y up, z toward the
camera): a half turn about x, so the frame stays right-handed."""


def head_axes(points: FloatArray) -> FloatArray:
    """Landmarks (..., n, 3) in pixels as head-like axes (same scale)."""
    return np.asarray(points, dtype=np.float64) * _AXES


def fit_pose(points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The similarity transform taking the reference's rigid landmarks onto a frame's.

    ``points`` (..., 478, 3) are landmarks in head-like axes (:func:`head_axes`). Returns
    ``scale`` (...,), ``rotation`` (..., 3, 3), ``translation`` (..., 3) with
    ``points[RIGID] ~= scale * rotation @ REF + translation``, and the fit's RMS residual
    (...,) in the reference's millimetres.
    """
    dst = np.asarray(points, dtype=np.float64)[..., list(ref.RIGID), :]
    src_mean = _REF.mean(axis=0)
    dst_mean = dst.mean(axis=-2, keepdims=True)
    a = _REF - src_mean
    b = dst - dst_mean
    cov = np.swapaxes(b, -1, -2) @ a / len(_REF)
    u, s, vt = np.linalg.svd(cov)
    d = np.ones(s.shape)
    d[..., 2] = np.sign(np.linalg.det(u @ vt))  # a rotation, never a reflection
    rotation = u @ (d[..., :, None] * vt)
    var = float((a**2).sum(axis=1).mean())
    scale = (s * d).sum(axis=-1) / var
    translation = dst_mean[..., 0, :] - scale[..., None] * (rotation @ src_mean)
    fitted = scale[..., None, None] * (a @ np.swapaxes(rotation, -1, -2)) + dst_mean
    rms = np.sqrt(((dst - fitted) ** 2).sum(axis=-1).mean(axis=-1)) / scale
    return scale, rotation, translation, rms


def align(points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Landmarks (..., 478, 3) in pixels brought into the reference's frame (millimetres).

    Returns the aligned landmarks (..., 478, 3), the pose's ``rotation`` (..., 3, 3) and
    ``scale`` (...,) (pixels per reference millimetre), and the rigid fit's RMS residual (...,).
    """
    p = head_axes(points)
    scale, rotation, translation, rms = fit_pose(p)
    local = (p - translation[..., None, :]) @ rotation / scale[..., None, None]
    return local, rotation, scale, rms


def angles_deg(rotation: FloatArray) -> FloatArray:
    """Yaw, pitch and roll (..., 3) in degrees of head rotations (..., 3, 3): yaw turns the
    face toward the speaker's left (+), pitch tips the chin up (+), roll tilts the head
    counter-clockwise as the camera sees it (+)."""
    r = np.asarray(rotation, dtype=np.float64)
    yaw = np.degrees(np.arctan2(r[..., 0, 2], r[..., 2, 2]))
    pitch = np.degrees(np.arcsin(np.clip(r[..., 1, 2], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return np.stack([yaw, pitch, roll], axis=-1)


def facing(rotation: FloatArray) -> FloatArray:
    """Cosine (...,) of the angle between where the face looks and the camera's axis."""
    return np.asarray(np.asarray(rotation)[..., 2, 2], dtype=np.float64)


def measure(aligned: FloatArray) -> FloatArray:
    """The raw measures (..., len(MEASURES)) of aligned landmarks (..., 478, 3)."""
    p = np.asarray(aligned, dtype=np.float64)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    up = [u for u, _ in ref.INNER_GAP_PAIRS]
    lo = [lw for _, lw in ref.INNER_GAP_PAIRS]
    gap = (y[..., up] - y[..., lo]).mean(axis=-1)
    mid = [ref.UPPER_LIP_OUTER, ref.LOWER_LIP_OUTER, *up, *lo]
    forward = z[..., mid].mean(axis=-1)
    c0, c1 = ref.OUTER_CORNERS
    width = np.linalg.norm(p[..., c1, :] - p[..., c0, :], axis=-1)
    upper = y[..., ref.UPPER_LIP_OUTER]
    jaw = -y[..., list(ref.CHIN)].mean(axis=-1)
    opens, irx, iry = [], [], []
    for outer, inner, lid_up, lid_low, iris in ref.EYES:
        eye_width = np.linalg.norm(p[..., outer, :] - p[..., inner, :], axis=-1)
        opens.append((y[..., lid_up] - y[..., lid_low]) / eye_width)
        centre = 0.5 * (p[..., outer, :] + p[..., inner, :])
        irx.append((x[..., iris] - centre[..., 0]) / eye_width)
        iry.append((y[..., iris] - centre[..., 1]) / eye_width)
    brow = y[..., list(ref.BROWS)].mean(axis=-1)
    corner = y[..., list(ref.OUTER_CORNERS)].mean(axis=-1)
    return np.stack(
        [
            gap,
            forward,
            width,
            upper,
            jaw,
            np.mean(opens, axis=0),
            np.mean(irx, axis=0),
            np.mean(iry, axis=0),
            brow,
            corner,
        ],
        axis=-1,
    )


FIT_GOOD_MM = 6.0
FIT_BAD_MM = 15.0
FACING_FULL_DEG = 25.0
FACING_NONE_DEG = 65.0
"""Confidence falls from 1 to 0 as the rigid fit's residual goes from FIT_GOOD_MM to
FIT_BAD_MM (a real face differs from the reference by a few millimetres; landmarks that have
slid off the face by far more), and as the face turns from FACING_FULL_DEG to
FACING_NONE_DEG off the camera (the far side's landmarks are guessed there)."""


def confidence(
    points: FloatArray, rotation: FloatArray, rms: FloatArray, size: tuple[int, int]
) -> FloatArray:
    """Per-frame confidence (...,) in [0, 1] of landmarks (..., 478, 3) in pixels of frames
    of ``size`` (width, height): the rigid fit's residual, how far the face turns from the
    camera and the share of landmarks inside the frame, multiplied."""
    fit = np.clip((FIT_BAD_MM - np.asarray(rms)) / (FIT_BAD_MM - FIT_GOOD_MM), 0.0, 1.0)
    angle = np.degrees(np.arccos(np.clip(facing(rotation), -1.0, 1.0)))
    turn = np.clip((FACING_NONE_DEG - angle) / (FACING_NONE_DEG - FACING_FULL_DEG), 0.0, 1.0)
    p = np.asarray(points)
    w, h = size
    inside = ((p[..., 0] >= 0) & (p[..., 0] < w) & (p[..., 1] >= 0) & (p[..., 1] < h)).mean(-1)
    return np.asarray(fit * turn * inside, dtype=np.float64)
