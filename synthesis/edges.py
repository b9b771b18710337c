"""A spoken sentence starts and ends at rest: silence at its edges, and the lips settled there.

espeak-ng puts about 10 ms of silence before a sentence's first phone and a few ms after its
last. Played on their own, one sentence after another, sentences then follow each other with
under 20 ms between them (espeak's own pause between two sentences of one text is about
0.3 s), and the articulation starts and ends wherever the first and last phones put the lips:
with the fitted default model the mouth is 0.3 open in the first frame of "Dobrý den", teeth
showing, where the head was at rest a moment before.

Two pure steps fix both, for any articulatory model:

- :func:`pad_edges` gives a synthesized sentence at least :data:`EDGE_PAUSE_S` of silence
  before its first and after its last phone (pause phones extended or added, silent samples
  added to the audio), so that consecutive sentences are about 0.3 s apart, as in espeak's
  own reading, and the lips have time to leave rest before the first sound;
- :func:`settle_edges` brings the four articulatory parameters to rest (0, lips closed and
  relaxed, jaw closed) at the sentence's first and last instant, with a raised-cosine weight
  across its leading and trailing pause: 0 at the edge, 1 (the model's own value) from the
  first phone on. The weight's slope is zero at both ends, so nothing jumps.

Phones whose times come from elsewhere (a label file beside its own WAV) are not padded, since
that would move them off their audio; they are only settled, within the pauses they have.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from synthesis.types import PARAMETERS, PAUSE, Phone, Trajectory, Utterance

EDGE_PAUSE_S = 0.15
"""Least silence before the first and after the last phone of a synthesized sentence (s).
Two sentences in a row are then about 0.3 s apart, espeak-ng's own sentence pause in Czech."""


def _speech_span(phones: tuple[Phone, ...]) -> tuple[float, float] | None:
    """Start of the first and end of the last phone that is not a pause (None: all pause)."""
    speech = [p for p in phones if p.symbol != PAUSE]
    if not speech:
        return None
    return speech[0].start, speech[-1].end


def pad_edges(
    utterance: Utterance, lead: float = EDGE_PAUSE_S, trail: float = EDGE_PAUSE_S
) -> Utterance:
    """``utterance`` with at least ``lead`` s of pause before its first speech phone and
    ``trail`` s after its last (in whole audio samples; extended edge pauses keep their
    energy, added ones have 0). Raises ``ValueError`` for a negative or non-finite length."""
    for name, value in (("lead", lead), ("trail", trail)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value!r}")
    phones = utterance.phones
    span = _speech_span(phones)
    if span is None:
        return utterance
    sr = utterance.sample_rate
    n_lead = max(0, math.ceil((lead - span[0]) * sr - 1e-6))
    n_trail = max(0, math.ceil((trail - (utterance.duration - span[1])) * sr - 1e-6))
    if n_lead == 0 and n_trail == 0:
        return utterance
    moved, energy = _padded_phones(phones, utterance.energy, n_lead, n_trail, sr)
    audio = utterance.audio
    if audio is not None:
        audio = np.concatenate([np.zeros(n_lead, np.float32), audio, np.zeros(n_trail, np.float32)])
    return dataclasses.replace(
        utterance,
        phones=tuple(moved),
        audio=audio,
        energy=None if energy is None else np.asarray(energy, dtype=np.float64),
    )


def _padded_phones(
    phones: tuple[Phone, ...],
    energies: NDArray[np.float64] | None,
    n_lead: int,
    n_trail: int,
    sr: int,
) -> tuple[list[Phone], list[float] | None]:
    """The phones shifted by ``n_lead`` samples, the edge pauses extended (or added, with
    energy 0) by ``n_lead`` and ``n_trail`` samples, and the energies to match."""
    shift = n_lead / sr
    moved = [Phone(p.symbol, p.start + shift, p.end + shift) for p in phones]
    energy = None if energies is None else list(energies)
    if n_lead:
        if moved[0].symbol == PAUSE:
            moved[0] = Phone(PAUSE, 0.0, moved[0].end)
        else:
            moved.insert(0, Phone(PAUSE, 0.0, shift))
            if energy is not None:
                energy.insert(0, 0.0)
    if n_trail:
        end = moved[-1].end + n_trail / sr
        if moved[-1].symbol == PAUSE:
            moved[-1] = Phone(PAUSE, moved[-1].start, end)
        else:
            moved.append(Phone(PAUSE, moved[-1].end, end))
            if energy is not None:
                energy.append(0.0)
    return moved, energy


def edge_weights(times: NDArray[np.float64], utterance: Utterance) -> NDArray[np.float64]:
    """The settling weight (m,) at ``times`` (m,) s: 0 at the utterance's first and last
    instant, rising as a raised cosine across the leading pause to 1 at the first speech
    phone, 1 through the speech, falling across the trailing pause to 0 at the end."""
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"times must have shape (m,), got {t.shape}")
    w = np.ones_like(t)
    span = _speech_span(utterance.phones)
    if span is None:
        return np.zeros_like(t)
    start, stop, end = span[0], span[1], utterance.duration
    if start > 0:
        x = np.clip(t / start, 0.0, 1.0)
        w = np.minimum(w, 0.5 - 0.5 * np.cos(np.pi * x))
    if end > stop:
        x = np.clip((end - t) / (end - stop), 0.0, 1.0)
        w = np.minimum(w, 0.5 - 0.5 * np.cos(np.pi * x))
    return w


def settle_edges(trajectory: Trajectory, utterance: Utterance) -> Trajectory:
    """``trajectory`` with its articulatory parameters (those of :data:`PARAMETERS` it has)
    weighed toward rest (0) by :func:`edge_weights`; other columns unchanged."""
    w = edge_weights(trajectory.times, utterance)
    values = trajectory.values.copy()
    for j, name in enumerate(trajectory.names):
        if name in PARAMETERS:
            values[:, j] = values[:, j] * w + 0.0  # + 0.0: no -0 at the edges
    return Trajectory(trajectory.times, values, trajectory.names)
