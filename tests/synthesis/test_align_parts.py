"""The aligner's parts on hand-made inputs whose answers are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.align import dtw, hmm
from synthesis.align.features import HOP_S, RATE, features, mel_filterbank, speech_span
from synthesis.align.languages import language_problem
from synthesis.align.words import text_words, tokens
from synthesis.types import PAUSE, Phone


def test_dtw_of_a_sequence_with_itself_is_the_diagonal() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(40, 6))
    path = dtw.dtw_path(dtw.cosine_cost(a, a))
    assert np.array_equal(path[:, 0], path[:, 1])
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [39, 39]


def test_dtw_recovers_a_uniform_stretch() -> None:
    # b is a played at half speed: frame j of b is frame j/2 of a (linear interpolation).
    rng = np.random.default_rng(2)
    a = np.cumsum(rng.normal(size=(30, 4)), axis=0)
    t = np.arange(59) / 2.0
    b = np.stack([np.interp(t, np.arange(30), a[:, k]) for k in range(4)], axis=1)
    path = dtw.dtw_path(dtw.cosine_cost(a - a.mean(0), b - a.mean(0)))
    mapped = dtw.path_map(path, np.arange(30.0))
    assert np.max(np.abs(mapped - 2 * np.arange(30))) <= 1.0


def test_open_ends_skip_noise_around_the_speech() -> None:
    rng = np.random.default_rng(3)
    speech = np.cumsum(rng.normal(size=(50, 8)), axis=0)
    noise_a, noise_b = rng.normal(size=(12, 8)) * 5, rng.normal(size=(9, 8)) * 5
    b = np.vstack([noise_a, speech, noise_b])
    path = dtw.dtw_path(dtw.cosine_cost(speech, b), open_begin=20, open_end=20)
    assert path[0].tolist() == [0, 12]
    assert path[-1].tolist() == [49, 12 + 49]


def test_dtw_refuses_lengths_beyond_the_slope_limit() -> None:
    with pytest.raises(ValueError, match="slope"):
        dtw.dtw_path(np.zeros((10, 40)))


def test_path_map_interpolates_and_averages() -> None:
    path = np.array([[0, 0], [1, 2], [1, 3], [2, 4]])
    # frame 1 is visited at j = 2 and 3: it maps to 2.5; 0.5 lies half way to it.
    np.testing.assert_allclose(
        dtw.path_map(path, np.array([0.0, 0.5, 1.0, 2.0])), [0, 1.25, 2.5, 4]
    )


def test_mel_filters_have_unit_area_and_rising_centres() -> None:
    fb = mel_filterbank()
    df = RATE / 512
    np.testing.assert_allclose(fb.sum(axis=1) * df, 1.0, rtol=0.15)
    assert np.all(np.diff(fb.argmax(axis=1)) >= 0)


def test_speech_span_finds_a_tone_burst_and_nothing_in_silence() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(scale=1e-4, size=RATE * 2)
    x[8000:24000] += 0.3 * np.sin(2 * np.pi * 440 * np.arange(16000) / RATE)  # 0.5..1.5 s
    span = speech_span(features(x, RATE).energy_db)
    assert span is not None
    assert abs(span[0] * HOP_S - 0.5) <= 0.02 and abs(span[1] * HOP_S - 1.5) <= 0.02
    assert speech_span(features(rng.normal(scale=1e-4, size=RATE), RATE).energy_db) is None
    assert speech_span(features(rng.normal(scale=0.3, size=RATE), RATE).energy_db) is None


def test_viterbi_puts_the_boundary_where_the_mean_changes() -> None:
    rng = np.random.default_rng(5)
    x = np.vstack([rng.normal(0, 1, (37, 3)), rng.normal(4, 1, (43, 3))])
    units = [hmm.Segment("a", 0, 30), hmm.Segment("b", 30, 80)]
    bounds, llr = hmm.refine(x, units, rounds=3, window_frames=16)
    assert bounds.tolist() == [0, 37, 80]
    assert llr.shape == (80,) and np.all(llr <= 1e-9)


def test_an_optional_pause_is_skipped_when_the_signal_has_none() -> None:
    rng = np.random.default_rng(6)
    x = np.vstack([rng.normal(0, 1, (30, 2)), rng.normal(5, 1, (30, 2))])
    units = [
        hmm.Segment("a", 0, 28),
        hmm.Segment(PAUSE, 28, 32, optional=True),
        hmm.Segment("b", 32, 60),
    ]
    bounds, _ = hmm.refine(x, units, rounds=2, window_frames=10)
    assert bounds[1] == bounds[2] == 30  # the pause got no frames


def _phones(symbols: list[str]) -> list[Phone]:
    return [Phone(s, i * 0.1, (i + 1) * 0.1) for i, s in enumerate(symbols)]


def test_words_follow_the_word_events() -> None:
    text = "Dobrý den"
    phones = _phones([PAUSE, "d", "o", "b", "r", "iː", "d", "e", "n", PAUSE])
    event_phone = list(range(1, 10))  # events 0..8 -> phones 1..9
    words = text_words(text, phones, event_phone, [(0, 0, 5), (5, 6, 3)], lambda t: len(t))
    assert [(w.text, w.first, w.last) for w in words] == [("Dobrý", 1, 5), ("den", 6, 8)]


def test_a_merged_word_group_is_split_by_phone_counts() -> None:
    # espeak-ng joins "on the" into one word event: the group's 4 phones split 2 + 2.
    text = "on the moon"
    phones = _phones(["ɔ", "n", "ð", "ə", "m", "uː", "n"])
    counts = {"on": 2, "the": 2, "moon": 3}
    words = text_words(text, phones, list(range(7)), [(0, 0, 2), (4, 7, 4)], counts.__getitem__)
    assert [(w.text, w.first, w.last) for w in words] == [
        ("on", 0, 1),
        ("the", 2, 3),
        ("moon", 4, 6),
    ]


def test_tokens_are_words_and_numbers() -> None:
    assert [t for _, _, t in tokens("Ahoj, 123 lidí! Don't")] == ["Ahoj", "123", "lidí", "Don't"]


@pytest.mark.parametrize(
    ("text", "lang", "expected"),
    [
        ("The birch canoe slid on the smooth planks.", "cs", "reads as English"),
        ("The birch canoe slid on the smooth planks.", "en-us", None),
        ("Dobrý den, jak se máte?", "en", "letters English does not have"),
        ("Привет, как дела?", "cs", "letters Czech does not have"),
        ("Guten Morgen, wie geht es Ihnen? Ich bin müde und das ist gut.", "cs", "German"),
        ("Král, který byl v Praze, řekl, že Pavel měl vůl a palmu.", "cs", None),
        ("Dobrý den", "cs", None),
        ("Dobrý den", "fi", None),  # no table for Finnish: not checked
    ],
)
def test_language_check(text: str, lang: str, expected: str | None) -> None:
    problem = language_problem(text, lang)
    if expected is None:
        assert problem is None
    else:
        assert problem is not None and expected in problem
