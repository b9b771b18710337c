"""A played sentence starts and ends at rest (synthesis.edges): hand-made utterances for the
arithmetic, the real espeak-ng and the shipped default model for the product's behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.edges import EDGE_PAUSE_S, edge_weights, pad_edges, settle_edges
from synthesis.models import load_model
from synthesis.pipeline import articulate, spoken, text_to_trajectory, text_to_utterance
from synthesis.types import PARAMETERS, PAUSE, Phone, Trajectory, Utterance

SR = 1000  # samples a second: whole-sample arithmetic by hand


def _utt(phones: list[tuple[str, float, float]], audio: bool = True) -> Utterance:
    ph = tuple(Phone(s, a, b) for s, a, b in phones)
    n = round(ph[-1].end * SR)
    return Utterance(
        "x",
        "cs",
        ph,
        audio=np.arange(1, n + 1, dtype=np.float32) if audio else None,
        sample_rate=SR,
        energy=np.arange(1.0, len(ph) + 1.0),
    )


def test_pad_extends_the_edge_pauses_in_whole_samples() -> None:
    utt = _utt([(PAUSE, 0.0, 0.010), ("a", 0.010, 0.200), (PAUSE, 0.200, 0.203)])
    out = pad_edges(utt, lead=0.15, trail=0.15)
    # 140 samples before (0.15 - 0.010 s), 147 after (0.15 - 0.003 s)
    assert [p.symbol for p in out.phones] == [PAUSE, "a", PAUSE]
    assert out.phones[1].start == pytest.approx(0.150)
    assert out.phones[1].end == pytest.approx(0.340)
    assert out.duration == pytest.approx(0.340 + 0.150)
    assert out.audio is not None and out.audio.size == 140 + 203 + 147
    np.testing.assert_array_equal(out.audio[140:343], utt.audio)  # the sound, moved intact
    assert not out.audio[:140].any() and not out.audio[343:].any()
    np.testing.assert_array_equal(out.energy, utt.energy)  # extended pauses keep theirs


def test_pad_adds_missing_pauses_and_leaves_long_ones() -> None:
    utt = _utt([("m", 0.0, 0.1), ("a", 0.1, 0.3)])
    out = pad_edges(utt, lead=0.15, trail=0.15)
    assert [p.symbol for p in out.phones] == [PAUSE, "m", "a", PAUSE]
    assert out.phones[1].start == pytest.approx(0.15) and out.duration == pytest.approx(0.6)
    np.testing.assert_array_equal(out.energy, [0.0, 1.0, 2.0, 0.0])
    long = _utt([(PAUSE, 0.0, 0.2), ("a", 0.2, 0.4), (PAUSE, 0.4, 0.6)])
    assert pad_edges(long) is long
    with pytest.raises(ValueError, match="lead"):
        pad_edges(utt, lead=float("nan"))


def test_weights_are_a_raised_cosine_over_the_edge_pauses() -> None:
    utt = _utt([(PAUSE, 0.0, 0.2), ("a", 0.2, 0.6), (PAUSE, 0.6, 0.7)], audio=False)
    t = np.array([0.0, 0.05, 0.1, 0.2, 0.4, 0.6, 0.65, 0.7])
    # 1/2 - cos(pi x)/2 at x = t/0.2 before the speech, x = (0.7 - t)/0.1 after it
    expected = [0.0, 0.5 - 0.5 * np.cos(np.pi / 4), 0.5, 1.0, 1.0, 1.0, 0.5, 0.0]
    np.testing.assert_allclose(edge_weights(t, utt), expected, atol=1e-12)
    # zero slope at both ends of each ramp: no jump in velocity where settling starts or ends
    h = 1e-6  # the largest slope is pi / (2 * 0.1), 15.7 a second
    for at in (0.0 + h, 0.2 - h, 0.6 + h, 0.7 - h):
        w = edge_weights(np.array([at - h, at + h]), utt)
        assert abs(w[1] - w[0]) / (2 * h) < 1e-3


def test_settling_touches_only_the_articulatory_columns() -> None:
    utt = _utt([(PAUSE, 0.0, 0.2), ("a", 0.2, 0.6), (PAUSE, 0.6, 0.8)], audio=False)
    t = np.linspace(0.0, 0.8, 9)
    names = (*PARAMETERS, "blink")
    traj = Trajectory(t, np.full((9, 5), -0.5), names)
    out = settle_edges(traj, utt)
    np.testing.assert_allclose(out.column("blink"), -0.5)
    w = edge_weights(t, utt)
    for p in PARAMETERS:
        np.testing.assert_allclose(out.column(p), -0.5 * w)
    assert not np.signbit(out.column("jaw_rotation")[[0, -1]]).any()  # 0, not -0


def test_a_spoken_sentence_begins_and_ends_at_rest() -> None:
    """The demo sentence with the shipped default: lips and jaw at 0 in the first and last
    frame (the bare model has the mouth a little open there: its pause is the table's rest
    since issue 22, ~0.02 after 0.15 s of silence; it was ~0.3 before), the speech phones
    unchanged."""
    utt, traj = text_to_trajectory("Dobrý den, jak se máte?", fps=100.0)
    speech = [p for p in utt.phones if p.symbol != PAUSE]
    assert speech[0].start >= EDGE_PAUSE_S - 1e-9
    assert utt.duration - speech[-1].end >= EDGE_PAUSE_S - 1e-9
    assert utt.audio is not None and utt.audio.size == round(utt.duration * utt.sample_rate)
    np.testing.assert_array_equal(traj.values[0], 0.0)
    np.testing.assert_array_equal(traj.values[-1], 0.0)
    bare = load_model(None).trajectory(utt, fps=100.0)
    assert bare.values[0, 0] > 0.01 or bare.values[-1, 0] > 0.01  # what settling is for
    inside = (traj.times >= speech[0].start) & (traj.times <= speech[-1].end)
    np.testing.assert_allclose(traj.values[inside], bare.values[inside])


def test_label_files_keep_their_times(tmp_path: object) -> None:
    from pathlib import Path

    lab = Path(str(tmp_path)) / "x.lab"
    lab.write_text("0.000 0.010 sil\n0.010 0.200 a\n0.200 0.300 m\n0.300 0.305 sil\n")
    utt = spoken(str(lab), backend="labels")
    assert utt.phones[1].start == pytest.approx(0.010)  # not moved off its own audio
    traj = articulate(load_model(None), utt, fps=1000.0)
    np.testing.assert_array_equal(traj.values[0], 0.0)


def test_the_raw_front_end_is_unchanged() -> None:
    # `phones` reports espeak-ng's own timing; only what is played is padded.
    raw = text_to_utterance("Dobrý den")
    assert raw.phones[0].symbol == PAUSE and raw.phones[1].start < 0.05


def test_phones_only_padding_copies_no_audio() -> None:
    # `phones --json` at 100k characters would otherwise copy ~500 MB of samples to pad them.
    with_audio = spoken("Máma mele maso.")
    without = spoken("Máma mele maso.", audio=False)
    assert without.audio is None and with_audio.audio is not None
    assert [p.symbol for p in without.phones] == [p.symbol for p in with_audio.phones]
    # espeak-ng's timing moves by a few samples from call to call (library state)
    np.testing.assert_allclose(
        [p.start for p in without.phones], [p.start for p in with_audio.phones], atol=0.002
    )
    assert without.phones[1].start >= EDGE_PAUSE_S - 1e-9
