"""``talkinghead capture VIDEO [--out TRAJ.csv]``: the articulatory parameters of a real face on
video, measured by face landmarks (MediaPipe Face Mesh) and normalized for the speaker; or, with
``--templates DIR``, by the paper's template matching (§4)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from capture import (
    CaptureError,
    FaceTrack,
    MouthTracker,
    capture_faces,
    capture_video,
    load_templates,
)
from talkinghead.stages.speaker import calibration


def _out_path(args: argparse.Namespace) -> Path:
    out = Path(args.out) if args.out else Path(args.video).with_suffix(".csv")
    if out.suffix.lower() != ".csv":
        raise CaptureError(f"--out {out}: use a .csv file name")
    if out.is_dir():
        raise CaptureError(f"--out {out} is a directory; give a file name ending in .csv")
    return out


def describe_missing(track: FaceTrack) -> str | None:
    """One line naming the frames without a face (``None`` if every frame has one)."""
    spans = track.missing_spans()
    if not spans:
        return None
    n = int((~track.found).sum())
    parts = [
        f"{a / track.fps:.2f}-{(b + 1) / track.fps:.2f} s" if b > a else f"{a / track.fps:.2f} s"
        for a, b in spans[:6]
    ]
    more = f" and {len(spans) - 6} more" if len(spans) > 6 else ""
    return (
        f"{n} of {track.raw.shape[0]} frames show no face ({', '.join(parts)}{more}); "
        f"they have no row in the CSV"
    )


def _landmarks(args: argparse.Namespace, out: Path) -> int:
    given = calibration(args.calibration, args.smooth)
    track, norm = capture_faces(args.video, normalizer=given, smoothing=args.smooth)
    track.to_csv(out)
    if args.save_calibration:
        norm.save(args.save_calibration)
    found = track.found
    conf = float(np.median(track.confidence[found]))
    source = f"calibration {args.calibration}" if given is not None else "this recording"
    print(
        f"wrote {out}: {int(found.sum())} of {track.raw.shape[0]} frames at {track.fps:g} fps "
        f"with a face (confidence median {conf:.2f}); speaker's rest and range from {source}"
    )
    missing = describe_missing(track)
    if missing:
        print(f"warning: {missing}")
    low = int((track.confidence[found] < args.warn_below).sum())
    if low:
        print(f"warning: {low} frames have confidence below {args.warn_below:g} (turned away, "
              f"partly out of the frame or landmarks off the face)")  # fmt: skip
    return 0


def _templates(args: argparse.Namespace, out: Path) -> int:
    if args.calibration or args.save_calibration:
        raise CaptureError("--calibration and --save-calibration are for landmark capture; "
                           "drop --templates or them")  # fmt: skip
    templates = load_templates(args.templates)
    tracker = MouthTracker(templates, k=6 if args.k is None else args.k, pca=args.pca)
    result = capture_video(args.video, templates, smoothing=args.smooth, tracker=tracker)
    result.to_csv(out)
    print(
        f"wrote {out}: {result.params.shape[0]} frames at {result.fps:g} fps, match score "
        f"median {float(np.median(result.scores)):.3f}"
    )
    low = int((result.scores < args.warn_below).sum())
    if low:
        print(f"warning: {low} frames match no template well (score < {args.warn_below})")
    return 0


def run(args: argparse.Namespace) -> int:
    """Capture, write the CSV, print a summary (and warnings)."""
    out = _out_path(args)
    if args.templates is not None:
        return _templates(args, out)
    if args.k is not None or args.pca is not None:
        raise CaptureError("--k and --pca are for template matching; add --templates DIR")
    return _landmarks(args, out)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``capture`` subcommand."""
    p = sub.add_parser(
        "capture",
        help="articulatory parameters of a real face on video (face landmarks)",
        description="Measures the face in every frame with MediaPipe Face Mesh (offline), "
        "takes the head's turn, tilt and distance out by fitting its rigid landmarks, and "
        "writes lip_opening, lip_protrusion, upper_lip_raise, jaw_rotation, blink, gaze_x, "
        "gaze_y, brow_raise and smile, normalized for the speaker (rest and range from the "
        "recording or --calibration), with a per-frame confidence, as a CSV at the video's "
        "frame rate. Frames without a face get no row and are reported. With --templates, "
        "the paper's template matching instead.",
    )
    p.add_argument("video", help="front-view video of the speaker (.mp4, .avi, .mpg, ...)")
    p.add_argument("--out", help="trajectory CSV to write (default: VIDEO.csv)")
    p.add_argument(
        "--calibration",
        help="the speaker's rest and range: a JSON from --save-calibration, or a video of "
        "them speaking (default: learned from VIDEO itself)",
    )
    p.add_argument("--save-calibration", help="write the speaker's rest and range as JSON")
    p.add_argument("--smooth", type=float, default=1.0, help="Gaussian sigma in frames (default 1)")
    p.add_argument(
        "--warn-below",
        type=float,
        default=0.5,
        help="warn about frames whose confidence (or template match score) is below this",
    )
    t = p.add_argument_group("template matching (the paper's method)")
    t.add_argument("--templates", help="template directory (templates.csv + images)")
    t.add_argument("--k", type=int, help="best templates averaged (default 6)")
    t.add_argument("--pca", type=int, help="compare in N principal components of the templates")
    p.set_defaults(func=run)
