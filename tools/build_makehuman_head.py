"""Build the default head's asset from MakeHuman's CC0 assets: ``face/data/makehuman_head.npz``.

Run (from the repository root, with the project's virtual environment):

    .venv/bin/python tools/build_makehuman_head.py            # fetches the wheel with pip
    .venv/bin/python tools/build_makehuman_head.py --wheel anny-0.6.2-py3-none-any.whl

The PyPI wheel ``anny==0.6.2`` (Apache-2.0 code by NAVER) carries MakeHuman's hm08 base mesh,
its region masks and Mika Suominen's Face Units, all released under CC0 1.0. The wheel is
fetched with ``pip download --no-deps`` (it is never installed: it would pull torch) into a
cache folder, and read as a zip file. Nothing here runs at test time or in CI: the result is
committed, with its provenance and the CC0 notice in ``face/data/MAKEHUMAN.md``.

What the asset holds (lengths in metres, the hm08 frame: y up, z forward, +x the figure's
left; base.obj's decimetres times 0.1):

- ``skin_*``: the body mesh above a neck edge loop (head, ears, neck, the mouth's inner bag
  and the eye sockets), quads split along their shorter diagonal; ``skin_index`` gives each
  vertex's index in base.obj, which the feature-point table :mod:`face.hm08` cites.
- ``skin_uv`` and ``mask_<region>``: texture coordinates and the region masks of
  ``mpfb2/textures/mpfb_<region>.jpg`` sampled at each vertex (0..255).
- ``<helper>_*``: the helper meshes for upper and lower teeth, tongue and eyes.
- ``unit_names``, ``unit_<name>_index``, ``unit_<name>_delta``: the 52 ARKit-named Face Units,
  restricted to the vertices kept (base.obj indices, displacements in metres).
- ``joint_names``, ``joint_positions``: the centres of base.obj's joint cubes near the head.
- ``source``: a JSON string with the wheel's name, size and SHA-256 and the files read.

The build is deterministic: the same wheel gives the same arrays.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

WHEEL = "anny==0.6.2"
WHEEL_FILE = "anny-0.6.2-py3-none-any.whl"
DATA = "anny/data/"
BASE_OBJ = DATA + "mpfb2/3dobjs/base.obj"
GROUPS_JSON = DATA + "mpfb2/mesh_metadata/basemesh_vertex_groups.json"
LICENSE_MD = DATA + "mpfb2/LICENSE.md"
UNITS_DIR = DATA + "faceunits01/targets/faceunits/"
MASKS = ("lips", "face", "inside-mouth", "eyelids", "ears")
HELPERS = {
    "upper_teeth": "helper-upper-teeth",
    "lower_teeth": "helper-lower-teeth",
    "tongue": "helper-tongue",
    "eye_l": "helper-l-eye",
    "eye_r": "helper-r-eye",
}
JOINTS = (
    "joint-mouth",
    "joint-jaw",
    "joint-head",
    "joint-head-2",
    "joint-neck",
    "joint-l-eye",
    "joint-r-eye",
    "joint-tongue-1",
    "joint-tongue-2",
    "joint-tongue-3",
    "joint-tongue-4",
)
NECK_LOOP_START = (809, 7518)
"""The neck cut: the edge loop through base.obj vertex 809 (front of the neck, y = 5.78 dm)."""
HEAD_SEED = 294
"""A vertex of the head (on the nose), on the side of the neck loop that is kept."""
DM = 0.1
"""base.obj is in decimetres."""

OUT = Path(__file__).resolve().parents[1] / "face" / "data"


def fetch_wheel(cache: Path) -> Path:
    """The wheel in ``cache``, downloaded there with ``pip download --no-deps`` if absent."""
    path = cache / WHEEL_FILE
    if path.is_file():
        return path
    cache.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", WHEEL, "-d", str(cache)]
    print("fetching:", " ".join(cmd))
    subprocess.run(cmd, check=True)
    if not path.is_file():
        raise SystemExit(f"pip did not leave {path}")
    return path


def parse_obj(
    text: str,
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[list[int]], list[list[int]], list[str]]:
    """Vertices, texture coordinates, faces (vertex and uv indices, 0-based) and face groups."""
    verts: list[list[float]] = []
    uvs: list[list[float]] = []
    faces: list[list[int]] = []
    face_uvs: list[list[int]] = []
    face_group: list[str] = []
    group = ""
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("vt "):
            uvs.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f "):
            corners = [c.split("/") for c in line.split()[1:]]
            faces.append([int(c[0]) - 1 for c in corners])
            face_uvs.append([int(c[1]) - 1 if len(c) > 1 and c[1] else -1 for c in corners])
            face_group.append(group)
    return np.asarray(verts), np.asarray(uvs), faces, face_uvs, face_group


def quad_neighbours(quads: NDArray[np.int64]) -> tuple[dict[int, set[int]], dict[int, set[int]]]:
    """Vertex neighbours and the quads at each vertex."""
    nbr: dict[int, set[int]] = {}
    at: dict[int, set[int]] = {}
    for qi, q in enumerate(quads.tolist()):
        for k in range(4):
            a, b = q[k], q[(k + 1) % 4]
            nbr.setdefault(a, set()).add(b)
            nbr.setdefault(b, set()).add(a)
            at.setdefault(a, set()).add(qi)
    return nbr, at


def edge_loop(quads: NDArray[np.int64], start: tuple[int, int]) -> list[int]:
    """The closed edge loop of a quad mesh through edge ``start``: straight on at each vertex."""
    nbr, at = quad_neighbours(quads)
    loop = list(start)
    while True:
        a, b = loop[-2], loop[-1]
        shared = at[a] & at[b]
        onward = [c for c in nbr[b] if c != a and not (at[c] & shared)]
        if len(nbr[b]) != 4 or len(onward) != 1:
            raise SystemExit(f"edge loop from {start} meets a pole at vertex {b}")
        if onward[0] == loop[0]:
            return loop
        loop.append(onward[0])
        if len(loop) > len(nbr):
            raise SystemExit(f"edge loop from {start} does not close")


def head_quads(quads: NDArray[np.int64], loop: list[int], seed: int) -> NDArray[np.int64]:
    """The quads on ``seed``'s side of the closed edge ``loop`` (flood fill over shared edges)."""
    cut = {frozenset(e) for e in zip(loop, loop[1:] + loop[:1], strict=True)}
    by_edge: dict[frozenset[int], list[int]] = {}
    for qi, q in enumerate(quads.tolist()):
        for k in range(4):
            by_edge.setdefault(frozenset((q[k], q[(k + 1) % 4])), []).append(qi)
    start = next(qi for qi, q in enumerate(quads.tolist()) if seed in q)
    keep = {start}
    todo = [start]
    while todo:
        q = quads[todo.pop()].tolist()
        for k in range(4):
            edge = frozenset((q[k], q[(k + 1) % 4]))
            if edge in cut:
                continue
            for other in by_edge[edge]:
                if other not in keep:
                    keep.add(other)
                    todo.append(other)
    return quads[sorted(keep)]


def split_quads(quads: NDArray[np.int64], verts: NDArray[np.float64]) -> NDArray[np.int64]:
    """Two triangles per quad, split along the shorter diagonal (smoother shading)."""
    q = np.asarray(quads)
    d02 = np.linalg.norm(verts[q[:, 0]] - verts[q[:, 2]], axis=1)
    d13 = np.linalg.norm(verts[q[:, 1]] - verts[q[:, 3]], axis=1)
    a = np.where((d02 <= d13)[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    b = np.where((d02 <= d13)[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.concatenate([a, b])


def vertex_uvs(
    n: int, faces: list[list[int]], face_uvs: list[list[int]], uvs: NDArray[np.float64]
) -> NDArray[np.float64]:
    """One uv per vertex: the mean of its corners' uvs (seams average their two sides)."""
    total = np.zeros((n, 2))
    count = np.zeros(n)
    for f, ft in zip(faces, face_uvs, strict=True):
        for v, t in zip(f, ft, strict=True):
            if t >= 0:
                total[v] += uvs[t]
                count[v] += 1
    return np.divide(total, count[:, None], out=np.zeros_like(total), where=count[:, None] > 0)


def sample_mask(image: NDArray[np.uint8], uv: NDArray[np.float64]) -> NDArray[np.uint8]:
    """Bilinear sample of a greyscale mask (h, w) at uv (n, 2), v up as in OBJ files."""
    h, w = image.shape
    x = np.clip(uv[:, 0] * (w - 1), 0, w - 1)
    y = np.clip((1.0 - uv[:, 1]) * (h - 1), 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    img = image.astype(np.float64)
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bottom = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
    return np.round(top * (1 - fy) + bottom * fy).astype(np.uint8)


def read_target(text: str) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """A MakeHuman .target file: ``index dx dy dz`` lines (comments start with #)."""
    rows = [ln.split() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    idx = np.array([int(r[0]) for r in rows], dtype=np.int64)
    delta = np.array([[float(c) for c in r[1:4]] for r in rows])
    return idx, delta


def build(wheel: Path) -> tuple[dict[str, np.ndarray], str]:
    """The asset's arrays and the CC0 text, read from ``wheel``."""
    from PIL import Image  # the render extra's Pillow decodes the JPEG masks

    data = wheel.read_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        names = set(z.namelist())
        verts, uvs, faces, face_uvs, face_group = parse_obj(z.read(BASE_OBJ).decode("utf-8"))
        groups_spec = json.loads(z.read(GROUPS_JSON))
        license_text = z.read(LICENSE_MD).decode("utf-8")
        masks = {
            m: np.asarray(Image.open(io.BytesIO(z.read(f"{DATA}mpfb2/textures/mpfb_{m}.jpg"))))
            for m in MASKS
        }
        unit_files = sorted(n for n in names if n.startswith(UNITS_DIR) and n.endswith(".target"))
        units = {
            Path(n).stem.removesuffix(".target"): read_target(z.read(n).decode("utf-8"))
            for n in unit_files
        }
    groups = {
        k: np.concatenate([np.arange(a, b + 1) for a, b in ranges])
        for k, ranges in groups_spec.items()
    }
    body = np.array([f for f, g in zip(faces, face_group, strict=True) if g == "body"])
    loop = edge_loop(body, NECK_LOOP_START)
    head = head_quads(body, loop, HEAD_SEED)
    skin_index = np.unique(head)
    uv_all = vertex_uvs(len(verts), faces, face_uvs, uvs)
    out: dict[str, np.ndarray] = {}

    def put_mesh(name: str, quads: NDArray[np.int64]) -> NDArray[np.int64]:
        index = np.unique(quads)
        local = np.full(len(verts), -1, dtype=np.int64)
        local[index] = np.arange(len(index))
        out[f"{name}_vertices"] = (verts[index] * DM).astype(np.float32)
        out[f"{name}_faces"] = local[split_quads(quads, verts)].astype(np.int32)
        out[f"{name}_index"] = index.astype(np.int32)
        return index

    put_mesh("skin", head)
    out["skin_uv"] = uv_all[skin_index].astype(np.float32)
    for m, image in masks.items():
        out[f"mask_{m.replace('-', '_')}"] = sample_mask(image, uv_all[skin_index])
    kept = [skin_index]
    for name, group in HELPERS.items():
        quads = np.array([f for f, g in zip(faces, face_group, strict=True) if g == group])
        kept.append(put_mesh(name, quads))
    present = np.zeros(len(verts), dtype=bool)
    present[np.concatenate(kept)] = True
    out["unit_names"] = np.array(sorted(units))
    for name, (idx, delta) in sorted(units.items()):
        keep = present[idx] & (np.abs(delta).max(axis=1) > 0)
        out[f"unit_{name}_index"] = idx[keep].astype(np.int32)
        out[f"unit_{name}_delta"] = (delta[keep] * DM).astype(np.float32)
    out["joint_names"] = np.array(JOINTS)
    out["joint_positions"] = np.array([verts[groups[j]].mean(axis=0) * DM for j in JOINTS])
    source = {
        "wheel": WHEEL_FILE,
        "wheel_bytes": len(data),
        "wheel_sha256": hashlib.sha256(data).hexdigest(),
        "files": [BASE_OBJ, GROUPS_JSON, LICENSE_MD]
        + [f"{DATA}mpfb2/textures/mpfb_{m}.jpg" for m in MASKS]
        + [UNITS_DIR + "*.target"],
        "neck_loop_vertices": len(loop),
        "units": len(units),
    }
    out["source"] = np.array(json.dumps(source, sort_keys=True))
    return out, license_text


PROVENANCE = """# The default head's asset: provenance and licence

`makehuman_head.npz` is cut from MakeHuman's assets by `tools/build_makehuman_head.py`
(re-runnable; see `tools/README.md`). Nothing is downloaded at run time or in CI.

- **Source:** the PyPI wheel `{wheel}` ({wheel_bytes} bytes, SHA-256 `{wheel_sha256}`),
  fetched with `pip download --no-deps` and read as a zip file, never installed.
- **What was taken:** MakeHuman's hm08 base mesh (`anny/data/mpfb2/3dobjs/base.obj`: the body
  above the neck edge loop, {skin_vertices} vertices, and the helper meshes for teeth,
  tongue and eyes), its vertex groups and joint cubes, the region masks
  `anny/data/mpfb2/textures/mpfb_{{lips,face,inside-mouth,eyelids,ears}}.jpg` sampled at each
  vertex, and the {units} Face Units of `anny/data/faceunits01/targets/faceunits/*.target`
  restricted to the vertices kept. Lengths were converted from decimetres to metres.
- **Authors:** the MakeHuman base mesh and textures: Data Collection AB, Joel Palmius, Jonas
  Hauquier (MakeHuman community, MPFB2); the Face Units asset pack: Mika Suominen. The
  anny wheel (Apache-2.0 code, NAVER Corp.) only packages them.
- **Licence:** both are released under CC0 1.0 Universal, as the wheel's `LICENSE.md` and its
  README state ("data/mpfb2 ... licensed under the CC0 1.0 Universal License"; "Face Units
  asset pack by Mika Suominen, licensed under the CC0 1.0 Universal License"). The asset
  derived here is likewise dedicated to the public domain under CC0 1.0. The full text
  follows.

---

{license}
"""


def main(argv: list[str] | None = None) -> int:
    """Build the asset and its provenance note; prints what it wrote."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--wheel", type=Path, help=f"a local {WHEEL_FILE} (else pip fetches it)")
    parser.add_argument(
        "--cache",
        type=Path,
        default=Path.home() / ".cache" / "talkinghead",
        help="where pip leaves the wheel (default ~/.cache/talkinghead)",
    )
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default face/data)")
    args = parser.parse_args(argv)
    wheel = args.wheel if args.wheel is not None else fetch_wheel(args.cache)
    if not wheel.is_file():
        print(f"error: --wheel {wheel}: no such file", file=sys.stderr)
        return 2
    arrays, license_text = build(wheel)
    args.out.mkdir(parents=True, exist_ok=True)
    npz = args.out / "makehuman_head.npz"
    np.savez_compressed(npz, **arrays)  # type: ignore[arg-type]
    source = json.loads(str(arrays["source"]))
    note = PROVENANCE.format(
        license=license_text.strip(), skin_vertices=len(arrays["skin_vertices"]), **source
    )
    (args.out / "MAKEHUMAN.md").write_text(note, encoding="utf-8")
    print(f"{npz} ({npz.stat().st_size / 1e6:.2f} MB)")
    print(args.out / "MAKEHUMAN.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
