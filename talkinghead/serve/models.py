"""The service's articulatory models, loaded once at warm-up, and espeak-ng's voices."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


class ModelRegistry:
    """The models a request may name (``"model"``): the shipped ones and ``serve --model``'s
    extra files, by name; ``None`` is the default (cohen-massaro)."""

    def __init__(self, extra: Mapping[str, str], trust: bool = False) -> None:
        """``extra``: name -> model file; ``trust`` lets a pickle/joblib file load (it can
        run code)."""
        self.extra = dict(extra)
        self.trust = trust
        self.names: tuple[str, ...] = ()
        self.languages: frozenset[str] = frozenset()
        self._models: dict[str | None, Any] = {}

    def load(self) -> None:
        """Load every model and initialize espeak-ng (one throwaway synthesis), so that the
        first request pays for neither."""
        from synthesis.frontend.espeak import EspeakBackend
        from synthesis.models import MODEL_NAMES, load_model
        from synthesis.pipeline import text_to_utterance

        for name in MODEL_NAMES:
            self._models[name] = load_model(name)
        for name, path in self.extra.items():
            self._models[name] = load_model(path, trust=self.trust)
        self._models[None] = self._models["cohen-massaro"]
        self.names = tuple(n for n in self._models if n is not None)
        self.languages = frozenset(EspeakBackend().supported_languages())
        self._models[None].trajectory(text_to_utterance("Ahoj.", "cs"), fps=100.0)

    def get(self, name: str | None) -> Any:
        """The loaded model ``name``; a name not loaded is passed on as it is (the producer
        then loads it, or says why it cannot)."""
        return self._models.get(name, name)
