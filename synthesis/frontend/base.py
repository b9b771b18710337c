"""The front-end backend interface: text (or a label file) in, an :class:`Utterance` out."""

from __future__ import annotations

import abc

from synthesis.types import Utterance


class FrontendError(ValueError):
    """Input the front end cannot turn into phones; the message names the input and the fix."""


class NothingToSay(FrontendError):
    """Text in which the front end finds no phone to speak (``"!!!"``, emoji, digits the
    voice has no words for): a piece of a longer text that can be skipped."""


class Backend(abc.ABC):
    """A TTS front end that yields timed phones (and audio, where it synthesizes).

    Subclasses set :attr:`name` and implement the three methods. Constructors take no required
    arguments, so the registry can build any backend by name.
    """

    name: str = ""

    @classmethod
    @abc.abstractmethod
    def is_available(cls) -> bool:
        """True when everything the backend needs (libraries, data) is present."""

    @abc.abstractmethod
    def supported_languages(self) -> tuple[str, ...]:
        """Language codes this backend accepts, e.g. ``("cs",)``."""

    @abc.abstractmethod
    def utterance(self, text: str, language: str = "cs") -> Utterance:
        """Turn ``text`` (for label backends: a file path) into a timed :class:`Utterance`.

        Raises :class:`FrontendError` for input it cannot speak, naming the input and the fix.
        """

    def check_language(self, language: str) -> None:
        """Raise :class:`FrontendError` unless ``language`` is supported."""
        langs = self.supported_languages()
        if language not in langs:
            shown = ", ".join(langs[:30]) + (" ..." if len(langs) > 30 else "")
            raise FrontendError(
                f"unknown language {language!r} for the {self.name} front end; use one of: {shown}"
            )
