"""``talkinghead phones TEXT``: the timed phones as played (the front end's, with silence at the
sentence's edges), as a table (the default), JSON (``--json``), a WAV or a TextGrid."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from synthesis.frontend import BACKENDS, write_label_file
from synthesis.frontend.audio import write_wav
from synthesis.pipeline import spoken
from synthesis.types import Utterance
from talkinghead.atomic import replacing
from talkinghead.stages.speech import add_speech_arguments, merged_text, voice_from_args
from talkinghead.validate import check_output


def utterance_json(utt: Utterance) -> dict[str, Any]:
    """The JSON form: phones with start/end seconds, duration, sample rate and language."""
    return {
        "phones": [
            {"phone": p.symbol, "start": round(p.start, 6), "end": round(p.end, 6)}
            for p in utt.phones
        ],
        "duration": round(utt.duration, 6),
        "sample_rate": utt.sample_rate,
        "language": utt.language,
    }


def run(args: argparse.Namespace) -> int:
    """Synthesize, then print the phones (a table, or JSON) and/or write the requested file.

    The output path is checked before synthesis, and the file is written beside its target
    and renamed into place, so it is complete or absent."""
    out = None if args.out is None else Path(args.out)
    check_output(out, "--out", (".wav", ".textgrid", ".lab", ".txt"))
    # As played: with silence at the edges (synthesis.edges), so that its WAV and labels
    # line up with `trajectory` and `say` for the same text.
    # Only a WAV needs the samples: without one they are dropped before the padding copies
    # them (100k characters are ~500 MB of audio).
    wav = out is not None and out.suffix.lower() == ".wav"
    voice = None
    if args.speech is not None:  # the recording's phones, aligned; its own audio
        voice = voice_from_args(args)
        utt = voice.utterance
    else:
        args.text = merged_text(args)
        if args.text_file is not None:
            raise ValueError("--text-file goes with --speech (give TEXT to synthesize)")
        if args.text is None:
            raise ValueError("give TEXT to synthesize, or --speech VOICE.wav with its text")
        utt = spoken(args.text, language=args.lang, backend=args.backend, audio=wav)
    if out is not None:
        if out.suffix.lower() == ".wav":
            if utt.audio is None:
                raise ValueError(
                    f"the {args.backend} front end makes no audio; use --backend espeak for a WAV"
                )
            with replacing(out, "the audio") as tmp:
                write_wav(tmp, utt.audio, utt.sample_rate)
        else:
            with replacing(out, "the label file") as tmp:
                write_label_file(utt.phones, tmp)
    if args.json:
        data = utterance_json(utt)
        if voice is not None:
            data["speech"] = voice.report()
        print(json.dumps(data, ensure_ascii=False))
    elif out is None:
        print(utterance_table(utt))
    else:
        print(out)
    return 0


def utterance_table(utt: Utterance) -> str:
    """The human-readable form: one ``start end phone`` line a phone, under a title line."""
    lines = [
        f"{utt.text!r} ({utt.language}): {len(utt.phones)} phones, {utt.duration:.3f} s",
        f"{'start':>8} {'end':>8}  phone",
    ]
    lines += [f"{p.start:8.3f} {p.end:8.3f}  {p.symbol}" for p in utt.phones]
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``phones`` subcommand."""
    p = sub.add_parser(
        "phones",
        help="text to timed IPA phones (and audio)",
        description="Synthesize TEXT and print its phones with their times in seconds, as "
        "played (with the silence at the sentence's edges): a table, or JSON with --json; "
        "--out writes them as a TextGrid or label file, or the audio as a WAV.",
    )
    p.add_argument("text", nargs="?", help="text to speak, e.g. 'Dobrý den'")
    p.add_argument("--lang", default="cs", help="language / espeak-ng voice (default cs)")
    p.add_argument("--backend", default="espeak", choices=sorted(BACKENDS), help="front end")
    p.add_argument(
        "--json", action="store_true", help="print the phones as JSON (default: a table)"
    )
    p.add_argument("--out", help="write FILE.wav (audio), FILE.TextGrid or FILE.lab (alignment)")
    add_speech_arguments(p)
    p.set_defaults(func=run)
