"""Print the rigid-landmark reference of :mod:`capture.reference` (re-runnable, by hand).

Where MediaPipe's face landmarks that the lips, jaw, brows and eyelids do not move lie on the
default head (MakeHuman hm08, CC0): the hm08 skin vertex that
``tests/face/data/mediapipe_on_hm08.json`` assigns to each landmark, in millimetres, relative
to landmark 168 (between the eyes). Run: ``.venv/bin/python tools/build_capture_reference.py``
and paste its output over ``REFERENCE_MM`` in ``capture/reference.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from capture.reference import RIGID  # noqa: E402
from face import makehuman  # noqa: E402

TABLE = ROOT / "tests" / "face" / "data" / "mediapipe_on_hm08.json"


def main() -> None:
    arrays = makehuman.asset()
    where = {int(b): i for i, b in enumerate(arrays["skin_index"])}
    table = json.loads(TABLE.read_text())["hm08_vertex"]
    v = arrays["skin_vertices"].astype(np.float64) * 1000.0
    origin = v[where[table[168]]]
    print("REFERENCE_MM: dict[int, tuple[float, float, float]] = {")
    for lm in RIGID:
        x, y, z = v[where[table[lm]]] - origin
        print(f"    {lm}: ({x:.1f}, {y:.1f}, {z:.1f}),")
    print("}")


if __name__ == "__main__":
    main()
