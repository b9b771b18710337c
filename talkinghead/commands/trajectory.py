"""``talkinghead trajectory``: text or a label file to the four articulatory trajectories."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from synthesis.frontend import BACKENDS, get_backend
from synthesis.models import MODEL_NAMES, TRUST_HELP, load_model
from synthesis.pipeline import text_to_utterance


def run(args: argparse.Namespace) -> int:
    """Build the utterance, run the model, write or print the trajectory."""
    if (args.text is None) == (args.labels is None):
        raise ValueError("give either TEXT or --labels FILE (exactly one)")
    model = load_model(args.model, trust=args.trust_model)  # before any synthesis work
    if args.labels is not None:
        utterance = get_backend("labels").utterance(str(args.labels), language=args.lang)
    else:
        utterance = text_to_utterance(args.text, language=args.lang, backend=args.backend)
    trajectory = model.trajectory(utterance, fps=args.fps)
    if args.out is None:
        sys.stdout.write(trajectory.to_csv())
        return 0
    out = Path(args.out)
    if out.suffix.lower() == ".csv":
        trajectory.to_csv(out)
    elif out.suffix.lower() == ".textgrid":
        trajectory.to_textgrid(out, utterance.phones)
    else:
        raise ValueError(f"--out {out}: use a .csv or .TextGrid file name")
    return 0


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fps must be a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"--fps must be a positive number, got {text!r}")
    return value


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
    p.add_argument("--fps", type=_fps, default=25.0, help="frames per second (default 25)")
    p.add_argument("--out", help="write FILE.csv or FILE.TextGrid (default: CSV to stdout)")
    p.add_argument("--lang", default="cs", help="language (default cs)")
    p.add_argument("--backend", default="espeak", choices=sorted(BACKENDS), help="front end")
    p.set_defaults(func=run)
