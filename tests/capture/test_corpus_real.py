"""record -> align -> capture -> train -> evaluate on real recordings: the three GRID clips of
../shared/video-samples (English; each NAME.mpg with its sound and NAME.txt). ``corpus`` takes
the sound from the video, captures the face by landmarks, and ``train --model cart`` and
``evaluate`` run on what it wrote. Real espeak-ng, MediaPipe, ffmpeg and scikit-learn."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.types import PARAMETERS
from tests.capture.conftest import cli

pytestmark = pytest.mark.slow
pytest.importorskip("mediapipe")

CLIPS = Path(__file__).resolve().parents[3] / "shared" / "video-samples"
NAMES = ("bbaf2n", "brbk7n", "lbax4n")


def _ok(*args: str) -> str:
    done = cli(*args)
    assert done.returncode == 0, f"{args}: {done.stderr}"
    return done.stdout


def test_corpus_train_evaluate_on_the_shared_clips(tmp_path: Path) -> None:
    src = tmp_path / "recordings"
    src.mkdir()
    for name in NAMES:
        for suffix in (".mpg", ".txt"):
            if not (CLIPS / f"{name}{suffix}").is_file():
                pytest.skip(f"shared clip {name}{suffix} is not here")
            shutil.copyfile(CLIPS / f"{name}{suffix}", src / f"{name}{suffix}")
    corpus = tmp_path / "corpus"
    out = _ok("corpus", str(src), "--out", str(corpus), "--lang", "en")
    assert "3 of 3 recordings" in out
    for name in NAMES:
        assert f"{name}: 6 words" in out and "75 of 75 frames with a face" in out
        for suffix in (".TextGrid", ".csv", ".wav"):
            assert (corpus / f"{name}{suffix}").is_file()
    loaded = load_corpus(corpus)
    assert len(loaded) == 3
    for rec in loaded:
        assert rec.utterance.audio is not None
        assert rec.measured.names[:4] == PARAMETERS
        # Every GRID sentence closes the lips (its b) and opens them wide (its vowels): the
        # speaker's rest and range span the units' 0 to 1.
        opening = rec.measured.column("lip_opening")
        assert opening.min() < 0.05 and opening.max() > 0.9, rec.name
        # Where the aligner put the bilabials (the aligner is not what is tested here: on
        # bbaf2n it flags its own words as doubtful), for the record.
        bilabial = [p.centre for p in rec.utterance.phones if p.symbol in ("b", "p", "m")]
        at = rec.measured.select(PARAMETERS).at(np.array(bilabial))[:, 0]
        print(f"\n{rec.name}: lip_opening at the aligned bilabials {np.round(at, 2)}")
    model = tmp_path / "cart.json"
    _ok("train", str(corpus), "--model", "cart", "--out", str(model), "--min-occurrences", "2")
    report = json.loads(
        _ok("evaluate", str(corpus), "--model", str(model), "--folds", "3", "--json")
    )
    assert report["recordings"] == 3
    scores = report["scores"]["model"]
    assert set(scores) == set(PARAMETERS)
    assert all(np.isfinite(scores[p]["rmse"]) for p in PARAMETERS)
    print(f"\nheld-out CART on the GRID clips: {scores}")
