"""Fitting Cohen–Massaro: exact Jacobian, recovery of known parameters, determinism, units.

Recovery is checked on the identifiable quantities: every phone's resolved target and rates,
and its log dominance up to one shift per parameter (adding the same constant to every log α
changes no D/ΣD, so no data can tell it).
"""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.corpora import Recording
from synthesis.corpora.midpoints import TokenSet, VowelToken
from synthesis.corpora.synthetic import cohen_massaro_corpus, timed_utterance
from synthesis.models import CohenMassaro
from synthesis.models.base import split_training
from synthesis.models.cm_fit import FitSettings, _Design, _Problem, levenberg_marquardt
from synthesis.models.cm_params import CMParameters
from synthesis.types import PARAMETERS, Trajectory

TRUTH = CMParameters(
    class_target={
        "bilabial stop (p b m)": (-0.1, 0.2, 0.0, 0.15),
        "vowel high back rounded": (0.1, 0.0, 0.0, 0.1),
    },
    key_target={"a": (0.08, 0.0, 0.0, -0.1)},
    class_log_alpha={"velar (k ɡ x ŋ)": (1.0, 0.0, 0.0, 0.5)},
    class_log_theta_before={
        "vowel high back rounded": (0.0, 0.0, 0.0, -0.4),
        "post-alveolar (ʃ ʒ t͡ʃ d͡ʒ)": (0.0, -0.4, 0.0, 0.0),
    },
    log_theta_after=(0.2, 0.0, -0.2, 0.0),
)
"""Known adjustments; none touches the protrusion of a Czech vowel, which English data may
not move (czech_map.NOT_TRANSFERRED) and the fit therefore holds at the table."""
# Wide priors: with noiseless data the fit must find the generating values, not the table.
WEAK = {"target_prior": 2.0, "key_prior": 1.0, "alpha_prior": 5.0, "theta_prior": 5.0}


def _tokens(model: CohenMassaro, scale: float, offset: float) -> TokenSet:
    """Vowel tokens whose raw values are an affine map of what ``model`` gives them."""
    settings = FitSettings()
    rng = np.random.default_rng(4)
    from synthesis.models.cm_fit import token_utterance

    tokens = []
    for k in range(40):
        prev, vowel, nxt = (str(rng.choice(s)) for s in (("p", "t", "k"), ("a", "i", "u"),
                                                         ("m", "s", "l")))  # fmt: skip
        dur = float(rng.uniform(0.06, 0.15))
        utt = token_utterance(prev, vowel, nxt, dur, settings)
        value = model.values_at(utt, np.array([utt.phones[1].centre]))[0]
        raw = tuple(float(v) for v in offset + scale * value)
        tokens.append(VowelToken("T", f"rec{k % 5}", prev, vowel, nxt, dur, raw))  # type: ignore[arg-type]
    return TokenSet("T", tuple(tokens))


def test_the_jacobian_is_the_derivative_of_the_residuals() -> None:
    corpus = cohen_massaro_corpus(TRUTH, 3, seed=5)
    rec = corpus[0]
    unanchored = Recording(rec.name, "u", rec.utterance, rec.measured,
                           unanchored=frozenset({"lip_opening"}))  # fmt: skip
    tokens = _tokens(CohenMassaro.table(), 3.0, 10.0)
    series, sets = split_training([*corpus.recordings[1:], unanchored, tokens])
    design = _Design(series, sets, CMParameters(), FitSettings())
    rng = np.random.default_rng(0)
    for p in range(len(PARAMETERS)):
        prob = _Problem(design, p, FitSettings())
        x0, lo, hi = prob.start()
        x = np.clip(x0 + rng.normal(0.0, 0.2, size=x0.shape), lo, hi)
        # Leads apart from each other and from 0 where free: a lead that cancels another
        # would put a token's vowel exactly on the kink of |t - centre|.
        lay = prob.layout
        assert lay.n_blocks == 4  # three speakers (cm, u, T): the shared block and theirs
        for k, at in enumerate(range(lay.lead, lay.n_priors, lay.block)):
            if hi[at] > lo[at]:
                x[at] = 0.0043 * (k + 1)
        jac = prob.jacobian(x)
        eps = 1e-6
        for j in rng.choice(x.shape[0], size=12, replace=False):
            step = np.zeros_like(x)
            step[j] = eps
            numeric = (prob.residuals(x + step) - prob.residuals(x - step)) / (2 * eps)
            np.testing.assert_allclose(jac[:, j], numeric, atol=2e-5, rtol=1e-4)


def test_fit_recovers_known_targets_rates_and_relative_dominance() -> None:
    corpus = cohen_massaro_corpus(TRUTH, 30, seed=3)
    fitted = CohenMassaro(**WEAK).fit(corpus.recordings)
    assert np.all(fitted.train_rmse_ < 2e-3)
    symbols = sorted({s for r in corpus for s in r.utterance.symbols})
    got = fitted.params_.arrays(symbols)
    want = TRUTH.arrays(symbols)
    np.testing.assert_allclose(got[0], want[0], atol=0.01)  # targets
    for k in (2, 3):  # θ before, θ after: compare log rates
        np.testing.assert_allclose(np.log(got[k]), np.log(want[k]), atol=0.05)
    shift = np.median(got[1] - want[1], axis=0)  # the unidentifiable common log-α shift
    np.testing.assert_allclose(got[1] - shift, want[1], atol=0.1)
    # and the shift is what the table prior makes it: small
    assert np.all(np.abs(shift) < 0.2)
    # a fit that starts from the table without this data would not be there
    table = CMParameters.table().arrays(symbols)
    assert np.max(np.abs(table[0] - want[0])) > 0.09


def test_fitting_is_deterministic() -> None:
    corpus = cohen_massaro_corpus(TRUTH, 6, seed=8, frame_noise=0.02)
    a = CohenMassaro().fit(corpus.recordings).params_.to_dict()
    b = CohenMassaro().fit(corpus.recordings).params_.to_dict()
    assert a == b


def test_tokens_and_unanchored_parameters_count_only_up_to_an_affine_map() -> None:
    corpus = cohen_massaro_corpus(TRUTH, 4, seed=2, frame_noise=0.01)
    tokens = _tokens(CohenMassaro.from_parameters(TRUTH), 1.0, 0.0)
    moved = TokenSet("T", tuple(
        VowelToken(t.speaker, t.recording, t.previous, t.vowel, t.following, t.duration,
                   tuple(7.0 + 25.0 * v for v in t.raw))  # type: ignore[arg-type]
        for t in tokens.tokens
    ))  # fmt: skip
    a = CohenMassaro().fit([*corpus.recordings, tokens])
    b = CohenMassaro().fit([*corpus.recordings, moved])
    utt = timed_utterance("sil 100 p 70 a 120 k 60 u 110 sil 100")
    np.testing.assert_allclose(a.trajectory(utt).values, b.trajectory(utt).values, atol=1e-6)
    assert a.token_r_[0] == pytest.approx(b.token_r_[0], abs=1e-9)
    # tokens do move the fit (they are data, not decoration)
    c = CohenMassaro().fit(corpus.recordings)
    assert np.max(np.abs(a.trajectory(utt).values - c.trajectory(utt).values)) > 1e-3
    # a recording whose lip opening is unanchored: scaling that column changes nothing
    rec = corpus[0]
    values = rec.measured.values.copy()
    scaled = values.copy()
    scaled[:, 0] = 0.3 + 0.5 * values[:, 0]
    rest = list(corpus.recordings[1:])
    for v in (values, scaled):
        traj = Trajectory(rec.measured.times, v, PARAMETERS)
        r = Recording(rec.name, "other", rec.utterance, traj,
                      unanchored=frozenset({"lip_opening"}))  # fmt: skip
        fit = CohenMassaro().fit([*rest, r])
        if v is values:
            first = fit.trajectory(utt).values
    np.testing.assert_allclose(fit.trajectory(utt).values, first, atol=1e-6)


def test_levenberg_marquardt_holds_bounds_and_finds_the_minimum() -> None:
    # min (x0 - 3)² + (x1 + 1)² + (x0 x1)² / 10 over 0 <= x0 <= 2, x1 free: x0 = 2 at the bound
    def res(x: np.ndarray) -> np.ndarray:
        return np.array([x[0] - 3.0, x[1] + 1.0, x[0] * x[1] / np.sqrt(10.0)])

    def jac(x: np.ndarray) -> np.ndarray:
        return np.array([[1.0, 0.0], [0.0, 1.0], [x[1], x[0]] / np.sqrt(10.0)])

    def normal(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return jac(x).T @ jac(x), jac(x).T @ res(x)

    lo, hi = np.array([0.0, -np.inf]), np.array([2.0, np.inf])
    x = levenberg_marquardt(res, normal, np.array([0.5, 0.0]), lo, hi)
    assert x[0] == pytest.approx(2.0)
    # at x0 = 2: d/dx1 [(x1 + 1)² + 0.4 x1²] = 0 -> x1 = -1 / 1.4
    assert x[1] == pytest.approx(-1.0 / 1.4, abs=1e-6)


def test_fit_needs_data() -> None:
    with pytest.raises(ValueError, match="at least one recording"):
        CohenMassaro().fit([])
    with pytest.raises(ValueError, match="positive"):
        FitSettings(frame_sigma=0.0)


def test_czech_vowel_protrusion_stays_the_tables_whatever_the_data() -> None:
    # Data in which u is barely rounded and ʃ over-rounded: the fit moves ʃ, never u.
    unrounded = CMParameters(
        class_target={"vowel high back rounded": (0.0, -0.5, 0.0, 0.0),
                      "post-alveolar (ʃ ʒ t͡ʃ d͡ʒ)": (0.0, 0.15, 0.0, 0.0)},
        class_log_alpha={"vowel high back rounded": (0.0, -1.5, 0.0, 0.0)},
        log_theta_before=(0.0, -0.5, 0.0, 0.0),
    )  # fmt: skip
    corpus = cohen_massaro_corpus(unrounded, 20, seed=6)
    fitted = CohenMassaro(**WEAK).fit(corpus.recordings)
    table = CMParameters.table()
    for s in ("u", "uː", "o", "i", "a"):
        got, want = fitted.params_.entry(s), table.entry(s)
        assert [g[1] for g in got] == [w[1] for w in want], s  # target, log α, θ, θ
    # the consonants' protrusion did move towards the data
    assert fitted.params_.entry("ʃ")[0][1] > table.entry("ʃ")[0][1] + 0.05
    # and the other parameters of u are still fitted
    assert fitted.params_.key_target or fitted.params_.class_target
