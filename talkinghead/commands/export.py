"""``talkinghead export --gltf OUT.glb``: the head as glTF 2.0 with one morph target per parameter.

The browser twin (``talkinghead serve``, ``GET /``) loads this file; any glTF viewer shows
it. See :mod:`face.gltf` for the layout (morph targets named by parameter, the jaw as a hinge
node).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    p = sub.add_parser(
        "export",
        help="write the head as glTF 2.0 (.glb) with one morph target per parameter",
        description="Export the virtual head for the browser twin or any glTF viewer.",
    )
    p.add_argument("--gltf", type=Path, required=True, help="output file, .glb")
    p.add_argument("--mesh", type=Path, help="a head mesh any trimesh format (with --features)")
    p.add_argument("--features", type=Path, help="feature points JSON of --mesh")
    p.add_argument("--open-mouth", action="store_true", help="cut the mouth open (with --mesh)")
    p.add_argument(
        "--arkit",
        action="store_true",
        help="add the 52 ARKit blendshapes (the default head's Face Units) as morph targets "
        "named by ARKit, and the parameters-to-ARKit map in the scene's extras",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the file; print what was written as one JSON line."""
    from face import load_default_face, load_face
    from face.gltf import write_gltf

    if args.gltf.suffix.lower() != ".glb":
        raise ValueError(f"--gltf {args.gltf}: write a binary glTF, OUT.glb")
    if not args.gltf.parent.exists():
        raise ValueError(f"directory of {args.gltf} does not exist; create it or pick another")
    if (args.mesh is None) != (args.features is None):
        raise ValueError("give --mesh and --features together (or neither: the default head)")
    if args.mesh is not None:
        if args.arkit:
            raise ValueError(
                "--arkit needs the default head (its Face Units are the ARKit shapes); "
                "drop --mesh or --arkit"
            )
        head = load_face(args.features, mesh=args.mesh, open_mouth=args.open_mouth)
    else:
        head = load_default_face()
    info = write_gltf(args.gltf, head, arkit=args.arkit)
    info.pop("framing", None)
    if "arkit_map" in info:
        arkit_map = info.pop("arkit_map")
        info["arkit_targets"] = len(arkit_map["arkit"])
        info["arkit_residual"] = arkit_map["residual"]
    print(json.dumps(info))
    return 0
