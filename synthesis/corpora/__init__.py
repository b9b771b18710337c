"""Articulatory corpora: recordings of timed phones with measured parameter trajectories.

**CORPUS on the command line** (``talkinghead train CORPUS``, ``talkinghead evaluate CORPUS``)
is one of:

- a **recording file**, its format taken from the extension (or ``--format``):

  ================  ========================================================================
  ``.mat``          Haskins/HPRC MVIEW (sensors, audio, ARPAbet phones in one file)
  ``.txy``          Wisconsin XRMB pellets; phones in the same-stem ``.lab``/``.TextGrid``
  ``.ema``          MOCHA-TIMIT EMA (EST binary or ASCII, or a headerless ASCII table);
                    phones in the same-stem ``.lab``, audio in the same-stem ``.wav``
  ``.csv``          generic marker tracks (``t,<m>_x,<m>_y[,<m>_z]...``, reduced by PCA) or
                    parameter tracks (``t,lip_opening,...``); phones in ``.lab``/``.TextGrid``;
                    or a vowel-midpoint table (``Subj,FName,PreLab,Label,NexLab,Dur,ULx..``,
                    told by its header; :mod:`synthesis.corpora.midpoints`)
  ================  ========================================================================

- a **directory**: every recording file in it and its subdirectories with one of those
  extensions (label, audio and other files are picked up as companions), sorted by path;
- ``synthetic:N`` or ``synthetic:N:SEED``: N generated utterances with the known context
  rule of :mod:`synthesis.corpora.synthetic`.

Several CORPUS arguments load as one corpus (``train A B``): a speaker whose recordings lie in
two folders is normalized once, over all of them.

Labels may be IPA or ARPAbet/TIMIT (detected, or forced with ``alphabet``). Every speaker
(file stem up to the first underscore) is normalized on their own
(:mod:`synthesis.corpora.normalize`); marker tracks go through the speaker's PCA first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from synthesis.corpora.base import Corpus, Recording
from synthesis.corpora.haskins import load_haskins
from synthesis.corpora.markers import MarkerTrack, load_csv, tracks_to_recordings
from synthesis.corpora.midpoints import TokenSet, VowelToken, is_midpoint_table, load_midpoints
from synthesis.corpora.mocha import load_mocha
from synthesis.corpora.normalize import SpeakerNormalization, normalize_speakers
from synthesis.corpora.synthetic import synthetic_corpus
from synthesis.corpora.xrmb import load_xrmb
from synthesis.inputs import problem

FORMATS: dict[str, tuple[str, Callable[..., tuple[list[Any], list[str]]]]] = {
    "haskins": (".mat", load_haskins),
    "xrmb": (".txy", load_xrmb),
    "mocha": (".ema", load_mocha),
    "csv": (".csv", load_csv),
}
"""Format name -> (file extension, loader)."""


def _format_of(path: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"unknown corpus format {fmt!r}; use one of {', '.join(FORMATS)}")
        return fmt
    for name, (ext, _) in FORMATS.items():
        if path.suffix.lower() == ext:
            return name
    raise ValueError(
        f"cannot tell the corpus format of {path} from its extension; use "
        f"{', '.join(e for e, _ in FORMATS.values())} or --format {{{','.join(FORMATS)}}}"
    )


def recording_files(root: Path, fmt: str | None = None) -> list[Path]:
    """The recording files a directory CORPUS holds (companions such as .lab left out)."""
    exts = {FORMATS[fmt][0]} if fmt else {e for e, _ in FORMATS.values()}
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in exts)


def _files(spec: str | Path, fmt: str | None) -> list[Path]:
    path = Path(spec)
    if path.is_dir():
        files = recording_files(path, fmt)
        if not files:
            raise ValueError(
                f"corpus directory {path} holds no recording files "
                f"({', '.join(e for e, _ in FORMATS.values())})"
            )
        return files
    if path.is_file():
        return [path]
    why = problem(path) or "cannot be read"  # a FIFO or a device is not a recording file
    raise ValueError(f"corpus {path} {why}; give a recording file or a directory")


def load_corpus(
    spec: str | Path | Sequence[str | Path], fmt: str | None = None, alphabet: str = "auto"
) -> Corpus:
    """Load CORPUS (see the module docstring), or several, into one normalized corpus."""
    specs = [spec] if isinstance(spec, str | Path) else list(spec)
    if not specs:
        raise ValueError("no corpus given")
    synthetic = [s for s in specs if str(s).startswith("synthetic:")]
    if synthetic:
        if len(specs) > 1:
            raise ValueError("a synthetic:N corpus cannot be combined with other corpora")
        return _synthetic(str(synthetic[0]))
    files = [f for s in specs for f in _files(s, fmt)]
    items: list[Recording | MarkerTrack | TokenSet] = []
    notes: list[str] = []
    for f in dict.fromkeys(files):  # a file named twice loads once
        if f.suffix.lower() == ".csv" and fmt in (None, "csv") and is_midpoint_table(f):
            loaded: list[Any]
            loaded, file_notes = load_midpoints(f, alphabet=alphabet)
        else:
            loaded, file_notes = FORMATS[_format_of(f, fmt)][1](f, alphabet=alphabet)
        items += loaded
        notes += file_notes
    tracks = [i for i in items if isinstance(i, MarkerTrack)]
    ready = [i for i in items if isinstance(i, Recording) and i.raw_units == "normalized"]
    raw = [i for i in items if isinstance(i, Recording) and i.raw_units != "normalized"]
    token_sets = tuple(i for i in items if isinstance(i, TokenSet))
    normalization: dict[str, object] = {}
    if tracks:
        from_pca, bases, pca_notes = tracks_to_recordings(tracks)
        raw += from_pca
        notes += pca_notes
        normalization.update({f"{s}:pca": b for s, b in bases.items()})
    normalized, norms, norm_notes = normalize_speakers(raw) if raw else ([], {}, [])
    normalization.update(norms)
    ordered = sorted(ready + normalized, key=lambda r: str(r.source or r.name))
    return Corpus(tuple(ordered), normalization, tuple(notes + norm_notes), token_sets)


def _synthetic(text: str) -> Corpus:
    parts = text.split(":")
    try:
        n = int(parts[1])
        seed = int(parts[2]) if len(parts) > 2 else 0
    except (IndexError, ValueError):
        raise ValueError(f"corpus {text!r}: write synthetic:N or synthetic:N:SEED") from None
    return synthetic_corpus(n, seed)


__all__ = [
    "FORMATS",
    "Corpus",
    "Recording",
    "SpeakerNormalization",
    "TokenSet",
    "VowelToken",
    "load_corpus",
    "recording_files",
    "synthetic_corpus",
]
