"""Checks on input text shared by the front ends: empty text, unspeakable symbols, length."""

from __future__ import annotations

import logging
import unicodedata

from synthesis.frontend.base import FrontendError, NothingToSay

log = logging.getLogger(__name__)

MAX_TEXT_CHARS = 100_000
"""Longest text accepted in one call (about 100 minutes of speech); split longer texts."""

# Unicode categories that no TTS voice reads aloud: other symbols (emoji, dingbats), format
# characters (zero-width joiners of emoji sequences), private use, surrogates, unassigned.
_UNSPEAKABLE_CATEGORIES = frozenset({"So", "Sk", "Cf", "Co", "Cs", "Cn"})
# Variation selectors and emoji modifiers are combining marks that only make sense on emoji.
_EMOJI_MARKS = frozenset(range(0xFE00, 0xFE10)) | frozenset(range(0x1F3FB, 0x1F400))


def _unspeakable(ch: str) -> bool:
    return unicodedata.category(ch) in _UNSPEAKABLE_CATEGORIES or ord(ch) in _EMOJI_MARKS


def clean_text(text: str) -> str:
    """Return ``text`` ready for a TTS, or raise :class:`FrontendError`.

    Emoji and other unspeakable symbols are removed with a warning that lists them; text
    that is empty, or has no letter or digit left, is an error.
    """
    if not isinstance(text, str):
        raise FrontendError(f"text must be a string, got {type(text).__name__}")
    if not text.strip():
        raise FrontendError(
            "text is empty or only whitespace; give something to say, e.g. 'Dobrý den'"
        )
    if len(text) > MAX_TEXT_CHARS:
        raise FrontendError(
            f"text has {len(text)} characters, more than the limit of {MAX_TEXT_CHARS}; "
            "split it into several calls"
        )
    removed = sorted({ch for ch in text if _unspeakable(ch)})
    if removed:
        log.warning(
            "skipping %d unspeakable character(s): %s",
            len(removed),
            " ".join(f"{ch!r} (U+{ord(ch):04X})" for ch in removed),
        )
        text = "".join(" " if _unspeakable(ch) else ch for ch in text)
    if not any(ch.isalnum() for ch in text):
        raise NothingToSay(
            "text has nothing speakable (no letters or digits"
            + (", emoji are skipped" if removed else "")
            + "); give words to say"
        )
    return text
