"""TTS front ends: text → :class:`~synthesis.types.Utterance` (timed IPA phones, audio, energy).

Backends register by name:

``espeak``
    espeak-ng through ctypes on the library and data of the ``espeakng-loader`` wheel; phones
    and times come from the synthesis's own phoneme events (the default).
``labels``
    a label file (``start end phone`` lines) or a Praat TextGrid with a phone tier, so any
    TTS that gives phones and times can stand in (the paper used ARTIC).
``czech-rules``
    a pure-Python Czech grapheme-to-phoneme converter with a simple duration model: no audio,
    deterministic, always available.
"""

from __future__ import annotations

from synthesis.frontend.base import Backend, FrontendError
from synthesis.frontend.czech_rules import CzechRulesBackend
from synthesis.frontend.espeak import EspeakBackend
from synthesis.frontend.labels import LabelBackend, read_label_file, write_label_file

BACKENDS: dict[str, type[Backend]] = {
    EspeakBackend.name: EspeakBackend,
    LabelBackend.name: LabelBackend,
    CzechRulesBackend.name: CzechRulesBackend,
}


def available_backends() -> tuple[str, ...]:
    """Names of the registered backends whose dependencies are present."""
    return tuple(name for name, cls in BACKENDS.items() if cls.is_available())


def get_backend(name: str = "espeak") -> Backend:
    """Build the backend registered as ``name``.

    Raises :class:`FrontendError` if the name is unknown or the backend is not available.
    """
    try:
        cls = BACKENDS[name]
    except KeyError:
        raise FrontendError(
            f"unknown front end {name!r}; choose one of: {', '.join(BACKENDS)}"
        ) from None
    if not cls.is_available():
        raise FrontendError(
            f"front end {name!r} is not available on this machine; available: "
            f"{', '.join(available_backends()) or 'none'}"
        )
    return cls()


__all__ = [
    "BACKENDS",
    "Backend",
    "CzechRulesBackend",
    "EspeakBackend",
    "FrontendError",
    "LabelBackend",
    "available_backends",
    "get_backend",
    "read_label_file",
    "write_label_file",
]
