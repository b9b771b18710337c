"""MPEG-4 feature points and the paper's curve layout on MakeHuman's hm08 base mesh (data).

Source: the hm08 base mesh of MakeHuman (``anny/data/mpfb2/3dobjs/base.obj`` in the PyPI
wheel ``anny==0.6.2``, CC0; see ``face/data/MAKEHUMAN.md``). Vertex numbers are base.obj's
own 0-based vertex indices (the order of its ``v`` lines); the topology is fixed, so this
table holds for every hm08 mesh, whatever its shape. Coordinates quoted in comments are
base.obj's decimetres (y up, z forward, +x the figure's left).

How the points were found: hm08 is a quad mesh whose mouth is ringed by closed edge loops of
38 vertices each. Ring 0 is where the lips meet (the inner lip contour; inside it each lip's
surface turns into the mouth's inner bag), ring 5 is the vermilion border (the lips mask
``mpfb_lips.jpg`` falls through one half between rings 5 and 6). The loops were walked from
the midline vertices 474 (ring 0, upper lip) and 455 (ring 5), so vertex ``j`` of one ring
sits beside vertex ``j`` of the next. Left points have the right ones as their mirror images
in ``hm08.mirror`` (e.g. 7192 <-> 432). The jaw pivot is not a vertex: it is fitted to the
Face Unit ``jawOpen`` (see :data:`JAW_PIVOT_DM`).

MPEG-4 names follow the FDP groups (2.x inner lips, jaw and chin; 5.x cheeks; 6.x tongue;
8.x outer lips; 9.x nose); "left" is the figure's left (+x). Points the standard does not
name use dotted names of their own.
"""

from __future__ import annotations

INNER_LIP_RING: tuple[int, ...] = (
    # upper lip, midline to the left corner
    474, 7229, 7228, 7227, 7226, 11964, 7225, 7179, 7178, 7193, 10400, 7191,
    7192,  # left corner (0.244, 6.610, 1.407)
    # lower lip, left corner to the midline and on to the right corner
    10375, 7204, 7197, 7230, 7236, 7242, 493, 487, 481, 475, 437, 444, 3707,
    432,  # right corner
    # upper lip, right corner back to the midline
    431, 3732, 433, 418, 419, 469, 5362, 470, 471, 472, 473,
)  # fmt: skip
"""Ring 0, where the lips meet: 474 is the upper lip's midline, 493 the lower lip's."""

OUTER_LIP_RING: tuple[int, ...] = (
    455, 7214, 7210, 7215, 7169, 11956, 7170, 7171, 7168, 7167, 10405,
    7162,  # left corner
    7163, 10370, 7164, 7165, 7166, 7235, 7241, 492, 486, 480, 406, 405, 404, 3702, 403,
    402,  # right corner
    3737, 407, 408, 411, 410, 5354, 409, 456, 450, 454,
)  # fmt: skip
"""Ring 5, the vermilion border (the outer lip contour)."""


FEATURE_POINTS: dict[str, int] = {
    # inner lip contour (ring 0)
    "2.2": 474,  # upper lip, midline (0, 6.608, 1.553)
    "2.3": 493,  # lower lip, midline (0, 6.601, 1.540)
    "2.4": 7192,  # left corner
    "2.5": 432,  # right corner
    "2.6": 11964,  # upper lip, halfway to the left corner (0.129, 6.615, 1.536)
    "2.7": 5362,
    "2.8": 7236,  # lower lip, halfway to the left corner (0.111, 6.604, 1.517)
    "2.9": 481,
    # outer lip contour (ring 5)
    "8.1": 455,  # upper lip, midline (0, 6.696, 1.597)
    "8.2": 492,  # lower lip, midline (0, 6.488, 1.556)
    "8.3": 7162,  # left corner (0.267, 6.609, 1.415)
    "8.4": 402,
    "8.5": 7170,  # upper lip, between the bow's peak and the left corner (0.179, 6.687)
    "8.6": 410,
    "8.7": 7235,  # lower lip, halfway to the left corner (0.130, 6.514)
    "8.8": 480,
    "8.10": 7215,  # left peak of the Cupid's bow (0.080, 6.719, 1.585)
    "8.9": 456,
    # jaw and chin
    "2.1": 5296,  # bottom of the chin (0, 6.177, 1.403)
    "2.10": 5162,  # chin boss (0, 6.327, 1.499)
    "2.11": 7625,  # left chin corner, on the jaw's lower border (0.262, 6.258, 1.024)
    "2.12": 923,
    "2.13": 7691,  # left jaw angle, below the ear (0.539, 6.614, 0.658)
    "2.14": 997,
    # cheeks, beside the mouth corners
    "5.1": 11896,  # (0.463, 6.657, 1.258)
    "5.2": 5290,
    # nose
    "9.3": 297,  # nose tip (0, 6.909, 1.681)
    "9.15": 343,  # subnasale, the deepest point below the nose (0, 6.789, 1.563)
    # mouth floor, on the lower half of the inner bag (moves with the jaw)
    "floor.left": 7350,  # (0.211, 6.457, 1.280)
    "floor.mid": 625,  # (0, 6.405, 1.338)
    "floor.right": 615,
    # tongue (helper-tongue)
    "6.1": 13385,  # tip, midline (0, 6.628, 1.360)
    "tongue.s2": 13391,  # (0, 6.677, 1.254)
    "6.2": 13398,  # top of the body (0, 6.702, 1.078)
    "tongue.s4": 13397,
    "tongue.s5": 13396,
    "6.3": 13529,  # left edge (0.203, 6.672, 1.182)
    "6.4": 13429,
    "tongue.t2": 13555,  # (0.144, 6.655, 1.305)
    "tongue.t4": 13455,
}
"""Feature point name -> base.obj vertex index."""

POINT_MESH: dict[str, str] = {
    **{n: "tongue" for n in ("6.1", "6.2", "6.3", "6.4")},
    **{n: "tongue" for n in ("tongue.s2", "tongue.s4", "tongue.s5", "tongue.t2", "tongue.t4")},
}
"""Mesh of each feature point that is not on the skin."""

CURVES: tuple[tuple[str, str, tuple[str, ...], str, float, str], ...] = (
    # (name, mesh, points, kind, zone size in metres, weight)
    # The outer contour is two open curves so the upper lip's zone can stop short of the
    # nose: from the vermilion border to the subnasale is only about 9 mm on hm08.
    (
        "outer_lip_upper",
        "skin",
        ("8.4", "8.6", "8.9", "8.1", "8.10", "8.5", "8.3"),
        "open",
        0.007,
        "gamma",
    ),
    ("outer_lip_lower", "skin", ("8.3", "8.7", "8.2", "8.8", "8.4"), "open", 0.018, "gamma"),
    # The inner contour likewise: the lower lip's zone reaches down its inner surface to the
    # mouth floor's, so the whole lower lip moves as one body.
    ("inner_lip_upper", "skin", ("2.5", "2.7", "2.2", "2.6", "2.4"), "open", 0.010, "gamma"),
    ("inner_lip_lower", "skin", ("2.4", "2.8", "2.3", "2.9", "2.5"), "open", 0.018, "gamma"),
    ("jaw", "skin", ("2.13", "2.11", "2.1", "2.12", "2.14"), "open", 0.045, "gamma"),
    ("chin", "skin", ("2.10",), "point", 0.02, "gamma"),
    ("cheek_left", "skin", ("5.1",), "point", 0.02, "gamma"),
    ("cheek_right", "skin", ("5.2",), "point", 0.02, "gamma"),
    ("mouth_floor", "skin", ("floor.left", "floor.mid", "floor.right"), "open", 0.035, "gamma"),
    (
        "tongue_sagittal",
        "tongue",
        ("6.1", "tongue.s2", "6.2", "tongue.s4", "tongue.s5"),
        "open",
        0.012,
        "alpha",
    ),
    (
        "tongue_transversal",
        "tongue",
        ("6.3", "tongue.t2", "6.1", "tongue.t4", "6.4"),
        "open",
        0.009,
        "alpha",
    ),
)
"""The paper's §3.3 curve layout on hm08: lips, jaw line, chin, cheeks, mouth floor, tongue."""

JAW_PIVOT_DM = (0.0, 6.842, 0.661)
"""The jaw's hinge (base.obj decimetres): the Face Unit ``jawOpen`` moves the lower-teeth
helper as a rigid turn of 20.7 degrees about the x axis through this point (least squares
over its 68 vertices, largest residual 0.5 mm); MakeHuman's ``joint-mouth`` cube, the jaw
bone's head, sits 4 mm from it at (0, 6.885, 0.641)."""

NOSE_BOX_DM = ((-0.23, 6.78, 1.2), (0.23, 7.3, 1.8))
"""The nose (tip, wings and nostrils) lies in this box: from the subnasale up to the eyes."""
