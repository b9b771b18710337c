"""Per-speaker normalization: closure anchors 0, the speaker's range sets 1."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.corpora import Recording
from synthesis.corpora.normalize import fit_normalization, normalize_speakers
from synthesis.corpora.synthetic import timed_utterance
from synthesis.types import PARAMETERS, Trajectory


def _recording(speaker: str, with_bilabials: bool) -> Recording:
    # 101 frames at 10 ms; every raw parameter runs 0, 1, ..., 100 (so percentile 1 is 1 and
    # percentile 99 is 99, by hand), except where the bilabial closure is set.
    times = np.arange(101) * 0.01
    raw = np.tile(np.arange(101.0)[:, None], (1, 4))
    spec = "a 300 m 100 a 600" if with_bilabials else "a 300 s 100 a 600"
    utt = timed_utterance(spec)
    if with_bilabials:
        raw[30:41, 0] = 20.0  # aperture at the m (0.30-0.40 s) is 20
    return Recording(f"{speaker}_1", speaker, utt, Trajectory(times, raw, PARAMETERS), None, "mm")


def test_anchors() -> None:
    rec = _recording("A", with_bilabials=True)
    norm = fit_normalization("A", [rec])
    assert norm.closure_from_bilabials
    assert norm.zero[0] == pytest.approx(20.0)  # closure: the aperture at the m's centre
    assert norm.high[0] == pytest.approx(np.percentile(rec.measured.values[:, 0], 99))
    assert norm.zero[2] == pytest.approx(1.0) and norm.high[2] == pytest.approx(99.0)
    out = norm.apply(np.array([[20.0, 50.0, 50.0, 50.0], [10.0, 99.0, 99.0, 200.0]]))
    assert out[0, 0] == 0.0 and out[1, 0] == 0.0  # at and below closure: 0 (clipped)
    assert out[0, 1] == pytest.approx(0.0)  # protrusion at the median (50) is neutral
    assert out[1, 1] == pytest.approx(1.0)  # percentile 99 is full protrusion
    assert out[0, 2] == pytest.approx((50 - 1) / 98)
    assert out[1, 3] == 1.0  # beyond the range: clipped to 1
    assert norm.apply(np.array([[0.0, 1.0, 0.0, 0.0]]))[0, 1] == pytest.approx(-1.0)


def test_speakers_are_normalized_apart_and_missing_closure_is_noted() -> None:
    recs = [_recording("A", True), _recording("B", False)]
    out, norms, notes = normalize_speakers(recs)
    assert set(norms) == {"A", "B"}
    assert not norms["B"].closure_from_bilabials and norms["B"].zero[0] == pytest.approx(1.0)
    assert len(notes) == 1 and "speaker B" in notes[0]
    assert all(r.raw_units == "normalized" for r in out)
    a = out[0].measured
    assert a.at(0.35)[0] == pytest.approx(0.0)  # closure -> 0
