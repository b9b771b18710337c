"""``talkinghead corpus SRC --out CORPUS``: a training corpus from your own recordings.

Every NAME.txt of SRC with a video beside it (NAME.mp4, .avi, .mov, .mkv, .mpg, .webm) and
its sound (NAME.wav, or else the video's own sound track) becomes CORPUS/NAME.TextGrid
(phones and words aligned to the audio), CORPUS/NAME.csv (the face's parameters captured
from the video by landmarks, one row a frame with a face, with its confidence) and
CORPUS/NAME.wav: the layout the CSV corpus loader reads (:mod:`synthesis.corpora.markers`),
so ``train CORPUS`` and ``evaluate CORPUS`` work on it.

The speaker's rest and range are learned over all of that speaker's recordings together (the
speaker is the file name up to its first underscore, as the corpus loader has it), or taken
from ``--calibration``. ``--templates DIR`` captures by the paper's template matching instead.
The video's time 0 must be the WAV's time 0 (record the WAV as the video's own sound track,
or cut both from one take).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from capture import (
    Capture,
    CaptureError,
    FaceTrack,
    MouthTracker,
    SpeakerNormalizer,
    TemplateSet,
    capture_video,
    fit_speaker,
    load_templates,
    measure_video,
)
from synthesis.align import AlignError, Alignment, align_file, write_alignment
from synthesis.corpora.base import speaker_of
from talkinghead.commands.capture import calibration, describe_missing

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".mpg", ".mpeg", ".webm")


def _video_of(stem: Path) -> Path | None:
    return next(
        (stem.with_suffix(s) for s in VIDEO_SUFFIXES if stem.with_suffix(s).is_file()), None
    )


def sound_track(video: Path, wav: Path) -> Path:
    """Write the video's sound track to ``wav`` (mono 16-bit PCM, the video's rate)."""
    import imageio_ffmpeg

    done = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-nostdin", "-v", "error", "-y", "-i", str(video),
         "-vn", "-ac", "1", "-c:a", "pcm_s16le", str(wav)],
        capture_output=True,
        text=True,
    )  # fmt: skip
    if done.returncode != 0 or not wav.is_file():
        last = (done.stderr.strip().splitlines() or ["no audio stream"])[-1]
        raise CaptureError(f"{video} has no readable sound track ({last}); put NAME.wav beside it")
    return wav


def _recordings(src: Path) -> list[Path]:
    """The stems (SRC/NAME) of every NAME.txt with a video or a WAV beside it."""
    return sorted(
        p.with_suffix("")
        for p in src.iterdir()
        if p.suffix.lower() == ".txt"
        and (p.with_suffix(".wav").is_file() or _video_of(p.with_suffix("")) is not None)
    )


def _fail(exc: Exception) -> None:
    print(f"talkinghead corpus: error: {exc}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Align and capture every recording; exit 2 if any could not be used."""
    src, out = Path(args.source), Path(args.out)
    stems = _check_dirs(src, out)
    templates = load_templates(args.templates) if args.templates else None
    given = calibration(args.calibration, args.smooth)
    out.mkdir(parents=True, exist_ok=True)
    # First every recording's alignment and raw face measures ...
    ready: dict[Path, tuple[Alignment, FaceTrack | Capture]] = {}
    for stem in stems:
        try:
            wav, alignment, face = _measure(stem, out, args, templates)
        except (AlignError, CaptureError, UnicodeDecodeError) as exc:
            _fail(exc)
            continue
        if wav != out / f"{stem.name}.wav":
            shutil.copyfile(wav, out / f"{stem.name}.wav")
        ready[stem] = (alignment, face)
    # ... then each speaker's rest and range over all of their recordings.
    norms: dict[str, SpeakerNormalizer] = {}
    if templates is None:
        by_speaker: dict[str, list[FaceTrack]] = {}
        for stem, (_, face) in ready.items():
            if isinstance(face, FaceTrack):
                by_speaker.setdefault(speaker_of(stem), []).append(face)
        for speaker, tracks in by_speaker.items():
            norms[speaker] = given if given is not None else _fit_all(tracks)
    for stem, (alignment, face) in ready.items():
        _write(stem, out, alignment, face, norms)
    print(f"corpus {out}: {len(ready)} of {len(stems)} recordings")
    return 0 if len(ready) == len(stems) else 2


def _check_dirs(src: Path, out: Path) -> list[Path]:
    """The recordings' stems, once the source and the output directories are usable."""
    if not src.is_dir():
        raise AlignError(f"{src} is not a directory of NAME.txt + NAME.mp4 (+ NAME.wav)")
    if out.exists() and not out.is_dir():
        raise AlignError(f"--out {out} is a file; give a directory for the corpus")
    if out.resolve() == src.resolve():
        raise AlignError("--out must be another directory than the recordings")
    stems = _recordings(src)
    if not stems:
        raise AlignError(
            f"{src} holds no recordings; put NAME.txt beside NAME.mp4 (and NAME.wav) there"
        )
    return stems


def _measure(
    stem: Path, out: Path, args: argparse.Namespace, templates: TemplateSet | None
) -> tuple[Path, Alignment, FaceTrack | Capture]:
    """One recording's WAV, alignment and raw face measures (landmarks, or templates)."""
    video = _video_of(stem)
    if video is None:
        raise CaptureError(
            f"{stem.with_suffix('.txt')} has no video beside it ({', '.join(VIDEO_SUFFIXES)})"
        )
    wav = stem.with_suffix(".wav")
    if not wav.is_file():
        wav = sound_track(video, out / f"{stem.name}.wav")
    text = stem.with_suffix(".txt").read_text(encoding="utf-8")
    alignment = align_file(wav, text, args.lang)
    if templates is not None:
        face: FaceTrack | Capture = capture_video(
            video, templates, smoothing=args.smooth, tracker=MouthTracker(templates)
        )
    else:
        face = measure_video(video, smoothing=args.smooth)
        if not face.found.any():
            raise CaptureError(f"no face in any frame of {video}")
    return wav, alignment, face


def _write(
    stem: Path,
    out: Path,
    alignment: Alignment,
    face: FaceTrack | Capture,
    norms: dict[str, SpeakerNormalizer],
) -> None:
    """Write one recording's TextGrid and CSV into the corpus and print its line."""
    write_alignment(alignment, out / f"{stem.name}.TextGrid")
    for warning in alignment.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    words, conf = len(alignment.words), alignment.confidence
    if isinstance(face, FaceTrack):
        track = face.normalized(norms[speaker_of(stem)])
        track.to_csv(out / f"{stem.name}.csv")
        found = int(track.found.sum())
        faces = f"{found} of {track.raw.shape[0]} frames with a face"
        missing = describe_missing(track)
        if missing:
            print(f"warning: {stem.name}: {missing}", file=sys.stderr)
    else:
        face.to_csv(out / f"{stem.name}.csv")
        faces = f"{face.params.shape[0]} frames (match {float(face.scores.mean()):.3f})"
    print(f"{stem.name}: {words} words (confidence {conf:.2f}), {faces}")


def _fit_all(tracks: list[FaceTrack]) -> SpeakerNormalizer:
    """One normalizer over several recordings of one speaker."""
    import numpy as np

    joined = FaceTrack(
        np.concatenate([t.raw for t in tracks]),
        np.concatenate([t.confidence for t in tracks]),
        np.concatenate([t.angles for t in tracks]),
        tracks[0].fps,
        tracks[0].size,
    )
    return fit_speaker(joined)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``corpus`` subcommand."""
    p = sub.add_parser(
        "corpus",
        help="a training corpus from NAME.txt + NAME.mp4 (+ NAME.wav) recordings",
        description="Aligns each recording to its text (align) and captures the face's "
        "parameters from its front-view video (capture, face landmarks; --templates for the "
        "paper's template matching); writes NAME.TextGrid, NAME.csv and NAME.wav into the "
        "corpus directory, which train and evaluate read. Without NAME.wav the video's "
        "sound track is used.",
    )
    p.add_argument("source", help="directory of NAME.txt + NAME.mp4 (+ NAME.wav)")
    p.add_argument("--out", required=True, help="corpus directory to write")
    p.add_argument("--lang", default="cs", help="language / espeak-ng voice (default cs)")
    p.add_argument(
        "--calibration",
        help="the speaker's rest and range (capture --save-calibration JSON, or a video); "
        "default: learned over each speaker's recordings",
    )
    p.add_argument("--templates", help="capture by template matching with this template set")
    p.add_argument("--smooth", type=float, default=1.0, help="capture smoothing sigma (frames)")
    p.set_defaults(func=run)
