"""``talkinghead trajectory``: text or a label file to the four articulatory trajectories."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from synthesis.frontend import BACKENDS
from synthesis.models import MODEL_NAMES, TRUST_HELP, load_model
from synthesis.pipeline import articulate, spoken
from synthesis.types import Trajectory
from talkinghead.atomic import replacing
from talkinghead.limits import FPS_RANGE
from talkinghead.stages.speech import add_speech_arguments, merged_text, voice_from_args
from talkinghead.validate import check_fps, check_frames, check_output


def run(args: argparse.Namespace) -> int:
    """Build the utterance, run the model, write or print the trajectory."""
    if args.speech is None:
        args.text = merged_text(args)
        if args.text_file is not None:
            raise ValueError("--text-file goes with --speech (give TEXT to synthesize)")
        if (args.text is None) == (args.labels is None):
            raise ValueError("give exactly one of TEXT, --labels FILE or --speech VOICE.wav")
    elif args.labels is not None:
        raise ValueError("--speech brings its own phones (aligned); it does not go with --labels")
    model = load_model(args.model, trust=args.trust_model)  # before any synthesis work
    out = Path(args.out) if args.out is not None else None
    check_output(out, "--out", (".csv",) if args.arkit else (".csv", ".textgrid"))
    if args.speech is not None:
        utterance = voice_from_args(args).utterance  # aligned: the recording's own times
    elif args.labels is not None:
        utterance = spoken(str(args.labels), language=args.lang, backend="labels")
    else:
        utterance = spoken(args.text, language=args.lang, backend=args.backend)
    # The frame count is bounded before the model allocates it (--fps 1e9, 1e12 s labels).
    check_frames(utterance.duration, args.fps, f"--labels {args.labels}" if args.labels else "TEXT")
    trajectory = articulate(model, utterance, fps=args.fps)
    if args.arkit:
        trajectory = arkit_trajectory(trajectory)
    if out is None:
        sys.stdout.write(trajectory.to_csv())
    elif out.suffix.lower() == ".csv":
        with replacing(out, "trajectory") as tmp:
            trajectory.to_csv(tmp)
    else:
        with replacing(out, "TextGrid") as tmp:
            trajectory.to_textgrid(tmp, utterance.phones)
    return 0


def arkit_trajectory(trajectory: Trajectory) -> Trajectory:
    """The 52 ARKit blendshape weights (:mod:`face.arkit`) of ``trajectory``'s parameters,
    one row a frame; parameters the map does not know (the tongue) are left out."""
    from face.arkit import ARKIT_NAMES, default_arkit_map

    arkit = default_arkit_map()
    values = np.zeros((len(trajectory), len(arkit.parameters)))
    for j, name in enumerate(arkit.parameters):
        if name in trajectory.names:
            values[:, j] = trajectory.column(name)
    return Trajectory(trajectory.times, arkit.weights(values), ARKIT_NAMES)


def _fps(text: str) -> float:
    low, high = FPS_RANGE
    try:
        return check_fps(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected frames per second in [{low:g}, {high:g}], got {text!r}"
        ) from None


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``trajectory`` subcommand."""
    p = sub.add_parser(
        "trajectory",
        help="text or a label file to articulatory trajectories (CSV)",
        description="Synthesize lip opening, lip protrusion, upper lip raise and jaw rotation.",
    )
    p.add_argument("text", nargs="?", help="text to speak (or use --labels)")
    p.add_argument(
        "--labels", type=Path, help="label file ('start end phone' lines) or TextGrid instead"
    )
    p.add_argument(
        "--model",
        default=None,
        help=f"model name ({', '.join(MODEL_NAMES)}; default cohen-massaro, fitted to measured "
        f"articulation) or a JSON model file from 'talkinghead train'",
    )
    p.add_argument("--trust-model", action="store_true", help=TRUST_HELP)
    p.add_argument(
        "--fps",
        type=_fps,
        default=25.0,
        help=f"frames per second, {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g} (default 25)",
    )
    p.add_argument("--out", help="write FILE.csv or FILE.TextGrid (default: CSV to stdout)")
    p.add_argument("--lang", default="cs", help="language (default cs)")
    p.add_argument(
        "--arkit",
        action="store_true",
        help="write the 52 ARKit blendshape weights (0..1) instead of the parameters "
        "(CSV only; see face/arkit.py for the map and its residual)",
    )
    p.add_argument("--backend", default="espeak", choices=sorted(BACKENDS), help="front end")
    add_speech_arguments(p)
    p.set_defaults(func=run)
