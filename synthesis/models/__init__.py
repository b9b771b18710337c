"""Articulatory models: an :class:`~synthesis.types.Utterance` in, a
:class:`~synthesis.types.Trajectory` of the four parameters out.

- :class:`CohenMassaro` — dominance-weighted coarticulation; the default, with the documented
  table of :mod:`synthesis.models.cm_table`; trainable (least-squares targets).
- :class:`CartArticulator` — CART target selection (paper §5.1), trained on a corpus.
- :class:`MeanTargets` — the context-free baseline: mean target per phone, linear.

:func:`load_model` takes a name or the path of a model saved with :func:`save_model`
(joblib; load only files you trust, joblib files are pickles).
"""

from __future__ import annotations

from pathlib import Path

from synthesis.models.base import ArticulatoryModel
from synthesis.models.cart import CartArticulator
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.mean_targets import MeanTargets

MODEL_NAMES: tuple[str, ...] = ("cohen-massaro", "mean-targets")
"""Names :func:`load_model` accepts for ready-to-use (untrained) models."""

TRAINABLE: dict[str, type] = {
    "cart": CartArticulator,
    "cohen-massaro": CohenMassaro,
    "mean-targets": MeanTargets,
}
"""Model kinds ``talkinghead train`` / ``evaluate`` can fit to a corpus."""

_MODEL_TYPES = (CartArticulator, CohenMassaro, MeanTargets)


def load_model(spec: str | Path | None = None) -> ArticulatoryModel:
    """A model by name (``None`` or ``"cohen-massaro"``: the default; ``"mean-targets"``) or
    from a joblib file saved by :func:`save_model`. Raises ``ValueError`` naming the spec."""
    if spec is None or str(spec) == "cohen-massaro":
        return CohenMassaro.default()
    if str(spec) == "mean-targets":
        return MeanTargets.default()
    path = Path(spec)
    if not path.is_file():
        hint = (
            "; train one first: talkinghead train CORPUS --out MODEL.joblib"
            if str(spec) in TRAINABLE
            else ""
        )
        raise ValueError(
            f"model {str(spec)!r} is neither a model name ({', '.join(MODEL_NAMES)}) nor an "
            f"existing model file{hint}"
        )
    import joblib

    try:
        model = joblib.load(path)
    except Exception as exc:  # joblib/pickle raise many types for a foreign file
        raise ValueError(
            f"model file {path} cannot be loaded ({type(exc).__name__}: {exc}); it must be "
            f"written by talkinghead train"
        ) from None
    if not isinstance(model, _MODEL_TYPES):
        raise ValueError(
            f"model file {path} holds a {type(model).__name__}, not an articulatory model"
        )
    return model


def save_model(model: ArticulatoryModel, path: str | Path) -> None:
    """Persist a fitted model with joblib."""
    import joblib

    if not isinstance(model, _MODEL_TYPES):
        raise ValueError(f"cannot save a {type(model).__name__}; not an articulatory model")
    joblib.dump(model, Path(path))


__all__ = [
    "MODEL_NAMES",
    "TRAINABLE",
    "ArticulatoryModel",
    "CartArticulator",
    "CohenMassaro",
    "MeanTargets",
    "load_model",
    "save_model",
]
