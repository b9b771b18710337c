"""CART target selection: the known context rule, pruning by CV, back-off, ends, persistence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import KFold
from sklearn.tree import DecisionTreeRegressor

from synthesis.corpora import Corpus, synthetic_corpus
from synthesis.corpora.synthetic import ROUNDING_TRIGGERS, RULE_PROTRUSION, timed_utterance
from synthesis.models import CartArticulator, MeanTargets, load_model, save_model
from synthesis.models.pruning import fit_pruned_tree, pruned_predictions
from synthesis.types import PARAMETERS

PROT = PARAMETERS.index("lip_protrusion")


@pytest.fixture(scope="module")
def train() -> Corpus:
    return synthetic_corpus(150, seed=1)


@pytest.fixture(scope="module")
def held_out() -> Corpus:
    return synthetic_corpus(40, seed=2)


@pytest.fixture(scope="module")
def cart(train: Corpus) -> CartArticulator:
    return CartArticulator().fit(train.recordings)


@pytest.fixture(scope="module")
def cart_none(train: Corpus) -> CartArticulator:
    """Paper §5.1 as it stands: targets interpolated, a global tree as the last back-off."""
    return CartArticulator(prior="none").fit(train.recordings)


def _rule_errors(model: object, corpus: Corpus) -> tuple[float, float]:
    """Protrusion RMSE at centres of consonants before u (the rule), and over all frames."""
    rule, frames = [], []
    for rec in corpus:
        utt = rec.utterance
        centres = np.array([p.centre for p in utt.phones])
        pred_c = model.values_at(utt, centres)  # type: ignore[attr-defined]
        meas_c = rec.measured.at(centres)
        for i in range(len(utt.phones) - 1):
            if utt.phones[i + 1].symbol in ROUNDING_TRIGGERS and utt.phones[i].symbol not in (
                "sil",
                *ROUNDING_TRIGGERS,
            ):
                rule.append(pred_c[i, PROT] - meas_c[i, PROT])
        pred = model.values_at(utt, rec.measured.times)  # type: ignore[attr-defined]
        frames.append(pred[:, PROT] - rec.measured.values[:, PROT])
    all_frames = np.concatenate(frames)
    return float(np.sqrt(np.mean(np.square(rule)))), float(np.sqrt(np.mean(all_frames**2)))


@pytest.mark.parametrize("prior", ["cohen-massaro", "none"])
def test_cart_recovers_the_context_rule_that_mean_targets_miss(
    cart: CartArticulator, cart_none: CartArticulator, train: Corpus, held_out: Corpus, prior: str
) -> None:
    model = cart if prior == "cohen-massaro" else cart_none
    mean = MeanTargets().fit(train.recordings)
    cart_rule, cart_all = _rule_errors(model, held_out)
    mean_rule, mean_all = _rule_errors(mean, held_out)
    # The rule puts protrusion at 0.8 where the consonant's own target is near 0: a
    # context-free target is off by ~0.6 there; CART, asking about the right phone, is not.
    assert mean_rule > 0.4
    if prior == "none":
        assert cart_rule < 0.15
        assert cart_all < 0.5 * mean_all
    else:
        # The trees learn the residual over the fitted Cohen–Massaro prior, whose curve (not
        # the corpus's PCHIP) runs between the centres: they must beat their own prior.
        assert model.prior_ is not None
        prior_rule, prior_all = _rule_errors(model.prior_, held_out)
        assert prior_rule > 0.4  # coarticulation alone does not know the rule
        assert cart_rule < min(0.2, 0.5 * prior_rule)
        assert cart_all < 0.8 * min(prior_all, mean_all)
    # and the targets it selects before u are the rule's value
    utt = timed_utterance("sil 200 t 70 u 120 t 70 a 120 sil 200")
    targets = model.predict_targets(utt)
    assert targets[1, PROT] == pytest.approx(RULE_PROTRUSION, abs=0.1)
    assert targets[3, PROT] < 0.3


def test_report_says_what_was_learned(cart: CartArticulator) -> None:
    report = cart.report()
    assert report["n_fell_back"] == len(report["fell_back"])
    for parameter in PARAMETERS:
        info = report["parameters"][parameter]
        assert info["cv_rmse"] is not None and 0 < info["cv_rmse"] < 0.2
        assert info["total_leaves"] >= len(info["trees"])
        for tree in info["trees"].values():
            assert tree["leaves"] >= 1 and tree["samples"] >= 1
            assert tree["alpha"] is None or tree["alpha"] >= 0
    # the rule makes protrusion trees of consonants split; their pruned size shows it
    assert report["parameters"]["lip_protrusion"]["trees"]["phone:t"]["leaves"] >= 2


def test_rare_phones_back_off_to_their_class_and_are_counted() -> None:
    corpus = synthetic_corpus(30, seed=3)
    rare = timed_utterance("sil 200 ʒ 80 a 120 ʒ 80 o 120 sil 200")
    from synthesis.corpora import Recording

    traj = load_model(None).trajectory(rare, fps=100)
    recs = [*corpus.recordings, Recording("rare", "synthetic", rare, traj)]
    model = CartArticulator(min_occurrences=20).fit(recs)
    report = model.report()
    assert model.fell_back_["ʒ"] in ("class:post_alveolar", "prior")
    assert report["n_fell_back"] >= 1
    assert report["n_fell_back"] == len(report["fell_back"])
    # a phone never seen in training still gets a target (its class tree or the prior)
    unseen_utt = timed_utterance("sil 100 ɲ 80 a 100 sil 100")
    unseen = model.predict_targets(unseen_utt)
    assert np.all(np.isfinite(unseen))
    # x: unseen, and its group (velars) has no class tree, since k has its own: the prior
    x_utt = timed_utterance("sil 100 x 80 a 100 sil 100")
    assert ("class:velar_glottal", "lip_opening") not in model.trees_
    assert model.predict_selected(x_utt)[1].tolist() == [0.0] * 4
    # paper-style: the global tree is the last back-off
    paper = CartArticulator(min_occurrences=20, prior="none").fit(recs)
    assert paper.fell_back_["ʒ"] in ("class:post_alveolar", "global")
    assert np.all(np.isfinite(paper.predict_targets(unseen_utt)))


def test_targets_sit_at_centres_ends_hold_and_long_pauses_are_held(
    cart_none: CartArticulator,
) -> None:
    cart = cart_none
    utt = timed_utterance("m 80 a 120 sil 60 p 70 u 120 sil 1500 t 80 a 120")
    targets = cart.predict_targets(utt)
    centres = np.array([p.centre for p in utt.phones])
    np.testing.assert_allclose(cart.values_at(utt, centres[[0, 1, 2, 3, 4, 6, 7]]),
                               targets[[0, 1, 2, 3, 4, 6, 7]], atol=1e-12)  # fmt: skip
    # before the first and after the last centre: the end targets, held
    np.testing.assert_allclose(cart.values_at(utt, np.array([0.0, 0.01])), targets[[0, 0]])
    end = utt.duration
    np.testing.assert_allclose(cart.values_at(utt, np.array([end - 0.01, end])), targets[[7, 7]])
    # the long pause (1.5 s) sits at its target from 0.08 s after its start to 0.08 s before its end
    pause = utt.phones[5]
    inside = np.linspace(pause.start + 0.08, pause.end - 0.08, 30)
    np.testing.assert_allclose(
        cart.values_at(utt, inside), np.tile(targets[5], (30, 1)), atol=1e-12
    )


def test_pchip_never_overshoots_and_any_frame_rate_samples_one_curve(
    cart_none: CartArticulator,
) -> None:
    cart = cart_none
    utt = timed_utterance("sil 150 b 60 a 90 m 70 u 110 ʃ 80 i 100 sil 150")
    targets = cart.predict_targets(utt)
    fine = cart.trajectory(utt, fps=1000)
    assert np.all(fine.values >= targets.min(axis=0) - 1e-12)
    assert np.all(fine.values <= targets.max(axis=0) + 1e-12)
    coarse = cart.trajectory(utt, fps=25)
    assert coarse.times[1] == pytest.approx(0.04)
    np.testing.assert_allclose(coarse.values, fine.at(coarse.times), atol=1e-9)
    assert cart.trajectory(utt).times[1] == pytest.approx(1 / cart.fps)


def test_persistence_round_trip(cart: CartArticulator, tmp_path: Path) -> None:
    path = tmp_path / "cart.json"
    save_model(cart, path)
    loaded = load_model(str(path))
    utt = timed_utterance("sil 100 s 70 t 30 u 100 sil 100")
    np.testing.assert_array_equal(
        loaded.trajectory(utt, 50).values, cart.trajectory(utt, 50).values
    )


def test_unfitted_cart_refuses() -> None:
    with pytest.raises(NotFittedError):
        CartArticulator().predict([timed_utterance("a 100")])


def test_pruned_predictions_equal_sklearn_cost_complexity_pruning() -> None:
    rng = np.random.default_rng(0)
    for _ in range(8):
        n = int(rng.integers(40, 200))
        X = np.column_stack([rng.normal(size=n), rng.integers(0, 2, n), rng.normal(size=n)])
        y = np.sin(2 * X[:, 0]) + X[:, 1] + 0.3 * rng.normal(size=n)
        leaf = int(rng.integers(1, 6))
        full = DecisionTreeRegressor(min_samples_leaf=leaf, random_state=0).fit(X, y)
        alphas = full.cost_complexity_pruning_path(X, y).ccp_alphas
        X_new = np.column_stack([rng.normal(size=60), rng.integers(0, 2, 60), rng.normal(size=60)])
        ours = pruned_predictions(full, X_new, alphas)
        for k, alpha in enumerate(alphas):
            ref = DecisionTreeRegressor(min_samples_leaf=leaf, random_state=0, ccp_alpha=alpha)
            np.testing.assert_allclose(ours[k], ref.fit(X, y).predict(X_new), atol=1e-12)


def test_chosen_alpha_minimizes_the_10_fold_cv_error() -> None:
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.normal(size=300), rng.integers(0, 3, 300)])
    y = np.where(X[:, 1] == 2, 1.0, 0.0) + 0.2 * rng.normal(size=300)
    chosen = fit_pruned_tree(X, y, min_samples_leaf=5, cv_folds=10, random_state=0)
    # Recompute eq. (9) independently with scikit-learn refits at every path alpha.
    alphas = (
        DecisionTreeRegressor(min_samples_leaf=5, random_state=0)
        .cost_complexity_pruning_path(X, y)
        .ccp_alphas
    )
    folds = list(KFold(10, shuffle=True, random_state=0).split(X))
    r_cv = []
    for alpha in alphas:
        sse = 0.0
        for tr, te in folds:
            tree = DecisionTreeRegressor(min_samples_leaf=5, random_state=0, ccp_alpha=alpha)
            sse += float(np.sum((tree.fit(X[tr], y[tr]).predict(X[te]) - y[te]) ** 2))
        r_cv.append(sse / len(y))
    assert chosen.cv_mse == pytest.approx(min(r_cv), rel=1e-9)
    assert chosen.n_leaves >= 2  # the step in y is real
    noise = fit_pruned_tree(X, rng.normal(size=300), min_samples_leaf=5)
    assert noise.n_leaves <= 3  # pruning removes splits that only fit noise
