"""The synthesis pipeline in two calls: text → utterance → trajectory."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from synthesis.edges import pad_edges, settle_edges
from synthesis.frontend import get_backend
from synthesis.types import Trajectory, Utterance

if TYPE_CHECKING:
    from synthesis.models.base import ArticulatoryModel


def text_to_utterance(text: str, language: str = "cs", backend: str = "espeak") -> Utterance:
    """Timed phones (and audio, for synthesizing backends) for ``text``.

    ``backend`` names a front end of :mod:`synthesis.frontend` (``espeak``, ``czech-rules``,
    or ``labels``, where ``text`` is the label file's path).
    """
    return get_backend(backend).utterance(text, language)


def spoken(
    text: str, language: str = "cs", backend: str = "espeak", *, audio: bool = True
) -> Utterance:
    """The utterance for ``text`` as it is played: a synthesizing front end's sentence gets
    silence at its edges (:func:`synthesis.edges.pad_edges`); a label file's phones keep their
    times, which belong to its own audio. ``audio=False`` drops the audio first, so a long
    text's samples are never copied for the padding (e.g. when only the phones are wanted)."""
    utterance = text_to_utterance(text, language, backend)
    if not audio:
        utterance = dataclasses.replace(utterance, audio=None)
    return utterance if backend == "labels" else pad_edges(utterance)


def articulate(model: ArticulatoryModel, utterance: Utterance, fps: float = 25.0) -> Trajectory:
    """``model``'s trajectory for ``utterance``, at rest at its first and last instant
    (:func:`synthesis.edges.settle_edges`)."""
    return settle_edges(model.trajectory(utterance, fps=fps), utterance)


def text_to_trajectory(
    text: str,
    language: str = "cs",
    model: str | None = None,
    fps: float = 25.0,
    backend: str = "espeak",
    trust_model: bool = False,
) -> tuple[Utterance, Trajectory]:
    """The utterance for ``text`` and the articulatory trajectory that ``model`` gives it,
    as played (:func:`spoken`, :func:`articulate`).

    ``model`` is a model name or path for :func:`synthesis.models.load_model`; ``None`` is the
    default Cohen–Massaro model (fitted to measured articulation). ``trust_model`` lets a
    pickle/joblib model file load, which can run code (model files are JSON otherwise).
    """
    from synthesis.models import load_model

    articulator = load_model(model, trust=trust_model)
    utterance = spoken(text, language, backend)
    return utterance, articulate(articulator, utterance, fps)
