"""Derive ``mediapipe_on_hm08.json``: where each of MediaPipe's 468 face landmarks lies on
the default head (hm08), for a test mesh in MediaPipe's topology (see test_mediapipe.py).

Run once, by hand, with MediaPipe's canonical face model (Apache-2.0; not shipped here):

    python tests/face/data/derive_mediapipe_on_hm08.py canonical_face_model.obj

It fits a similarity transform from the canonical model to hm08 on eleven landmark pairs
(mouth, chin, nose), puts the lip contour landmarks on hm08's own lip rings (inner ring 0,
outer ring 5) by arc length, and gives every other landmark its own hm08 skin vertex by a
minimum-cost assignment on squared distance. The result is hm08 base.obj vertex numbers, a
fact about the CC0 head, not MediaPipe data.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))

from face import hm08, makehuman, mediapipe  # noqa: E402

PAIRS = {13: "2.2", 14: "2.3", 308: "2.4", 78: "2.5", 0: "8.1", 17: "8.2", 291: "8.3", 61: "8.4",
         152: "2.1", 4: "9.3", 199: "2.10"}  # fmt: skip


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    u, s, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = u @ d @ vt
    scale = np.trace(np.diag(s) @ d) / (a**2).sum(1).mean()
    return scale, r, md - scale * r @ ms


def main() -> None:
    canon = np.array(
        [
            [float(x) for x in ln.split()[1:4]]
            for ln in Path(sys.argv[1]).read_text().splitlines()
            if ln.startswith("v ")
        ]
    )
    arrays = makehuman.asset()
    base = arrays["skin_index"]
    v = arrays["skin_vertices"].astype(np.float64)
    where = {int(b): i for i, b in enumerate(base)}
    src = canon[list(PAIRS)]
    dst = np.array([v[where[hm08.FEATURE_POINTS[p]]] for p in PAIRS.values()])
    s, r, t = umeyama(src, dst)
    aligned = (s * (r @ canon.T)).T + t
    assigned: dict[int, int] = {}

    def along(ring: tuple[int, ...], start: int, end: int, marks: tuple[int, ...]) -> None:
        i0, i1 = ring.index(start), ring.index(end)
        n = len(ring)
        path = [ring[(i0 + k) % n] for k in range((i1 - i0) % n + 1)]
        pts = v[[where[b] for b in path]]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        for k, lm in enumerate(marks):
            target = arc[-1] * k / (len(marks) - 1)
            assigned[lm] = path[int(np.argmin(np.abs(arc - target)))]

    inner, outer = hm08.INNER_LIP_RING, hm08.OUTER_LIP_RING
    # Rings run: upper midline -> left corner -> lower -> right corner -> back to the midline.
    along(inner, 432, 7192, mediapipe.INNER_UPPER)
    along(inner, 7192, 432, mediapipe.INNER_LOWER[::-1])
    along(outer, 402, 7162, mediapipe.OUTER_UPPER)
    along(outer, 7162, 402, mediapipe.OUTER_LOWER[::-1])
    # The canonical mouth is 5.5 mm open and hm08's closed: the upper lip's midline landmark
    # 12 would land on the inside of the lip; it goes on ring 1 of the upper lip instead.
    assigned[12] = 468
    rest = [i for i in range(len(canon)) if i not in assigned]
    used = set(assigned.values())
    inside = arrays["mask_inside_mouth"] > 64  # the mouth bag is not on the face
    cand = np.array(
        [b for k, b in enumerate(base) if b not in used and v[k, 2] > 0.05 and not inside[k]]
    )
    cost = ((aligned[rest][:, None, :] - v[[where[b] for b in cand]][None]) ** 2).sum(-1)
    ri, ci = linear_sum_assignment(cost)
    for a, c in zip(ri, ci, strict=True):
        assigned[rest[a]] = int(cand[c])
    table = [int(assigned[i]) for i in range(len(canon))]
    out = Path(__file__).with_name("mediapipe_on_hm08.json")
    out.write_text(json.dumps({"hm08_vertex": table}) + "\n")
    print(out, len(set(table)), "distinct of", len(table))


if __name__ == "__main__":
    main()
