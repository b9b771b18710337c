"""Generic CSV recordings: 2D/3D feature-point (marker) tracks, or parameter tracks, + labels.

The CSV has a header and one row a frame. The first column is ``t`` (seconds); then either

- marker coordinates named ``<marker>_x``, ``<marker>_y`` and optionally ``<marker>_z``
  (every marker with the same axes; empty or ``nan`` cells are missing values). These are
  reduced to the four parameters by the speaker's PCA (:mod:`synthesis.corpora.pca`) and then
  normalized; or
- the parameters themselves (``t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation``,
  the :meth:`Trajectory.to_csv` form), taken as already normalized.

The phones are in a label file beside it: same stem, ``.lab`` (``start end phone``) or
``.TextGrid``; a same-stem ``.wav`` becomes the audio. The speaker is the file stem up to its
first underscore.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from synthesis.corpora.base import Recording, fill_gaps, find_labels, speaker_of
from synthesis.corpora.labels import read_labels
from synthesis.types import PARAMETERS, Trajectory, Utterance

AXES = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class MarkerTrack:
    """Marker frames of one recording before PCA: ``frames`` (n, d), ``markers`` named."""

    name: str
    speaker: str
    utterance: Utterance
    times: NDArray[np.float64]
    frames: NDArray[np.float64]
    columns: tuple[str, ...]
    source: Path


def _read_csv(path: Path) -> tuple[list[str], NDArray[np.float64]]:
    try:
        with path.open(encoding="utf-8") as fh:
            header = [h.strip() for h in fh.readline().strip().split(",")]
        data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=np.float64, ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"CSV recording {path} cannot be read: {exc}") from None
    if not header or header[0] != "t":
        raise ValueError(
            f"CSV recording {path}: the first column must be 't' (seconds), got {header[:1]}"
        )
    if data.size == 0 or data.shape[1] != len(header):
        raise ValueError(
            f"CSV recording {path}: {len(header)} header columns but rows of "
            f"{data.shape[1] if data.size else 0} values"
        )
    return header, data


def _utterance(path: Path, labels: Path | None, alphabet: str) -> Utterance:
    from synthesis.frontend.audio import phone_energy, read_wav

    phones = read_labels(labels if labels is not None else find_labels(path), alphabet)
    wav = path.with_suffix(".wav")
    if wav.is_file():
        audio, rate = read_wav(wav)
        return Utterance(path.stem, "cs", phones, audio, rate, phone_energy(audio, phones, rate))
    return Utterance(path.stem, "cs", phones)


def load_csv(
    path: str | Path, labels: str | Path | None = None, alphabet: str = "auto"
) -> tuple[list[Recording | MarkerTrack], list[str]]:
    """A parameter recording (normalized) or a marker track (for PCA) from a CSV file."""
    p = Path(path)
    header, data = _read_csv(p)
    names = header[1:]
    lab = Path(labels) if labels is not None else None
    if set(PARAMETERS) <= set(names):
        cols = [names.index(n) + 1 for n in PARAMETERS]
        times, values, note = fill_gaps(data[:, 0], data[:, cols], f"CSV recording {p}")
        traj = Trajectory(times, values, PARAMETERS)
        utt = _utterance(p, lab, alphabet)
        return [Recording(p.stem, speaker_of(p), utt, traj, p, "normalized")], [
            note
        ] if note else []
    bad = [n for n in names if n.rsplit("_", 1)[-1] not in AXES or "_" not in n]
    if bad:
        raise ValueError(
            f"CSV recording {p}: columns {bad} are neither parameters ({', '.join(PARAMETERS)}) "
            f"nor marker coordinates named <marker>_x, <marker>_y, <marker>_z"
        )
    markers: dict[str, set[str]] = {}
    for n in names:
        marker, axis = n.rsplit("_", 1)
        markers.setdefault(marker, set()).add(axis)
    axes = {frozenset(a) for a in markers.values()}
    if len(axes) != 1 or not {"x", "y"} <= next(iter(axes)):
        raise ValueError(
            f"CSV recording {p}: every marker needs the same axes, at least x and y; got "
            f"{ {m: sorted(a) for m, a in markers.items()} }"
        )
    times, frames, note = fill_gaps(data[:, 0], data[:, 1:], f"CSV recording {p}")
    track = MarkerTrack(
        p.stem, speaker_of(p), _utterance(p, lab, alphabet), times, frames, tuple(names), p
    )
    return [track], [note] if note else []


def tracks_to_recordings(
    tracks: list[MarkerTrack],
) -> tuple[list[Recording], dict[str, object], list[str]]:
    """PCA per speaker: raw-parameter recordings, each speaker's basis, and notes."""
    from synthesis.corpora.pca import fit_marker_basis

    by_speaker: dict[str, list[MarkerTrack]] = {}
    for t in tracks:
        by_speaker.setdefault(t.speaker, []).append(t)
    out: list[Recording] = []
    bases: dict[str, object] = {}
    notes: list[str] = []
    for speaker, group in by_speaker.items():
        columns = group[0].columns
        if any(t.columns != columns for t in group):
            raise ValueError(
                f"speaker {speaker}: marker CSV files name different columns; one PCA needs "
                f"the same markers in every recording"
            )
        basis, basis_notes = fit_marker_basis(
            [(t.times, t.frames, t.utterance.phones) for t in group], columns
        )
        bases[speaker] = basis
        notes += [f"speaker {speaker}: {n}" for n in basis_notes]
        for t in group:
            traj = Trajectory(t.times, basis.transform(t.frames), PARAMETERS)
            out.append(Recording(t.name, t.speaker, t.utterance, traj, t.source, "pca"))
    return out, bases, notes
