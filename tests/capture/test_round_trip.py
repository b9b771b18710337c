"""The whole recording path in one test (issue #13): render a few utterances (video with
speech, WAV, text), make a corpus of them (align + capture), train CART on it and evaluate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.types import PARAMETERS
from tests.capture.conftest import cli

pytestmark = pytest.mark.slow

UTTERANCES = ("Dobrý den, jak se máte?", "Máma mele maso.", "Pavel byl v Praze.")


def _ok(*args: str) -> str:
    out = cli(*args)
    assert out.returncode == 0, f"{args}: {out.stderr}"
    return out.stdout


def test_render_align_capture_train_evaluate(rendered: dict[str, Path], tmp_path: Path) -> None:
    src = tmp_path / "recordings"
    src.mkdir()
    for i, text in enumerate(UTTERANCES):
        stem = src / f"me_{i}"
        stem.with_suffix(".txt").write_text(text, encoding="utf-8")
        _ok("phones", text, "--out", str(stem.with_suffix(".wav")))
        _ok("trajectory", text, "--out", str(tmp_path / f"me_{i}.traj.csv"))
        _ok(
            "render",
            "--trajectory",
            str(tmp_path / f"me_{i}.traj.csv"),
            "--audio",
            str(stem.with_suffix(".wav")),
            "--out",
            str(stem.with_suffix(".mp4")),
        )
    corpus = tmp_path / "corpus"
    _ok("corpus", str(src), "--templates", str(rendered["templates"]), "--out", str(corpus))
    for i in range(len(UTTERANCES)):
        for suffix in (".TextGrid", ".csv", ".wav"):
            assert (corpus / f"me_{i}{suffix}").is_file()
    # The existing loaders read it: aligned phones, captured parameters, audio.
    loaded = load_corpus(corpus)
    assert len(loaded) == len(UTTERANCES)
    for rec in loaded:
        assert rec.utterance.audio is not None
        assert any(p.symbol == "m" for p in rec.utterance.phones) or rec.name != "me_1"
        assert rec.measured.names[:4] == PARAMETERS
    model = tmp_path / "model.json"
    _ok("train", str(corpus), "--model", "cart", "--out", str(model), "--min-occurrences", "2")
    assert model.is_file()
    result = json.loads(
        _ok("evaluate", str(corpus), "--model", str(model), "--folds", "3", "--json")
    )
    assert result["recordings"] == len(UTTERANCES)
    assert set(result["scores"]["model"]) == set(PARAMETERS)
    # The recordings were rendered from the default Cohen-Massaro model, so on a corpus
    # whose alignment and capture are right, that model (scored as shipped) explains the
    # captured lips well.
    shipped = json.loads(
        _ok("evaluate", str(corpus), "--model", "cohen-massaro", "--as-saved", "--json")
    )
    default = shipped["scores"]["model"]
    assert default["lip_opening"]["r"] > 0.7, default
    assert default["jaw_rotation"]["r"] > 0.7, default
    assert np.isfinite(result["scores"]["model"]["lip_opening"]["rmse"])
