"""Landmark numbers of MediaPipe's face mesh used by capture, and the rigid reference (data).

Source of the numbers: MediaPipe's face landmark topology (Apache-2.0; 468 points, 478 with
``refine_landmarks``: 468-472 the right iris, 473-477 the left), the same landmarks
:mod:`face.mediapipe` names (13/14 inner-lip midline, 78/308 inner corners, 61/291 outer
corners, 0/17 outer-lip midline, 152 chin, 1 nose tip). "Right" is the speaker's right (the
image's left in a camera that does not mirror).

``REFERENCE_MM`` places the rigid landmarks (those the lips, jaw, brows, lids and cheeks do
not move: the nose's bridge and tip, the eyes' corners, the temples and the face's sides by
the ears) on the default head (MakeHuman hm08, CC0), in millimetres relative to landmark 168,
x toward the speaker's left, y up, z forward. They are the hm08 skin vertices that
``tests/face/data/mediapipe_on_hm08.json`` assigns to those landmarks, printed by
``tools/build_capture_reference.py``. Each frame's rigid landmarks are fitted to these
(a similarity transform), which takes the head's turn, tilt, distance and place out of every
measure; a real face differs from hm08 by a few millimetres, which only offsets the measures
by a constant that the speaker's normalization removes.
"""

from __future__ import annotations

RIGID: tuple[int, ...] = (
    168, 6, 197, 195, 5, 4, 1,  # nose bridge to tip
    98, 327,  # the nose's wings
    33, 133, 362, 263,  # eye corners (right outer, right inner, left inner, left outer)
    234, 454, 127, 356, 162, 389, 21, 251,  # the face's sides by the ears, and the temples
)  # fmt: skip
"""Rigid landmarks: the pose is fitted on these."""

INNER_GAP_PAIRS: tuple[tuple[int, int], ...] = ((13, 14), (82, 87), (312, 317))
"""Upper/lower inner-lip landmarks at the midline and a quarter of the way to each corner:
lip opening is their mean vertical distance."""

INNER_CORNERS = (78, 308)
OUTER_CORNERS = (61, 291)
UPPER_LIP_OUTER = 0
LOWER_LIP_OUTER = 17
CHIN = (152, 148, 377)
"""The chin's tip and its two neighbours along the jaw line: the jaw is their mean height."""

EYES: tuple[tuple[int, int, int, int, int], ...] = (
    (33, 133, 159, 145, 468),  # right: outer corner, inner corner, upper lid, lower lid, iris
    (263, 362, 386, 374, 473),  # left
)
"""Per eye: the corners, the lids' midpoints and the iris centre (refined landmarks)."""

BROWS: tuple[int, ...] = (105, 66, 107, 334, 296, 336)
"""The brows' middle and inner parts (both sides)."""

N_LANDMARKS = 478
"""Landmarks per face with ``refine_landmarks`` (the irises included)."""

REFERENCE_MM: dict[int, tuple[float, float, float]] = {
    168: (0.0, 0.0, 0.0),
    6: (0.0, -9.5, 2.9),
    197: (0.0, -18.7, 7.6),
    195: (0.0, -22.5, 10.0),
    5: (0.0, -28.9, 14.5),
    4: (0.0, -35.3, 17.2),
    1: (0.0, -38.3, 17.3),
    98: (-13.0, -44.5, 0.3),
    327: (13.0, -44.5, 0.3),
    33: (-40.2, -3.5, -17.1),
    133: (-16.3, -7.0, -11.8),
    362: (16.3, -7.0, -11.8),
    263: (40.2, -3.5, -17.1),
    234: (-69.4, -21.7, -67.6),
    454: (69.4, -21.7, -67.6),
    127: (-69.0, -10.5, -62.4),
    356: (69.0, -10.5, -62.4),
    162: (-65.9, 8.8, -51.3),
    389: (65.9, 8.8, -51.3),
    21: (-63.7, 17.8, -45.4),
    251: (63.7, 17.8, -45.4),
}
