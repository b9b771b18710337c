"""``talkinghead say``: speak through the head (simulated bus unless hardware is named)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from synthesis.inputs import problem, read_text
from talkinghead.limits import MAX_SAY_CHARS
from talkinghead.progress import Progress, tell
from talkinghead.report import write_report
from talkinghead.stages.outputs import add_view_options
from talkinghead.stages.say import SayOptions, say
from talkinghead.stages.speech import (
    add_speech_arguments,
    merged_text,
    read_text_file,
    transcript,
)
from talkinghead.validate import check_output


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``say`` subcommand."""
    p = sub.add_parser(
        "say",
        help="speak TEXT through the head: audio, servos, video and a report",
        description=(
            "Synthesize TEXT (or play --trajectory) on the head's servos in sync with the "
            "audio. With no hardware named the simulated bus is started on a pty and the "
            "real dynamixel-sdk drives it."
        ),
    )
    p.add_argument("text", nargs="?", help="what to say (sentences are streamed one by one)")
    p.add_argument(
        "--text-file",
        type=Path,
        help=f"read TEXT from this UTF-8 file ('-': stdin); up to {MAX_SAY_CHARS} characters",
    )
    p.add_argument("--trajectory", type=Path, help="play this trajectory CSV instead of TEXT")
    add_speech_arguments(p, text_file=False)
    p.add_argument("--lang", default="cs", help="language of TEXT (default cs)")
    p.add_argument("--model", help="articulatory model name or path (default cohen-massaro)")
    p.add_argument(
        "--trust-model",
        action="store_true",
        help="also load a pickle/joblib --model file, which can run code; only for files you "
        "trust (model files are JSON data otherwise)",
    )
    p.add_argument("--head", type=Path, help="head file (default: the shipped six-servo mouth)")
    p.add_argument("--bus", help="'sim' or a serial port such as /dev/ttyUSB0 (default: head's)")
    p.add_argument("--video", type=Path, help="write commanded | measured side by side, MP4")
    p.add_argument("--audio", type=Path, help="write the speech audio as WAV")
    p.add_argument("--report", type=Path, help="write the run report as JSON")
    p.add_argument(
        "--sink",
        choices=("auto", "sounddevice", "wav"),
        default="auto",
        help="audio output: auto picks a sound card if there is one, else WAV",
    )
    add_view_options(p)
    p.add_argument(
        "--plan",
        choices=("on", "off"),
        default=None,
        help="on: plan the servo goals within each servo's velocity and acceleration limits "
        "and lag, early enough to reach the key targets (default); off: command each servo "
        "its lead time ahead and let the safety limiter clamp",
    )
    p.add_argument(
        "--server",
        metavar="URL",
        help="speak through a running 'talkinghead serve' at URL instead of opening the bus "
        "(token from $TALKINGHEAD_TOKEN)",
    )
    p.set_defaults(func=run)


def _summary(rep: dict[str, Any]) -> dict[str, Any]:
    """The one JSON line ``say`` prints; ``None`` where a report lacks a field."""

    def part(key: str) -> dict[str, Any]:
        value = rep.get(key)
        return value if isinstance(value, dict) else {}

    return {
        "frames_sent": part("frames").get("sent"),
        "audio_s": rep.get("audio_duration_s"),
        "sink": part("audio_sink").get("kind"),
        "faults": part("faults").get("counts"),
        "ended": part("exit").get("ended"),
    }


def _playing(bar: Progress) -> Callable[[dict[str, Any]], None]:
    """``wait_for``'s hook: seconds played of the seconds synthesized so far, on ``bar``."""

    def on_poll(rep: dict[str, Any]) -> None:  # a JSON object (the client checks)
        state = str(rep.get("state"))
        timelines = rep.get("timelines")
        played = timelines.get("servo_s") if isinstance(timelines, dict) else None
        audio = rep.get("audio_duration_s")
        if isinstance(audio, int | float) and isinstance(played, int | float) and audio > 0:
            bar.update(min(float(played), float(audio)), float(audio), state)
        else:
            bar.update(0.0, None, state)

    return on_poll


def _tell_outputs(rep: dict[str, Any], report: Path | None) -> None:
    """Say on stderr which files were written, and where the audio went without a card."""
    outputs = rep.get("outputs") or {}
    written = [
        f"{path} ({what})"
        for what, path in (("video", outputs.get("video")), ("audio", outputs.get("audio")))
        if path is not None
    ]
    if report is not None:
        written.append(f"{report} (report)")
    if written:
        tell(f"talkinghead say: wrote {', '.join(written)}")
    sink = rep.get("audio_sink") or {}
    if sink.get("kind") == "wav" and outputs.get("audio") is None and not outputs.get("video"):
        tell(f"talkinghead say: note: {sink.get('reason')}")  # not played, not written


def _voice_bytes(path: Path) -> bytes:
    """The ``--speech`` file's bytes for the service (a regular file, checked before), not
    read past what the service takes."""
    from talkinghead.serve.requests import MAX_SPEECH_BYTES

    try:
        if path.stat().st_size > MAX_SPEECH_BYTES:
            raise ValueError(
                f"--speech {path} is over {MAX_SPEECH_BYTES} bytes, what the service takes "
                "(MAX_SPEECH_BYTES); send a shorter recording, or mono / 16 kHz"
            )
        return path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read --speech {path}: {exc.strerror}") from None


def _through_server(args: argparse.Namespace) -> int:
    """``say --server URL``: the service speaks; its report is printed / written."""
    from talkinghead import client

    local_only = {
        "--head": args.head,
        "--bus": args.bus,
        "--video": args.video,
        "--audio": args.audio,
        "--window": args.window,
    }
    given = [flag for flag, value in local_only.items() if value is not None]
    if given:
        raise ValueError(f"{given[0]} does not go with --server (the service holds the head)")
    if (args.text is None) == (args.trajectory is None):
        raise ValueError("give either TEXT or --trajectory IN.csv, not both or neither")
    check_output(args.report, "--report", (".json",))
    csv_text = None
    if args.trajectory is not None:
        try:
            csv_text = read_text(args.trajectory)  # a regular file: a FIFO would hang
        except (OSError, UnicodeDecodeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
            raise ValueError(f"cannot read --trajectory {args.trajectory}: {why}") from None
    speech = None if args.speech is None else _voice_bytes(args.speech)
    try:
        # Waits as long as the service speaks (a long text takes minutes): Ctrl-C ends it.
        with Progress("say", unit="s of audio") as bar:
            rep = client.say(
                args.server,
                args.text,
                lang=args.lang,
                model=args.model,
                trajectory=csv_text,
                plan=None if args.plan is None else args.plan == "on",
                speech=speech,
                timeout=math.inf,
                on_poll=_playing(bar),
            )
    except client.ServiceError as exc:
        if 400 <= exc.status < 500:
            raise ValueError(f"the service refused it: {exc.body.get('error', exc)}") from None
        print(f"talkinghead say: error: the service failed: {exc}", file=sys.stderr)
        return 1
    except client.ServiceUnreachable as exc:  # nothing there, or not the service
        print(f"talkinghead say: error: {exc}", file=sys.stderr)
        return 1
    if args.report is not None:
        write_report(args.report, rep)  # atomic: complete or absent
    print(json.dumps({**_summary(rep), "id": rep.get("id")}, ensure_ascii=False))
    if rep.get("state") in ("done", "stopped"):
        return 0
    why = rep.get("error") or "the service gave no reason"
    where = f"; report written to {args.report}" if args.report is not None else ""
    print(
        f"talkinghead say: error: utterance {rep.get('id')} {rep.get('state')}: {why}{where}",
        file=sys.stderr,
    )
    return 1


def run(args: argparse.Namespace) -> int:
    """Run ``say``; exit 1 (with the report written) when the bus or an output failed."""
    args.text = merged_text(args)
    if args.text_file is not None:
        if args.text is not None:
            raise ValueError("give TEXT or --text-file FILE, not both")
        args.text = read_text_file(args.text_file)
    if args.speech is not None:
        if args.trajectory is not None:
            raise ValueError("--speech plays a voice with its text, not a --trajectory")
        why = problem(args.speech)
        if why is not None:  # before looking for its text
            raise ValueError(f"--speech {args.speech} {why}; give a WAV recording")
        args.text = transcript(args.speech, args.text)  # else NAME.txt beside the WAV
    if args.server is not None:
        return _through_server(args)
    opts = SayOptions(
        text=args.text,
        trajectory=args.trajectory,
        speech=args.speech,
        language=args.lang,
        model=args.model,
        trust_model=args.trust_model,
        head=args.head,
        bus=args.bus,
        video=args.video,
        audio=args.audio,
        report=args.report,
        sink=args.sink,
        mirror=args.mirror,
        window=args.window,
        plan=args.plan != "off",  # on unless said otherwise
    )
    result = say(opts)
    print(json.dumps(_summary(result.report), ensure_ascii=False))
    if result.error is None:  # after a failure the one error line says what was written
        _tell_outputs(result.report, args.report if result.report_written else None)
    if isinstance(result.error, KeyboardInterrupt):
        raise KeyboardInterrupt
    if result.error is not None:
        where = f"; report written to {args.report}" if result.report_written else ""
        if isinstance(result.error, ValueError):  # bad input found mid-way (e.g. --lang)
            raise ValueError(f"{result.error}{where}")
        print(f"talkinghead say: error: {result.error}{where}", file=sys.stderr)
        return 1
    return 0
