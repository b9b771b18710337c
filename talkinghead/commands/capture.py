"""``talkinghead capture VIDEO.mp4 --templates DIR --out TRAJ.csv``: lip trajectories from
a front-view video by template matching (paper §4)."""

from __future__ import annotations

import argparse
from pathlib import Path

from capture import CaptureError, MouthTracker, capture_video, load_templates


def run(args: argparse.Namespace) -> int:
    """Capture, smooth, write the CSV (and print a summary)."""
    out = Path(args.out) if args.out else Path(args.video).with_suffix(".csv")
    if out.suffix.lower() != ".csv":
        raise CaptureError(f"--out {out}: use a .csv file name")
    if out.is_dir():
        raise CaptureError(f"--out {out} is a directory; give a file name ending in .csv")
    templates = load_templates(args.templates)
    tracker = MouthTracker(templates, k=args.k, pca=args.pca)
    result = capture_video(args.video, templates, smoothing=args.smooth, tracker=tracker)
    result.to_csv(out)
    low = int((result.scores < args.warn_below).sum())
    print(
        f"wrote {out}: {result.params.shape[0]} frames at {result.fps:g} fps, match score "
        f"median {float(__import__('numpy').median(result.scores)):.3f}"
    )
    if low:
        print(f"warning: {low} frames match no template well (score < {args.warn_below})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``capture`` subcommand."""
    p = sub.add_parser(
        "capture",
        help="lip trajectories from a front-view video by template matching",
        description="Finds the mouth in every frame (templates matched over a search window "
        "that follows it), compares it with every template by normalized cross-correlation, "
        "and writes the similarity-weighted parameters, smoothed, as a CSV at the video's "
        "frame rate with a per-frame match score.",
    )
    p.add_argument("video", help="front-view video (.mp4)")
    p.add_argument("--templates", required=True, help="template directory (templates.csv + images)")
    p.add_argument("--out", help="trajectory CSV to write (default: VIDEO.csv)")
    p.add_argument("--k", type=int, default=6, help="best templates averaged (default 6)")
    p.add_argument("--pca", type=int, help="compare in N principal components of the templates")
    p.add_argument("--smooth", type=float, default=1.0, help="Gaussian sigma in frames (default 1)")
    p.add_argument(
        "--warn-below", type=float, default=0.5, help="warn about frames scoring below this"
    )
    p.set_defaults(func=run)
