"""``talkinghead align AUDIO.wav --text TEXT --out OUT.TextGrid``: label a recording with
phones and words (and ``talkinghead align DIR``: every NAME.wav + NAME.txt of a folder)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from synthesis.align import AlignError, Alignment, align_file, write_alignment
from synthesis.align.aligner import mismatch_message


def alignment_json(result: Alignment) -> dict[str, Any]:
    """The JSON form: words with times and confidence, phones, warnings."""
    return {
        "source": result.source,
        "duration": round(result.duration, 6),
        "confidence": round(result.confidence, 3),
        "match": round(result.match, 3) if result.match != float("inf") else None,
        "matches": result.matches,
        "words": [
            {
                "word": w.text,
                "start": round(w.start, 4),
                "end": round(w.end, 4),
                "confidence": round(w.confidence or 0.0, 3),
            }
            for w in result.words
        ],
        "phones": [
            {"phone": p.symbol, "start": round(p.start, 4), "end": round(p.end, 4)}
            for p in result.phones
        ],
        "warnings": list(result.warnings),
    }


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise AlignError(f"text file {path} is not UTF-8 text; save it as UTF-8") from None
    except OSError as exc:
        raise AlignError(f"text file {path} cannot be read: {exc.strerror}") from None


def _checked(wav: Path, text: str, lang: str, accept_mismatch: bool) -> Alignment:
    """The alignment, refused (AlignError, exit 2) when the audio does not say the text."""
    result = align_file(wav, text, lang)
    if not result.matches and not accept_mismatch:
        raise AlignError(
            f"{mismatch_message(str(wav), result.match)}, or give --accept-mismatch to write "
            "the labels anyway"
        )
    return result


def _one(args: argparse.Namespace, wav: Path, text: str, out: Path | None) -> Alignment:
    result = _checked(wav, text, args.lang, args.accept_mismatch)
    as_json = args.json
    if out is not None:
        write_alignment(result, out)
    for warning in result.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if as_json:
        print(json.dumps(alignment_json(result), ensure_ascii=False))
    else:
        for w in result.words:
            print(f"{w.start:8.3f} {w.end:8.3f}  {w.confidence:4.2f}  {w.text}")
        if out is not None:
            print(f"wrote {out} ({len(result.phones)} phones, {len(result.words)} words)")
    return result


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in (".textgrid", ".lab"):
        raise AlignError(f"--out {out}: use a .TextGrid or a .lab file name")
    if out.is_dir():
        raise AlignError(f"--out {out} is a directory; give a file name ending in .TextGrid")


def _directory(args: argparse.Namespace, folder: Path) -> int:
    out_dir = Path(args.out) if args.out else folder
    if out_dir.exists() and not out_dir.is_dir():
        raise AlignError(f"--out {out_dir}: in directory mode give a directory")
    wavs = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".wav")
    if not wavs:
        raise AlignError(f"directory {folder} holds no .wav files; put NAME.wav + NAME.txt there")
    out_dir.mkdir(parents=True, exist_ok=True)
    failed = 0
    for wav in wavs:
        txt = wav.with_suffix(".txt")
        try:
            if not txt.is_file():
                raise AlignError(f"{wav} has no text beside it; write it to {txt}")
            result = _checked(wav, _read_text(txt), args.lang, args.accept_mismatch)
            target = out_dir / f"{wav.stem}.{args.format}"
            write_alignment(result, target)
        except AlignError as exc:
            failed += 1
            print(f"talkinghead align: error: {exc}", file=sys.stderr)
            continue
        for warning in result.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(f"{target}  {len(result.words)} words  confidence {result.confidence:.2f}")
    if failed:
        print(
            f"talkinghead align: {failed} of {len(wavs)} recordings not aligned (see above)",
            file=sys.stderr,
        )
        return 2
    return 0


def run(args: argparse.Namespace) -> int:
    """Align one recording, or every NAME.wav + NAME.txt pair of a directory."""
    source = Path(args.audio)
    if source.is_dir():
        if args.text is not None:
            raise AlignError("--text is for one recording; in directory mode each NAME.txt is read")
        return _directory(args, source)
    if args.text is None:
        txt = source.with_suffix(".txt")
        if not txt.is_file():
            raise AlignError(f"give --text TEXT, or put the text in {txt}")
        text = _read_text(txt)
    else:
        text = args.text
    out = Path(args.out) if args.out else None
    if out is not None:
        _check_out(out)
    _one(args, source, text, out)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``align`` subcommand."""
    p = sub.add_parser(
        "align",
        help="label a recording with phones and words (TextGrid or label file)",
        description="Synthesizes the text with espeak-ng, warps it onto the recording (MFCC "
        "+ DTW) and refines the boundaries by Viterbi training of per-phone HMMs. Prints each "
        "word with its start, end and confidence; warns about long silences and doubtful "
        "words, and refuses a recording that does not say its text (exit 2). AUDIO may be a "
        "directory of NAME.wav + NAME.txt pairs.",
    )
    p.add_argument("audio", help="recording (.wav), or a directory of NAME.wav + NAME.txt")
    p.add_argument("--text", help="what is said (default: the .txt beside the recording)")
    p.add_argument("--lang", default="cs", help="language / espeak-ng voice (default cs)")
    p.add_argument(
        "--out",
        help="OUT.TextGrid (phones and words tiers) or OUT.lab (phones); in directory mode "
        "a directory (default: beside the recordings)",
    )
    p.add_argument(
        "--format",
        default="TextGrid",
        choices=("TextGrid", "lab"),
        help="directory mode: file type written per recording (default TextGrid)",
    )
    p.add_argument("--json", action="store_true", help="print words, phones and warnings as JSON")
    p.add_argument(
        "--accept-mismatch",
        action="store_true",
        help="write the labels even when the audio does not say the text (a warning then); "
        "by default such a recording is refused (exit 2)",
    )
    p.set_defaults(func=run)
