"""``talkinghead render``: the virtual head as a PNG frame, an MP4 with speech, a contact sheet."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from face.model import FaceModel
from synthesis.inputs import problem
from synthesis.types import Trajectory, Utterance
from talkinghead.atomic import replacing, temp_beside
from talkinghead.cli import CliError
from talkinghead.progress import Progress
from talkinghead.validate import check_frames, check_output, read_trajectory

log = logging.getLogger(__name__)

VIEW_NAMES = ("front", "three_quarter", "profile")
SHEET_FRAMES = 12
"""Frames on a contact sheet made from a trajectory alone (no phones to place them)."""


def _inputs(args: argparse.Namespace) -> tuple[Utterance | None, Trajectory]:
    from talkinghead.stages.speech import merged_text, voice_from_args, voice_trajectory

    if args.speech is not None:
        if args.trajectory is not None or args.labels is not None:
            raise CliError("--speech brings its own phones and audio: no --trajectory or --labels")
        from synthesis.models import load_model

        model = load_model(args.model, trust=args.trust_model)
        voice = voice_from_args(args)
        check_frames(voice.utterance.duration, args.fps, f"--speech {args.speech}")
        return voice.utterance, voice_trajectory(model, voice, args.fps)
    if args.text_file is not None:
        raise CliError("--text-file goes with --speech (give TEXT to synthesize)")
    args.text = merged_text(args)
    given = [x is not None for x in (args.text, args.trajectory, args.labels)]
    if sum(given) != 1:
        raise CliError(
            "give exactly one of TEXT, --trajectory IN.csv, --labels FILE or --speech VOICE.wav"
        )
    if args.trajectory is not None:
        # At least one standard column (the face holds the others neutral), bounded length.
        traj = read_trajectory(Path(args.trajectory), complete=False)
        return None, traj
    try:
        from synthesis.models import load_model
        from synthesis.pipeline import articulate, spoken
    except ImportError as exc:  # the synthesis side is optional for --trajectory use
        raise CliError(
            f"text input needs the synthesis pipeline ({exc}); use --trajectory IN.csv"
        ) from exc
    if args.labels is not None:
        utterance = spoken(str(args.labels), language=args.lang, backend="labels")
    else:
        if not args.text.strip():
            raise CliError("TEXT is empty; give something to say")
        utterance = spoken(args.text, language=args.lang, backend=args.backend)
    check_frames(utterance.duration, args.fps, f"--labels {args.labels}" if args.labels else "TEXT")
    return utterance, articulate(
        load_model(args.model, trust=args.trust_model), utterance, fps=args.fps
    )


def _head(args: argparse.Namespace) -> FaceModel:
    from face import load_default_face, load_face

    if args.mesh is not None and args.features is None:
        raise CliError(
            "--mesh needs --features F.json (the feature points, curves and basis) "
            "or --features mediapipe (a mesh in MediaPipe's 468-landmark topology)"
        )
    if args.features is None:
        return load_default_face()
    head = load_face(args.features, args.mesh, open_mouth=True if args.open_mouth else None)
    for note in head.notes[1:]:
        if not note.startswith("warning: "):  # warnings are already logged
            print(note)
    return head


def _check_audio(path: Path) -> None:
    """Refuse an ``--audio`` file ffmpeg cannot read as audio, before anything renders."""
    from face.video import audio_duration

    why = problem(path)  # missing, or a FIFO that ffmpeg would wait on
    if why is not None:
        raise CliError(f"--audio {path} {why}")
    try:
        audio_duration(path)
    except (ValueError, RuntimeError):  # wave.Error became ValueError; ffmpeg's RuntimeError
        raise CliError(
            f"--audio {path}: not an audio file ffmpeg can read; give a WAV (or MP3, FLAC, ...)"
        ) from None


def run(args: argparse.Namespace) -> int:
    """Render what was asked; prints the path of every file written."""
    out = Path(args.out) if args.out is not None else None
    sheet = Path(args.contact_sheet) if args.contact_sheet is not None else None
    if out is None and sheet is None and not args.window:
        raise CliError(
            "nothing to do: give --out OUT.png|OUT.mp4, --contact-sheet OUT.png or --window"
        )
    check_output(out, "--out", (".png", ".mp4"))
    check_output(sheet, "--contact-sheet", (".png",))
    if args.audio is not None and args.trajectory is None:
        raise CliError(
            "--audio goes with --trajectory (TEXT, --labels and --speech bring their own audio)"
        )
    if args.audio is not None:
        _check_audio(Path(args.audio))
    if args.at is not None and (out is None or out.suffix.lower() != ".png"):
        raise CliError("--at SECONDS picks the frame of a PNG --out")
    if args.width % 2 or args.height % 2:
        raise CliError(f"--width/--height must be even (H.264), got {args.width}x{args.height}")
    utterance, traj = _inputs(args)
    if (out is not None and out.suffix.lower() == ".mp4") or args.window:
        check_frames(traj.duration, args.fps, f"--trajectory {args.trajectory}")
    head = _head(args)
    if out is not None and out.suffix.lower() == ".png":
        _png(out, head, traj, args)
    elif out is not None:
        _mp4(out, head, traj, utterance, args)
    if args.window:
        _window(head, traj, args)
    if sheet is not None:
        from face.contact_sheet import contact_sheet

        with replacing(sheet, "contact sheet") as tmp:
            if utterance is not None:
                contact_sheet(
                    tmp, traj, utterance.phones, head=head, title=utterance.text, view=args.view
                )
            else:
                times = np.linspace(traj.times[0], traj.times[-1], SHEET_FRAMES)
                contact_sheet(
                    tmp,
                    traj,
                    times=list(times),
                    head=head,
                    title=str(args.trajectory),
                    view=args.view,
                )
        print(sheet)
    return 0


def _png(out: Path, head: FaceModel, traj: Trajectory, args: argparse.Namespace) -> None:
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
    with replacing(out, "image") as tmp:
        Image.fromarray(image).save(tmp)
    print(out)


def _window(head: FaceModel, traj: Trajectory, args: argparse.Namespace) -> None:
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
    out: Path,
    head: FaceModel,
    traj: Trajectory,
    utterance: Utterance | None,
    args: argparse.Namespace,
) -> None:
    from face.video import write_video, write_wav

    audio: Path | None = Path(args.audio) if args.audio is not None else None
    speech: Path | None = None  # the front end's audio, in a hidden file beside the video
    try:
        if utterance is not None and utterance.audio is not None:
            speech = temp_beside(out.with_suffix(".wav"))
            audio = write_wav(speech, utterance.audio, utterance.sample_rate)
        elif utterance is not None:
            log.warning("the front end gave no audio; the video is silent")
        with replacing(out, "video") as tmp, Progress("render", unit="frames") as bar:
            info = write_video(
                tmp,
                [traj],
                audio,
                fps=args.fps,
                width=args.width,
                height=args.height,
                head=head,
                view=args.view,
                blink=not args.no_blink,
                progress=bar.update,
            )
    finally:
        if speech is not None:
            speech.unlink(missing_ok=True)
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
    from talkinghead.stages.speech import add_speech_arguments

    add_speech_arguments(p)
    p.set_defaults(func=run)
