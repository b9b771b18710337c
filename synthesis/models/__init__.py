"""Articulatory models: an :class:`~synthesis.types.Utterance` in, a
:class:`~synthesis.types.Trajectory` of the four parameters out.

- :class:`CohenMassaro` — dominance-weighted coarticulation. ``cohen-massaro`` (the default)
  has parameters fitted to measured articulation, shipped as data with a model card
  (``synthesis/data/``); ``cohen-massaro-table`` is the hand table of
  :mod:`synthesis.models.cm_table`; ``fit`` fits one to any corpus.
- :class:`CartArticulator` — CART target selection (paper §5.1), trained on a corpus, backing
  off to a fitted Cohen–Massaro model where its data run out.
- :class:`MeanTargets` — the context-free baseline: mean target per phone, linear.
- :class:`~synthesis.models.acoustic.AcousticArticulator` — a text model corrected by the
  recording's acoustics where the voice is known; ``cohen-massaro-audio`` is the default so
  corrected, shipped as data beside it.

:func:`load_model` takes a name or the path of a model file written by :func:`save_model`.
Model files are JSON data (:mod:`synthesis.models.files`); pickle/joblib files are refused
unless ``trust=True``, because loading them can run code.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from synthesis.inputs import problem
from synthesis.models.base import ArticulatoryModel
from synthesis.models.cart import CartArticulator
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.files import (
    UntrustedModelError,
    acoustic_default,
    read_model_file,
    save_model,
)
from synthesis.models.mean_targets import MeanTargets

NAMED: dict[str, Callable[[], ArticulatoryModel]] = {
    "cohen-massaro": CohenMassaro.default,
    "cohen-massaro-table": CohenMassaro.table,
    "mean-targets": MeanTargets.default,
    "cohen-massaro-audio": acoustic_default,
}
"""Names :func:`load_model` accepts for ready-to-use models."""

MODEL_NAMES: tuple[str, ...] = tuple(NAMED)

TRAINABLE: dict[str, type] = {
    "cart": CartArticulator,
    "cohen-massaro": CohenMassaro,
    "mean-targets": MeanTargets,
}
"""Model kinds ``talkinghead train`` / ``evaluate`` can fit to a corpus."""

TRUST_HELP = (
    "also load pickle/joblib model files (older talkinghead versions wrote them). Loading a "
    "pickle can run any code its author put in it, so only use this for files you made or "
    "trust; model files are JSON data otherwise"
)
"""The ``--trust-model`` help text every command that loads a model file shows."""


def load_model(spec: str | Path | None = None, trust: bool = False) -> ArticulatoryModel:
    """A model by name (``None``: ``cohen-massaro``, the default; see :data:`NAMED`) or from a
    model file. Raises ``ValueError`` naming the spec; a pickle/joblib file raises
    :class:`UntrustedModelError` unless ``trust`` (nothing in it runs)."""
    name = "cohen-massaro" if spec is None else str(spec)
    if name in NAMED:
        return NAMED[name]()
    path = Path(name)
    why = problem(path)
    if why is not None and why != "does not exist":  # a FIFO, a directory: say so
        raise ValueError(f"model file {path} {why}")
    if why is not None:
        hint = (
            "; train one first: talkinghead train CORPUS --out MODEL.json"
            if name in TRAINABLE
            else ""
        )
        raise ValueError(
            f"model {name!r} is neither a model name ({', '.join(MODEL_NAMES)}) nor an "
            f"existing model file{hint}"
        )
    model: ArticulatoryModel = read_model_file(path, trust=trust)
    return model


__all__ = [
    "MODEL_NAMES",
    "NAMED",
    "TRAINABLE",
    "TRUST_HELP",
    "ArticulatoryModel",
    "CartArticulator",
    "CohenMassaro",
    "MeanTargets",
    "UntrustedModelError",
    "load_model",
    "save_model",
]
