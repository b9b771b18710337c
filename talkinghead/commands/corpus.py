"""``talkinghead corpus SRC --templates DIR --out CORPUS``: a training corpus from your own
recordings. Every NAME.wav + NAME.txt + NAME.mp4 of SRC becomes CORPUS/NAME.TextGrid (phones
and words aligned to the audio), CORPUS/NAME.csv (the lip parameters captured from the video,
one row a frame, with the match score) and CORPUS/NAME.wav: the layout the CSV corpus loader
reads (:mod:`synthesis.corpora.markers`), so ``train CORPUS`` and ``evaluate CORPUS`` work on
it.

The video's time 0 must be the WAV's time 0 (record the WAV as the video's own sound track,
or cut both from one take).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from capture import CaptureError, MouthTracker, capture_video, load_templates
from synthesis.align import AlignError, align_file, write_alignment

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")


def _video_of(wav: Path) -> Path | None:
    return next((wav.with_suffix(s) for s in VIDEO_SUFFIXES if wav.with_suffix(s).is_file()), None)


def run(args: argparse.Namespace) -> int:
    """Align and capture every recording; exit 2 if any could not be used."""
    src, out = Path(args.source), Path(args.out)
    if not src.is_dir():
        raise AlignError(f"{src} is not a directory of NAME.wav + NAME.txt + NAME.mp4")
    if out.exists() and not out.is_dir():
        raise AlignError(f"--out {out} is a file; give a directory for the corpus")
    if out.resolve() == src.resolve():
        raise AlignError("--out must be another directory than the recordings")
    wavs = sorted(p for p in src.iterdir() if p.suffix.lower() == ".wav")
    if not wavs:
        raise AlignError(f"{src} holds no .wav files; put NAME.wav + NAME.txt + NAME.mp4 there")
    templates = load_templates(args.templates)
    out.mkdir(parents=True, exist_ok=True)
    done = 0
    for wav in wavs:
        txt, video = wav.with_suffix(".txt"), _video_of(wav)
        try:
            if not txt.is_file():
                raise AlignError(f"{wav} has no text beside it; write it to {txt}")
            if video is None:
                raise CaptureError(f"{wav} has no video beside it ({', '.join(VIDEO_SUFFIXES)})")
            text = txt.read_text(encoding="utf-8")
            alignment = align_file(wav, text, args.lang)
            captured = capture_video(
                video, templates, smoothing=args.smooth, tracker=MouthTracker(templates)
            )
        except (AlignError, CaptureError, UnicodeDecodeError) as exc:
            print(f"talkinghead corpus: error: {exc}", file=sys.stderr)
            continue
        write_alignment(alignment, out / f"{wav.stem}.TextGrid")
        captured.to_csv(out / f"{wav.stem}.csv")
        shutil.copyfile(wav, out / f"{wav.stem}.wav")
        for warning in alignment.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        done += 1
        print(
            f"{wav.stem}: {len(alignment.words)} words (confidence {alignment.confidence:.2f}), "
            f"{captured.params.shape[0]} frames (match {float(captured.scores.mean()):.3f})"
        )
    print(f"corpus {out}: {done} of {len(wavs)} recordings")
    return 0 if done == len(wavs) else 2


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``corpus`` subcommand."""
    p = sub.add_parser(
        "corpus",
        help="a training corpus from NAME.wav + NAME.txt + NAME.mp4 recordings",
        description="Aligns each recording to its text (align) and captures its lip "
        "trajectories from its front-view video (capture); writes NAME.TextGrid, NAME.csv "
        "and NAME.wav into the corpus directory, which train and evaluate read.",
    )
    p.add_argument("source", help="directory of NAME.wav + NAME.txt + NAME.mp4")
    p.add_argument("--templates", required=True, help="template directory for capture")
    p.add_argument("--out", required=True, help="corpus directory to write")
    p.add_argument("--lang", default="cs", help="language / espeak-ng voice (default cs)")
    p.add_argument("--smooth", type=float, default=1.0, help="capture smoothing sigma (frames)")
    p.set_defaults(func=run)
