"""Words of the text and the synthetic phones that speak them.

espeak-ng's word events say where each spoken word starts in the text and which phoneme
events follow it. Two things need care: a number is several spoken words from one token
(``123``), and espeak-ng joins some short words into the one before (English ``on the`` is one
word event). Tokens that got no event of their own share their group's phones in proportion
to the phone counts of espeak-ng's own transcription of each token.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from synthesis.types import PAUSE, Phone

_TOKEN = re.compile(r"[^\W_]+(?:['’][^\W_]+)*")


@dataclass(frozen=True)
class TextWord:
    """A word of the text: as written, its character span, and the synthetic phones that
    speak it (indices into the phone list, ``first`` to ``last`` inclusive)."""

    text: str
    char_start: int
    first: int
    last: int


def tokens(text: str) -> list[tuple[int, int, str]]:
    """The words of ``text``: (start, end, word) for each run of letters and digits."""
    return [(m.start(), m.end(), m.group()) for m in _TOKEN.finditer(text)]


def _split(phones: list[int], counts: Sequence[int]) -> list[list[int]]:
    """Split ``phones`` into len(counts) consecutive runs in proportion to ``counts``."""
    total = max(sum(counts), 1)
    out: list[list[int]] = []
    pos = 0
    acc = 0
    for i, c in enumerate(counts):
        acc += c
        end = len(phones) if i == len(counts) - 1 else round(acc / total * len(phones))
        end = max(end, min(pos + 1, len(phones)))  # every token gets a phone while any remain
        out.append(phones[pos:end])
        pos = end
    return out


def text_words(
    text: str,
    phones: Sequence[Phone],
    event_phone: Sequence[int],
    word_events: Sequence[tuple[int, int, int]],
    phone_count: Callable[[str], int],
) -> list[TextWord]:
    """Assign the synthetic ``phones`` to the words of ``text``.

    ``event_phone`` maps each phoneme event to its phone (-1 for none), ``word_events`` are
    (event index, character offset, length) from the synthesis, ``phone_count`` gives the
    number of phones espeak-ng transcribes for one token. Words that end up with no phone
    are left out.
    """
    toks = tokens(text)
    if not toks:
        return []
    n_events = len(event_phone)
    # Each token's first word event (several for a number: the first counts).
    token_event: dict[int, int] = {}
    for event, pos, _length in word_events:
        k = next((i for i, (a, b, _) in enumerate(toks) if a <= pos < b), None)
        if k is None:
            k = next((i for i, (a, _, _) in enumerate(toks) if a >= pos), None)
        if k is not None and k not in token_event:
            token_event[k] = event
    if 0 not in token_event:
        token_event[0] = 0
    starts = sorted(token_event.items())
    groups: list[tuple[list[int], list[int]]] = []  # (token indices, phone indices)
    for g, (tok, event) in enumerate(starts):
        next_tok, next_event = starts[g + 1] if g + 1 < len(starts) else (len(toks), n_events)
        members = list(range(tok, next_tok))
        speech = sorted(
            {
                event_phone[e]
                for e in range(event, max(next_event, event))
                if event_phone[e] >= 0 and phones[event_phone[e]].symbol != PAUSE
            }
        )
        groups.append((members, speech))
    out: list[TextWord] = []
    for members, speech in groups:
        if not speech:
            continue
        parts = (
            [speech]
            if len(members) == 1
            else _split(speech, [max(phone_count(toks[m][2]), 1) for m in members])
        )
        for m, part in zip(members, parts, strict=True):
            if part:
                out.append(TextWord(toks[m][2], toks[m][0], part[0], part[-1]))
    return out
