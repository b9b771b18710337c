"""The shipped default model: data, not code; reproducible from the shared data; better than
the hand table held out; and still the Czech phonetics a lipreader needs."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.corpora.synthetic import timed_utterance
from synthesis.evaluation import evaluate
from synthesis.models import CartArticulator, CohenMassaro, load_model
from synthesis.models.build_default import CART_TREES, probes
from synthesis.models.files import DEFAULT_FILE, default_model_info
from tests.synthesis.corpus_data import EXTRA, SAMPLES, needs_extra, needs_samples

OPEN, PROT = 0, 1


def _shipped() -> dict:  # type: ignore[type-arg]
    text = resources.files("synthesis").joinpath("data", DEFAULT_FILE).read_text("utf-8")
    return json.loads(text)  # type: ignore[no-any-return]


def test_the_default_is_the_shipped_json_data() -> None:
    data = _shipped()
    assert data["format"] == "talkinghead-model" and data["kind"] == "cohen-massaro"
    model = load_model(None)
    assert isinstance(model, CohenMassaro) and model.params_.mapped
    assert model.params_.to_dict() == data["learned"]["parameters"]
    assert model.n_tokens_ == 945 and model.n_frames_ > 400
    card = resources.files("synthesis").joinpath("data", default_model_info()["model_card"])
    assert "What it is not" in card.read_text("utf-8")


@pytest.mark.parametrize("word", ["mama", "pupa", "bobr", "obbaba"])
def test_the_default_closes_the_lips_for_bilabials(word: str) -> None:
    specs = {
        "mama": "m 87 a 38 m 87 a 58 sil 7",
        "pupa": "sil 49 p 30 u 104 p 30 a 87 sil 7",
        "bobr": "sil 13 b 29 o 75 b 84 r̩ 91 sil 7",
        "obbaba": "o 90 b 60 a 50 b 40 a 90",
    }
    utt = timed_utterance(specs[word])
    values = load_model(None).values_at(utt, np.array([p.centre for p in utt.phones]))
    for i, p in enumerate(utt.phones):
        if p.symbol in ("p", "b", "m"):
            assert values[i, OPEN] <= 0.05, (word, i)


def test_the_default_keeps_the_contrasts_lipreaders_see() -> None:
    got = probes(load_model(None))  # type: ignore[arg-type]
    assert got["f_opening_afa"] <= 0.25  # labiodental contact
    assert got["a_opening_tat"] >= 0.6 and got["a_jaw_tat"] >= 0.5  # open vowel
    assert got["u_protrusion_tut"] > got["i_protrusion_tit"] + 0.5  # rounded vs spread
    assert got["u_minus_i_protrusion_lupy"] > 0.1
    assert got["long_pause_opening"] < got["a_opening_before_pause"] - 0.4  # rest in a pause
    stu = timed_utterance("sil 12 s 69 t 21 u 102 sil 7")
    sta = timed_utterance("sil 12 s 69 t 21 a 113 sil 7")
    model = load_model(None)
    c = np.array([p.centre for p in stu.phones])
    assert np.all(model.values_at(stu, c)[1:3, PROT] > model.values_at(sta, c)[1:3, PROT])


@pytest.fixture(scope="module")
def shared():  # type: ignore[no-untyped-def]
    return load_corpus([SAMPLES, EXTRA])


@pytest.mark.slow
@needs_samples
@needs_extra
def test_the_shipped_default_is_the_fit_of_the_shared_data(shared) -> None:  # type: ignore[no-untyped-def]
    refit = CohenMassaro().fit(shared.training_items).params_.to_dict()
    shipped = _shipped()["learned"]["parameters"]
    assert refit.keys() == shipped.keys()
    for name in ("class_target", "key_target", "class_log_alpha", "class_log_theta_before",
                 "class_log_theta_after"):  # fmt: skip
        assert refit[name].keys() == shipped[name].keys(), name
        for k in refit[name]:
            np.testing.assert_allclose(refit[name][k], shipped[name][k], atol=1e-7, err_msg=k)
    np.testing.assert_allclose(refit["log_theta_before"], shipped["log_theta_before"], atol=1e-7)


@pytest.mark.slow
@needs_samples
@needs_extra
def test_held_out_the_fitted_model_beats_the_table_on_lip_opening_and_protrusion(shared) -> None:  # type: ignore[no-untyped-def]
    result = evaluate(shared, "cohen-massaro", by="recording")
    fitted, table = result.scores["model"], result.scores["cohen-massaro-table"]
    assert fitted is not None and table is not None and result.folds == 3
    for k in (OPEN, PROT):
        assert fitted.r[k] > table.r[k] + 0.03
        assert fitted.rmse[k] < table.rmse[k]
    # the model card quotes this very run
    quoted = default_model_info()["held_out"]["by_recording"]["scores"]
    for key, score in (("model", fitted), ("cohen-massaro-table", table)):
        for k, name in enumerate(("lip_opening", "lip_protrusion")):
            assert quoted[key][name]["r"] == pytest.approx(score.r[k], abs=1e-6)


@pytest.mark.slow
@needs_samples
@needs_extra
def test_cart_held_out_reaches_the_fitted_default_on_lip_opening(shared) -> None:  # type: ignore[no-untyped-def]
    first = evaluate(shared, CartArticulator(), by="recording", baselines=("cohen-massaro",))
    fitted = first.scores["cohen-massaro"]
    assert fitted is not None
    for cart in (None, CartArticulator(**CART_TREES)):
        result = first if cart is None else evaluate(shared, cart, by="recording", baselines=())
        model = result.scores["model"]
        assert model is not None
        assert model.r[OPEN] >= fitted.r[OPEN] - 1e-12
    # the old CART (a global tree as the last back-off) is nowhere near on this little data
    old = evaluate(shared, CartArticulator(prior="none"), by="recording", baselines=())
    assert old.scores["model"] is not None and old.scores["model"].r[OPEN] < 0.5
