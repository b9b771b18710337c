"""``talkinghead render``: the virtual head as a PNG frame, an MP4 with speech, a contact sheet."""

from __future__ import annotations

import argparse
import logging
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from face.model import Head
from synthesis.types import PARAMETERS, Trajectory, Utterance
from talkinghead.cli import CliError

log = logging.getLogger(__name__)

VIEW_NAMES = ("front", "three_quarter", "profile")
SHEET_FRAMES = 12
"""Frames on a contact sheet made from a trajectory alone (no phones to place them)."""


def _inputs(args: argparse.Namespace) -> tuple[Utterance | None, Trajectory]:
    given = [x is not None for x in (args.text, args.trajectory, args.labels)]
    if sum(given) != 1:
        raise CliError("give exactly one of TEXT, --trajectory IN.csv or --labels FILE")
    if args.trajectory is not None:
        traj = Trajectory.from_csv(Path(args.trajectory))
        missing = [n for n in PARAMETERS if n not in traj.names]
        if len(missing) == len(PARAMETERS):
            raise CliError(
                f"--trajectory {args.trajectory}: no columns named {', '.join(PARAMETERS)}"
            )
        return None, traj
    try:
        from synthesis.models import load_model
        from synthesis.pipeline import text_to_utterance
    except ImportError as exc:  # the synthesis side is optional for --trajectory use
        raise CliError(
            f"text input needs the synthesis pipeline ({exc}); use --trajectory IN.csv"
        ) from exc
    if args.labels is not None:
        utterance = text_to_utterance(str(args.labels), language=args.lang, backend="labels")
    else:
        if not args.text.strip():
            raise CliError("TEXT is empty; give something to say")
        utterance = text_to_utterance(args.text, language=args.lang, backend=args.backend)
    model = load_model(args.model, trust=args.trust_model)
    return utterance, model.trajectory(utterance, fps=args.fps)


def _head(args: argparse.Namespace) -> Head:
    from face import load_default_head, load_head

    if args.mesh is not None and args.features is None:
        raise CliError(
            "--mesh needs --features F.json (the feature points, curves and basis) "
            "or --features mediapipe (a mesh in MediaPipe's 468-landmark topology)"
        )
    if args.features is None:
        return load_default_head()
    head = load_head(args.features, args.mesh, open_mouth=True if args.open_mouth else None)
    for note in head.notes[1:]:
        if not note.startswith("warning: "):  # warnings are already logged
            print(note)
    return head


def _check_out(path: Path | None, suffixes: tuple[str, ...], flag: str) -> None:
    if path is not None and path.suffix.lower() not in suffixes:
        raise CliError(f"{flag} {path}: use a file name ending in {' or '.join(suffixes)}")


def run(args: argparse.Namespace) -> int:
    """Render what was asked; prints the path of every file written."""
    out = Path(args.out) if args.out is not None else None
    sheet = Path(args.contact_sheet) if args.contact_sheet is not None else None
    if out is None and sheet is None and not args.window:
        raise CliError(
            "nothing to do: give --out OUT.png|OUT.mp4, --contact-sheet OUT.png or --window"
        )
    _check_out(out, (".png", ".mp4"), "--out")
    _check_out(sheet, (".png",), "--contact-sheet")
    if args.audio is not None and args.trajectory is None:
        raise CliError("--audio goes with --trajectory (TEXT and --labels bring their own audio)")
    if args.at is not None and (out is None or out.suffix.lower() != ".png"):
        raise CliError("--at SECONDS picks the frame of a PNG --out")
    if args.width % 2 or args.height % 2:
        raise CliError(f"--width/--height must be even (H.264), got {args.width}x{args.height}")
    utterance, traj = _inputs(args)
    head = _head(args)
    if out is not None and out.suffix.lower() == ".png":
        _png(out, head, traj, args)
    elif out is not None:
        _mp4(out, head, traj, utterance, args)
    if args.window:
        _window(head, traj, args)
    if sheet is not None:
        from face.contact_sheet import contact_sheet

        if utterance is not None:
            contact_sheet(
                sheet, traj, utterance.phones, head=head, title=utterance.text, view=args.view
            )
        else:
            times = np.linspace(traj.times[0], traj.times[-1], SHEET_FRAMES)
            contact_sheet(
                sheet,
                traj,
                times=list(times),
                head=head,
                title=str(args.trajectory),
                view=args.view,
            )
        print(sheet)
    return 0


def _png(out: Path, head: Head, traj: Trajectory, args: argparse.Namespace) -> None:
    from PIL import Image

    from face import Animator
    from face.render import Renderer

    if args.at is None:
        # Without --at, the frame of the widest lip opening shows the most.
        at = (
            float(traj.times[int(np.argmax(traj.column("lip_opening")))])
            if "lip_opening" in traj.names
            else 0.0
        )
    else:
        at = args.at
        if not traj.times[0] <= at <= traj.times[-1]:
            raise CliError(
                f"--at {at}: outside the trajectory ({traj.times[0]:.3f} .. {traj.times[-1]:.3f} s)"
            )
    anim = Animator(head)
    with Renderer(head, args.width, args.height, view=args.view, animator=anim) as renderer:
        image = renderer.render(anim.params_from_trajectory(traj, [at])[0])
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(out)
    print(out)


def _window(head: Head, traj: Trajectory, args: argparse.Namespace) -> None:
    """Play the trajectory in a window, in real time, at ``--fps``."""
    from face import Animator
    from face.window import show_in_window

    times = np.arange(traj.times[0], traj.times[-1] + 1e-9, 1.0 / args.fps)
    frames = Animator(head).params_from_trajectory(traj, times)
    try:
        show_in_window(head, frames, fps=args.fps, view=args.view, blink=not args.no_blink)
    except RuntimeError as exc:
        raise CliError(f"--window: {exc}") from None


def _mp4(
    out: Path, head: Head, traj: Trajectory, utterance: Utterance | None, args: argparse.Namespace
) -> None:
    from face.video import write_video, write_wav

    with tempfile.TemporaryDirectory(prefix="talkinghead-render-") as tmp:
        audio: Path | None = Path(args.audio) if args.audio is not None else None
        if audio is not None and not audio.is_file():
            raise CliError(f"--audio {audio}: no such file")
        if utterance is not None and utterance.audio is not None:
            audio = write_wav(Path(tmp) / "speech.wav", utterance.audio, utterance.sample_rate)
        elif utterance is not None:
            log.warning("the front end gave no audio; the video is silent")
        info = write_video(
            out,
            [traj],
            audio,
            fps=args.fps,
            width=args.width,
            height=args.height,
            head=head,
            view=args.view,
            blink=not args.no_blink,
        )
    print(f"{out} ({info.frames} frames, {info.video_s:.2f} s)")


def _ranged(cast: type, low: float, high: float, what: str) -> Callable[[str], Any]:
    """An argparse type: ``cast(text)`` within [low, high], else a message naming ``what``."""

    def parse(text: str) -> Any:
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (np.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"expected {what} in [{low}, {high}], got {text!r}")
        return value

    return parse


_positive = _ranged(float, 1.0, 240.0, "frames per second")
_pixels = _ranged(int, 16, 4096, "a pixel count")
_seconds = _ranged(float, 0.0, 1e6, "a time in seconds")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand."""
    p = sub.add_parser(
        "render",
        help="render the virtual head: a PNG frame, an MP4 with the speech, a contact sheet",
        description="Render the 3D head for TEXT (synthesized speech and articulation) or for "
        "a trajectory CSV: --out OUT.png (one frame, --at SECONDS), --out OUT.mp4 (H.264, "
        "25 fps, audio muxed), --contact-sheet OUT.png (one labelled frame per phone).",
    )
    p.add_argument("text", nargs="?", help="text to speak (or --trajectory / --labels)")
    p.add_argument(
        "--trajectory", type=Path, help="trajectory CSV (t,lip_opening,...) instead of TEXT"
    )
    p.add_argument("--labels", type=Path, help="label file or TextGrid of phones instead of TEXT")
    p.add_argument(
        "--window", action="store_true", help="play it in a window in real time (needs a display)"
    )
    p.add_argument("--audio", type=Path, help="WAV to mux with --trajectory")
    p.add_argument("--out", help="OUT.png (one frame) or OUT.mp4 (video)")
    p.add_argument(
        "--at", type=_seconds, help="time of the PNG frame in seconds (default: widest lip opening)"
    )
    p.add_argument("--contact-sheet", help="write a contact sheet PNG (one frame per phone)")
    p.add_argument("--mesh", help="a head mesh trimesh reads (OBJ, PLY, GLB); needs --features")
    p.add_argument(
        "--features",
        help="feature-point JSON of a user's head (docs/feature-file.md), or 'mediapipe' for a "
        "mesh in MediaPipe's 468-landmark face topology",
    )
    p.add_argument(
        "--open-mouth",
        action="store_true",
        help="cut the faces between the inner lip contours of --mesh (it prints what it cut)",
    )
    p.add_argument(
        "--no-blink", action="store_true", help="no automatic blinks in the video or window"
    )
    p.add_argument("--view", default="front", choices=VIEW_NAMES, help="camera (default front)")
    p.add_argument("--width", type=_pixels, default=640, help="frame width in pixels (default 640)")
    p.add_argument(
        "--height", type=_pixels, default=480, help="frame height in pixels (default 480)"
    )
    p.add_argument(
        "--fps", type=_positive, default=25.0, help="video frames per second (default 25)"
    )
    p.add_argument("--lang", default="cs", help="language of TEXT (default cs)")
    p.add_argument(
        "--model", default=None, help="articulatory model name or file (default cohen-massaro)"
    )
    p.add_argument(
        "--trust-model",
        action="store_true",
        help="also load a pickle/joblib --model file, which can run code; only for files you "
        "trust (model files are JSON data otherwise)",
    )
    p.add_argument("--backend", default="espeak", help="TTS front end for TEXT (default espeak)")
    p.set_defaults(func=run)
