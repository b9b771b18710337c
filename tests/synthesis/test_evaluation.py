"""Evaluation: hand-checked scores, k-fold by utterance never tests on training data."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.base import BaseEstimator

from synthesis.corpora import Corpus, load_corpus, synthetic_corpus
from synthesis.evaluation import BASELINES, MODEL, Score, evaluate
from synthesis.models import CartArticulator, MeanTargets, save_model
from synthesis.types import PARAMETERS, Utterance
from tests.synthesis.corpus_data import SAMPLES, needs_samples

PROT = PARAMETERS.index("lip_protrusion")


def test_score_by_hand() -> None:
    measured = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 2.0, 1.0, 0.0], [2.0, 4.0, 1.0, 0.0]])
    predicted = np.array([[0.0, 1.0, 1.0, 1.0], [1.0, 2.0, 1.0, 1.0], [2.0, 3.0, 1.0, 1.0]])
    s = Score.of(predicted, measured)
    np.testing.assert_allclose(s.rmse, [0.0, np.sqrt(2 / 3), 0.0, 1.0])
    assert s.r[0] == pytest.approx(1.0)
    # x = (1, 2, 3), y = (0, 2, 4): r = 1 by hand
    assert s.r[1] == pytest.approx(1.0)
    assert np.isnan(s.r[2]) and np.isnan(s.r[3])  # constant: r undefined
    assert s.to_dict()["upper_lip_raise"] == {"rmse": 0.0, "r": None}


class SpyModel(BaseEstimator):
    """Remembers what it was trained on; refuses to predict a training utterance."""

    log: list[tuple[set[str], str]] = []  # noqa: RUF012  (shared across clones on purpose)

    def fit(self, X: Sequence[Any], y: Any = None) -> SpyModel:
        self.trained_on_ = {r.utterance.text for r in X}
        return self

    def values_at(self, utterance: Utterance, times: np.ndarray) -> np.ndarray:
        assert utterance.text not in self.trained_on_, "scored on its own training data"
        SpyModel.log.append((self.trained_on_, utterance.text))
        return np.zeros((times.shape[0], 4))


def test_k_fold_by_utterance_never_scores_training_data() -> None:
    corpus = synthetic_corpus(10, seed=7)
    SpyModel.log = []
    result = evaluate(corpus, SpyModel(), folds=5)
    tested = [t for _, t in SpyModel.log]
    assert sorted(tested) == sorted(r.utterance.text for r in corpus)  # each once
    for trained, t in SpyModel.log:
        assert t not in trained and len(trained) == 8  # the other 4 folds of 2
    assert result.folds == 5 and result.scores[MODEL] is not None
    # all zeros predicted: the RMSE is the RMS of the measured values inside the utterances
    measured = np.concatenate(
        [r.measured.values[r.measured.times <= r.utterance.duration] for r in corpus]
    )
    score = result.scores[MODEL]
    assert score is not None
    np.testing.assert_allclose(score.rmse, np.sqrt(np.mean(measured**2, axis=0)), rtol=1e-9)


@pytest.mark.slow
def test_cart_beats_the_baselines_on_the_rule_corpus() -> None:
    corpus = synthetic_corpus(120, seed=8)
    # The rule corpus interpolates its targets with PCHIP, the paper CART's own curve: score
    # that CART (the prior-backed one is tested on the rule in test_models_cart.py).
    result = evaluate(corpus, CartArticulator(prior="none"), folds=3)
    model, mean = result.scores[MODEL], result.scores["mean-targets"]
    assert model is not None and mean is not None
    assert model.rmse[PROT] < 0.8 * mean.rmse[PROT]
    assert set(result.to_dict()["scores"]) == {MODEL, *BASELINES}
    assert "lip_protrusion" in result.table()


def test_a_single_recording_scores_only_untrained_models() -> None:
    corpus = synthetic_corpus(1, seed=9)
    result = evaluate(corpus, "cart")
    assert result.scores[MODEL] is None and result.scores["mean-targets"] is None
    assert "at least 2 recordings" in result.reasons[MODEL]
    assert result.scores["cohen-massaro"] is None  # fitted per fold: no fold to fit
    assert result.scores["cohen-massaro-table"] is not None


def test_model_files_are_retrained_per_fold_or_scored_as_saved(tmp_path: Path) -> None:
    corpus = synthetic_corpus(12, seed=10)
    path = tmp_path / "mean.json"
    save_model(MeanTargets(min_count=1).fit(corpus.recordings), path)
    refit = evaluate(corpus, str(path), folds=3)
    as_saved = evaluate(corpus, str(path), folds=3, refit=False)
    a, b = refit.scores[MODEL], as_saved.scores[MODEL]
    assert a is not None and b is not None
    assert np.all(b.rmse <= a.rmse + 1e-12)  # scoring its own training data flatters it
    assert any("without retraining" in n for n in as_saved.notes)
    with pytest.raises(ValueError, match="nothing"):
        evaluate(corpus, "nothing")


@needs_samples
def test_evaluation_runs_on_the_shared_real_samples() -> None:
    corpus: Corpus = load_corpus(SAMPLES)
    result = evaluate(corpus, CartArticulator(min_occurrences=3))
    for key in (MODEL, *BASELINES):
        score = result.scores[key]
        assert score is not None and score.n_frames > 900
        assert np.all(np.isfinite(score.rmse)) and np.all(score.rmse < 1.5)


class TokenSpy(SpyModel):
    """A SpyModel that also records the token sets it was trained on."""

    def fit(self, X: Sequence[Any], y: Any = None) -> TokenSpy:
        from synthesis.corpora.midpoints import TokenSet

        self.trained_on_ = {r.utterance.text for r in X if not isinstance(r, TokenSet)}
        self.speakers_ = {r.speaker for r in X}
        SpyModel.log.append((set(self.speakers_), "fit"))
        return self


def _speaker_corpus() -> Corpus:
    """Six recordings of three speakers, and a vowel-token set of a fourth."""
    from synthesis.corpora import Recording
    from synthesis.corpora.midpoints import TokenSet, VowelToken

    base = synthetic_corpus(6, seed=11)
    recs = tuple(
        Recording(r.name, f"S{k % 3}", r.utterance, r.measured) for k, r in enumerate(base)
    )
    tokens = TokenSet("T9", tuple(
        VowelToken("T9", f"t{k}", "p", "aiu"[k % 3], "t", 0.1, (1.0 + k, 2.0, 3.0 * k, 4.0 - k))
        for k in range(5)
    ))  # fmt: skip
    return Corpus(recs, {}, (), (tokens,))


def test_leave_one_recording_out_holds_out_each_recording_once() -> None:
    corpus = _speaker_corpus()
    SpyModel.log = []
    result = evaluate(corpus, TokenSpy(), by="recording", baselines=())
    fits = [s for s, t in SpyModel.log if t == "fit"]
    tested = [(trained, t) for trained, t in SpyModel.log if t != "fit"]
    assert len(fits) == 6 and all("T9" in s for s in fits)  # tokens train every fold
    assert sorted(t for _, t in tested) == sorted(r.utterance.text for r in corpus)
    for trained, t in tested:
        assert t not in trained and len(trained) == 5
    assert result.folds == 6 and result.by == "recording"
    assert "leave one recording out" in result.table()
    assert set(result.scores) == {MODEL}


def test_leave_one_speaker_out_hides_the_speakers_recordings_and_tokens() -> None:
    corpus = _speaker_corpus()
    SpyModel.log = []
    result = evaluate(corpus, TokenSpy(), by="speaker", baselines=("cohen-massaro-table",))
    fits = [s for s, t in SpyModel.log if t == "fit"]
    # four folds: S0, S1, S2 (their recordings scored) and T9 (its tokens scored)
    assert sorted(map(sorted, fits)) == sorted(
        [["S1", "S2", "T9"], ["S0", "S2", "T9"], ["S0", "S1", "T9"], ["S0", "S1", "S2"]]
    )
    by_text = {r.utterance.text: r.speaker for r in corpus}
    scored = [(trained, t) for trained, t in SpyModel.log if t in by_text]
    assert sorted(t for _, t in scored) == sorted(by_text)
    for trained, t in scored:
        assert all(by_text[u] != by_text[t] for u in trained)
    # the token fold predicted the tokens (three-phone utterances), trained on no T9 tokens
    assert {t for _, t in SpyModel.log if t not in by_text and t != "fit"} == {
        "p a t", "p i t", "p u t"
    }  # fmt: skip
    assert result.folds == 4 and result.n_tokens == 5
    # tokens are scored by r alone: the spy predicts zeros (undefined r), the table does not
    assert np.isnan(result.token_r[MODEL]).all()
    assert np.isfinite(result.token_r["cohen-massaro-table"][0])
    assert "vowel midpoints r" in result.table()
    assert result.to_dict()["vowel_midpoints"]["tokens"] == 5


def test_evaluate_refuses_unknown_holdouts_and_baselines() -> None:
    corpus = synthetic_corpus(3, seed=1)
    with pytest.raises(ValueError, match="by must be one of"):
        evaluate(corpus, "mean-targets", by="phone")
    with pytest.raises(ValueError, match="unknown baselines"):
        evaluate(corpus, "mean-targets", baselines=("oracle",))
