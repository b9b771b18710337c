"""The synthesis pipeline in two calls: text → utterance → trajectory."""

from __future__ import annotations

from synthesis.frontend import get_backend
from synthesis.types import Trajectory, Utterance


def text_to_utterance(text: str, language: str = "cs", backend: str = "espeak") -> Utterance:
    """Timed phones (and audio, for synthesizing backends) for ``text``.

    ``backend`` names a front end of :mod:`synthesis.frontend` (``espeak``, ``czech-rules``,
    or ``labels``, where ``text`` is the label file's path).
    """
    return get_backend(backend).utterance(text, language)


def text_to_trajectory(
    text: str,
    language: str = "cs",
    model: str | None = None,
    fps: float = 25.0,
    backend: str = "espeak",
    trust_model: bool = False,
) -> tuple[Utterance, Trajectory]:
    """The utterance for ``text`` and the articulatory trajectory that ``model`` gives it.

    ``model`` is a model name or path for :func:`synthesis.models.load_model`; ``None`` is the
    default Cohen–Massaro model (fitted to measured articulation). ``trust_model`` lets a
    pickle/joblib model file load, which can run code (model files are JSON otherwise).
    """
    from synthesis.models import load_model

    articulator = load_model(model, trust=trust_model)
    utterance = text_to_utterance(text, language, backend)
    return utterance, articulator.trajectory(utterance, fps=fps)
