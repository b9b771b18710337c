"""The synthesis producer: long sentences cut into bounded pieces, pieces with nothing to say
skipped, at most ``lookahead`` sentences ahead of the playhead (memory flat in text length),
and stop() for barge-in. Real espeak-ng and the default model; the playback clock is a
plain variable the test moves (``Clock``), so "how far ahead" is exact."""

from __future__ import annotations

import itertools
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synthesis.timeline import Timeline
from talkinghead.stages.producer import SynthesisProducer, chunks, iter_sentences, split_sentences

WORDS = st.text(alphabet="abcdeěščřžýáíé,;:", min_size=1, max_size=60)


@settings(max_examples=200, deadline=None)
@given(st.lists(WORDS, min_size=1, max_size=80), st.integers(min_value=5, max_value=200))
def test_chunks_are_bounded_and_lose_no_word(words: list[str], limit: int) -> None:
    sentence = " ".join(words)
    pieces = list(chunks(sentence, limit))
    assert all(0 < len(p) <= limit for p in pieces)
    # Cutting only happens at spaces or inside words longer than the limit.
    assert "".join("".join(pieces).split()) == "".join(sentence.split())


def test_sentences_are_split_lazily_as_before() -> None:
    text = "  Ahoj. ... Jak se máš?\n\nDobře!  Nashledanou"
    assert list(iter_sentences(text)) == split_sentences(text)
    assert split_sentences(text) == ["Ahoj.", "...", "Jak se máš?", "Dobře!", "Nashledanou"]


class Clock:
    """The playback clock, moved by the test."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _wait(predicate: object, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:  # type: ignore[operator]
        time.sleep(0.01)


def test_stays_at_most_lookahead_sentences_ahead_of_the_playhead() -> None:
    text = " ".join(f"Věta číslo {i}." for i in range(1, 21))
    clock = Clock()
    timeline = Timeline()
    producer = SynthesisProducer(timeline, text=text, clock=clock, lookahead=3)
    producer.start()
    _wait(lambda: len(timeline) == 3)
    time.sleep(0.5)  # time enough for more, were it not bounded
    assert len(timeline) == 3  # not playing yet: the queue is full
    producer.playing(0.0)
    time.sleep(0.3)
    assert len(timeline) == 3  # the playhead is at 0: all three still ahead
    first_end = timeline.segments[0].end
    clock.now = first_end + 0.01  # the first sentence has played
    _wait(lambda: len(timeline) == 4)
    time.sleep(0.3)
    assert len(timeline) == 4
    deadline = time.monotonic() + 120.0
    while not timeline.closed and time.monotonic() < deadline:
        clock.now = timeline.end + 0.01  # play everything there is: the rest may come
        time.sleep(0.02)
    assert len(timeline) == 20 and timeline.error is None
    assert producer.most_ahead == 3
    # sentences placed after the playhead jumped start where it was, never in the past
    assert all(b.start >= a.end for a, b in itertools.pairwise(timeline.segments))


@pytest.mark.parametrize(
    ("middle", "skipped"),
    [
        ("... 😀🎉.", 2),  # no letter or digit
        ("١٢٣.", 1),  # digits the cs voice reads as nothing (espeak-ng's NothingToSay)
    ],
)
def test_pieces_with_nothing_to_say_are_skipped_not_fatal(middle: str, skipped: int) -> None:
    timeline = Timeline()
    producer = SynthesisProducer(timeline, text=f"Ahoj. {middle} Nazdar.", lookahead=10)
    producer.start()
    producer.join(60.0)
    assert timeline.closed and timeline.error is None
    assert [s.utterance.text for s in timeline.segments if s.utterance] == ["Ahoj.", "Nazdar."]
    assert producer.skipped == skipped


def test_stop_ends_it_early_and_closes_the_timeline() -> None:
    clock = Clock()
    timeline = Timeline()
    producer = SynthesisProducer(timeline, text="Jedna. Dvě. Tři. Čtyři.", clock=clock)
    producer.start()
    _wait(lambda: len(timeline) == 3)
    producer.stop()
    producer.join(10.0)
    assert timeline.closed and timeline.error is None and len(timeline) == 3


def test_sentences_are_apart_and_the_lips_rest_between_them() -> None:
    """Each sentence is synthesized on its own; played back to back they would be under
    20 ms apart (espeak-ng pads a sentence by ~10 ms before and a few after). With the edge
    silence of synthesis.edges the last sound of one and the first of the next are at least
    2 * EDGE_PAUSE_S apart, and where they meet all four parameters are at rest (0)."""
    import numpy as np

    from synthesis.edges import EDGE_PAUSE_S
    from synthesis.types import PARAMETERS, PAUSE

    timeline = Timeline()
    producer = SynthesisProducer(timeline, text="Máma mele maso. Pepa peče.", lookahead=10)
    producer.start()
    producer.join(60.0)
    first, second = timeline.segments
    assert first.utterance is not None and second.utterance is not None
    last_sound = first.start + max(p.end for p in first.utterance.phones if p.symbol != PAUSE)
    next_sound = second.start + min(p.start for p in second.utterance.phones if p.symbol != PAUSE)
    assert next_sound - last_sound >= 2 * EDGE_PAUSE_S - 1e-6
    at_seam = timeline.at(second.start)
    cols = [timeline.names.index(p) for p in PARAMETERS]
    np.testing.assert_allclose(at_seam[cols], 0.0, atol=1e-9)
