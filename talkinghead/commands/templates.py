"""``talkinghead templates --out DIR``: a template set for ``capture``, rendered from the
project's own head: the mouth region at a grid of parameter values, as PNGs and a CSV.

It is the test fixture of ``capture`` and a starting point for a real speaker (photograph
their mouth in the same shapes, keep the CSV). The mouth box comes from the head's MPEG-4
feature points (lip corners 8.3/8.4, upper lip 8.1, chin 2.1) projected into the frame, with
margins that keep the open jaw inside it.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np

from capture import save_templates
from synthesis.types import PARAMETER_RANGES, PARAMETERS
from talkinghead.cli import CliError
from talkinghead.progress import Progress

DEFAULT_LEVELS = (5, 5, 2, 3)
"""Grid levels of lip_opening, lip_protrusion, upper_lip_raise, jaw_rotation (150 templates)."""
MARGIN_X = 0.35
MARGIN_TOP = 0.4
MARGIN_BOTTOM = 0.35
"""Margins of the mouth box, as fractions of the mouth's width."""


def grid(levels: tuple[int, ...]) -> np.ndarray:
    """Every combination of ``levels[i]`` evenly spaced values over each parameter's
    nominal range (one level: the neutral value, 0); shape (prod(levels), 4)."""
    axes = []
    for name, n in zip(PARAMETERS, levels, strict=True):
        lo, hi = PARAMETER_RANGES[name]
        axes.append(np.linspace(lo, hi, n) if n > 1 else np.array([max(lo, 0.0)]))
    return np.array(list(itertools.product(*axes)), dtype=np.float64)


def mouth_box(project: object, head: object, width: int, height: int) -> tuple[int, int, int, int]:
    """(x, y, w, h) of the mouth region in the rendered frame, from the feature points."""
    fp = head.feature_points  # type: ignore[attr-defined]
    missing = [k for k in ("8.1", "8.3", "8.4", "2.1") if k not in fp]
    if missing:
        raise CliError(f"the head lacks feature points {missing} that place the mouth box")
    pts = np.array(
        [np.asarray(fp[k].position, dtype=np.float64) for k in ("8.1", "8.3", "8.4", "2.1")]
    )
    px = project(pts)  # type: ignore[operator]
    left, right = float(min(px[1, 0], px[2, 0])), float(max(px[1, 0], px[2, 0]))
    mouth_w = right - left
    x0 = left - MARGIN_X * mouth_w
    x1 = right + MARGIN_X * mouth_w
    y0 = float(px[0, 1]) - MARGIN_TOP * mouth_w
    y1 = float(px[3, 1]) + MARGIN_BOTTOM * mouth_w
    x0, y0 = max(0, round(x0)), max(0, round(y0))
    x1, y1 = min(width, round(x1)), min(height, round(y1))
    if x1 - x0 < 16 or y1 - y0 < 16:
        raise CliError(f"the mouth box ({x1 - x0}x{y1 - y0} px) is too small; render larger")
    return x0, y0, x1 - x0, y1 - y0


def _levels(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--levels {text!r}: write four integers, e.g. 5,5,2,3"
        ) from None
    if len(values) != len(PARAMETERS) or not all(1 <= v <= 9 for v in values):
        raise argparse.ArgumentTypeError(
            f"--levels {text!r}: four integers from 1 to 9 (for {', '.join(PARAMETERS)})"
        )
    return values


def run(args: argparse.Namespace) -> int:
    """Render the grid and write the template set."""
    from face import load_default_face
    from face.render import Renderer

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out} is a file; give a directory for the template set")
    values = grid(args.levels)
    head = load_default_face()
    images = []
    with (
        Renderer(head, args.width, args.height, view="front", samples=0) as renderer,
        Progress("templates", len(values), unit="images") as bar,
    ):
        x, y, w, h = mouth_box(renderer.project, head, args.width, args.height)
        for p in values:
            frame = renderer.render(p)
            images.append(np.ascontiguousarray(frame[y : y + h, x : x + w]))
            bar.advance()
    index = save_templates(out, images, values)
    (out / "box.txt").write_text(
        f"# mouth box in the {args.width}x{args.height} front render: x y width height\n"
        f"{x} {y} {w} {h}\n",
        encoding="utf-8",
    )
    print(f"wrote {len(images)} templates ({w}x{h} px) to {index}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``templates`` subcommand."""
    p = sub.add_parser(
        "templates",
        help="render a mouth template set for capture from the default head",
        description="Renders the default head's mouth (front view) at a grid of parameter "
        "values and writes DIR/mouth_NNN.png and DIR/templates.csv (image, lip_opening, "
        "lip_protrusion, upper_lip_raise, jaw_rotation).",
    )
    p.add_argument("--out", required=True, help="directory to write the template set into")
    p.add_argument(
        "--levels",
        type=_levels,
        default=DEFAULT_LEVELS,
        help="grid levels per parameter, in PARAMETERS order (default 5,5,2,3: 150 templates)",
    )
    p.add_argument("--width", type=int, default=640, help="render width (default 640, as render)")
    p.add_argument("--height", type=int, default=480, help="render height (default 480)")
    p.set_defaults(func=run)
