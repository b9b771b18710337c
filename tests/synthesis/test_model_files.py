"""Model files: JSON data that loads back to the same predictions, and pickles that run nothing.

The hostile file is a real pickle whose ``__reduce__`` would create a file when unpickled; the
tests check for that file (the side effect) after every command that loads a model.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import joblib
import numpy as np
import pytest
from sklearn.tree import DecisionTreeRegressor

from synthesis.corpora import synthetic_corpus
from synthesis.corpora.synthetic import timed_utterance
from synthesis.models import (
    CartArticulator,
    CohenMassaro,
    MeanTargets,
    UntrustedModelError,
    load_model,
    save_model,
)
from synthesis.models.pruning import TreeArrays
from talkinghead.cli import main

UTT = timed_utterance("sil 100 s 70 t 30 u 100 m 60 a 120 sil 100")
MAMA = (
    "0.000 0.100 sil\n0.100 0.187 m\n0.187 0.290 a\n0.290 0.377 m\n0.377 0.480 a\n0.480 0.600 sil\n"
)


class _Touch:
    """Unpickling this calls ``Path.touch(target)``: code from the file, run by pickle."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self) -> tuple[object, tuple[Path]]:
        return (Path.touch, (self.target,))


def _evil(tmp_path: Path, name: str = "evil.joblib", protocol: int = 4) -> tuple[Path, Path]:
    """A pickle model file and the path its unpickling would create."""
    marker = tmp_path / "PWNED"
    path = tmp_path / name
    path.write_bytes(pickle.dumps(_Touch(marker), protocol=protocol))
    return path, marker


@pytest.fixture(scope="module")
def corpus():  # type: ignore[no-untyped-def]
    return synthetic_corpus(30, seed=4)


@pytest.mark.parametrize("kind", ["cohen-massaro", "cart", "cart-none", "mean-targets"])
def test_json_round_trip_gives_the_same_predictions(kind: str, corpus, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    model = {
        "cohen-massaro": lambda: CohenMassaro(),
        "cart": lambda: CartArticulator(min_occurrences=5),
        "cart-none": lambda: CartArticulator(min_occurrences=5, prior="none"),
        "mean-targets": lambda: MeanTargets(),
    }[kind]().fit(corpus.recordings)
    path = tmp_path / "model.json"
    save_model(model, path, {"note": "test"})
    data = json.loads(path.read_text(encoding="utf-8"))  # plain JSON, nothing else
    assert data["format"] == "talkinghead-model" and data["info"] == {"note": "test"}
    loaded = load_model(str(path))
    assert type(loaded) is type(model)
    np.testing.assert_array_equal(
        loaded.trajectory(UTT, 50).values, model.trajectory(UTT, 50).values
    )
    assert loaded.get_params() == model.get_params()


def test_tree_arrays_predict_as_scikit_learn_does_including_missing_values() -> None:
    rng = np.random.default_rng(3)
    X = rng.normal(size=(300, 4))
    X[rng.random(300) < 0.2, 2] = np.nan  # energy is NaN where an utterance has no audio
    y = np.where(np.isnan(X[:, 2]), 2.0, X[:, 2]) + X[:, 0] ** 2 + 0.1 * rng.normal(size=300)
    tree = DecisionTreeRegressor(min_samples_leaf=5, random_state=0).fit(X, y)
    arrays = TreeArrays.from_sklearn(tree)
    X_new = rng.normal(size=(200, 4))
    X_new[::3, 2] = np.nan
    np.testing.assert_array_equal(arrays.predict(X_new), tree.predict(X_new))
    again = TreeArrays.from_dict(json.loads(json.dumps(arrays.to_dict())))
    np.testing.assert_array_equal(again.predict(X_new), tree.predict(X_new))
    assert arrays.n_leaves == tree.get_n_leaves()
    broken = arrays.to_dict()
    broken["left"][0] = 10**6
    with pytest.raises(ValueError, match="out of range"):
        TreeArrays.from_dict(broken)


@pytest.mark.parametrize(
    ("name", "protocol", "error"),
    [
        ("evil.joblib", 4, "pickle/joblib file, which can run arbitrary code"),
        ("evil.model", 4, "pickle/joblib file"),  # told by its bytes, whatever its name
        ("evil.model", 0, "neither a talkinghead JSON model nor a pickle"),  # text pickle
    ],
)
def test_a_code_running_pickle_runs_nothing_without_trust(
    tmp_path: Path, name: str, protocol: int, error: str
) -> None:
    path, marker = _evil(tmp_path, name, protocol)
    with pytest.raises(ValueError, match=error) as info:
        load_model(str(path))
    assert isinstance(info.value, UntrustedModelError) == ("pickle/joblib" in error)
    assert not marker.exists()
    # the test can see the side effect: trusting the file runs it (and then refuses it)
    with pytest.raises(ValueError, match="holds a"):
        load_model(str(path), trust=True)
    assert marker.exists()


def _lab(tmp_path: Path) -> Path:
    labels = tmp_path / "mama.lab"
    labels.write_text(MAMA)
    return labels


@pytest.mark.parametrize(
    "command",
    [
        ["trajectory", "--labels", "{lab}", "--model", "{model}"],
        ["evaluate", "synthetic:4", "--model", "{model}", "--folds", "2"],
        ["render", "--labels", "{lab}", "--model", "{model}", "--out", "{tmp}/x.png"],
        ["say", "ahoj", "--model", "{model}"],
    ],
    ids=["trajectory", "evaluate", "render", "say"],
)
def test_commands_refuse_the_pickle_and_its_code_never_runs(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, marker = _evil(tmp_path)
    argv = [a.format(lab=_lab(tmp_path), model=path, tmp=tmp_path) for a in command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "pickle/joblib" in err and "--trust-model" in err and "Traceback" not in err
    assert not marker.exists()


def test_the_service_refuses_the_pickle_when_it_loads_its_models(tmp_path: Path) -> None:
    from talkinghead.serve.service import LiveService, ServiceOptions

    path, marker = _evil(tmp_path)
    service = LiveService(ServiceOptions(models={"evil": str(path)}))
    with pytest.raises(UntrustedModelError, match="--trust-model"):
        service.warm_up()
    assert not marker.exists()


def test_trust_model_is_explained_in_help(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("trajectory", "evaluate", "say", "render", "train", "serve"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "--trust-model" in out and "pickle/joblib" in out and "run" in out, command


def test_an_old_joblib_file_says_how_to_trust_or_convert_it(
    corpus,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],  # type: ignore[no-untyped-def]
) -> None:
    old = tmp_path / "old.joblib"
    model = MeanTargets().fit(corpus.recordings)
    joblib.dump(model, old)  # what talkinghead train wrote before JSON model files
    labels = _lab(tmp_path)
    assert main(["trajectory", "--labels", str(labels), "--model", str(old)]) == 2
    err = capsys.readouterr().err
    assert f"train --convert {old} --trust-model --out {old.with_suffix('.json')}" in err
    # trusted, it works as it did
    assert main(["trajectory", "--labels", str(labels), "--model", str(old), "--trust-model"]) == 0
    trusted_csv = capsys.readouterr().out
    # converted once, it loads without trust and gives the same trajectory
    new = tmp_path / "old.json"
    assert main(["train", "--convert", str(old), "--out", str(new)]) == 2  # still needs trust
    assert "--trust-model" in capsys.readouterr().err
    assert main(["train", "--convert", str(old), "--trust-model", "--out", str(new)]) == 0
    capsys.readouterr()
    assert main(["trajectory", "--labels", str(labels), "--model", str(new)]) == 0
    assert capsys.readouterr().out == trusted_csv


def test_an_old_cohen_massaro_pickle_upgrades_to_the_same_trajectory(tmp_path: Path) -> None:
    # The layout the old model had: per-symbol targets and one θ multiplier per parameter.
    old = CohenMassaro()
    old.targets_ = {"a": np.array([0.7, 0.0, 0.3, 0.8]), "m": np.array([0.02, 0.1, 0.0, 0.3])}
    old.theta_scale_ = np.array([1.4, 1.0, 1.0, 0.7])
    old.train_rmse_ = np.full(4, 0.1)
    old.n_frames_ = 10
    path = tmp_path / "old_cm.joblib"
    joblib.dump(old, path)
    upgraded = load_model(str(path), trust=True)
    assert isinstance(upgraded, CohenMassaro)
    # the old model by hand: table dominance with θ scaled, these targets for a and m
    from synthesis.models.cm_table import table_entry

    utt = timed_utterance("a 150 m 80 a 150")
    t = 0.19  # between a's centre (0.075) and m's (0.19): m's centre
    expected = []
    for k in range(4):
        num = den = 0.0
        for s, c in (("a", 0.075), ("m", 0.19), ("a", 0.305)):
            e = table_entry(s)
            spread = e.spread_before[k] if t < c else e.spread_after[k]
            d = e.alpha[k] * np.exp(-old.theta_scale_[k] * abs(t - c) / spread)
            num += d * old.targets_[s][k]
            den += d
        expected.append(num / den)
    np.testing.assert_allclose(upgraded.values_at(utt, np.array([t]))[0], expected, atol=1e-9)


def test_malformed_json_models_are_refused_with_the_file_named(tmp_path: Path) -> None:
    model = CohenMassaro.table()
    path = tmp_path / "m.json"
    save_model(model, path)
    data = json.loads(path.read_text())
    for change, message in (
        (lambda d: d.update(kind="neural"), "unknown model kind 'neural'"),
        (lambda d: d.update(version=99), "version 99"),
        (lambda d: d["hyperparameters"].update(evil="x"), "unknown hyperparameters"),
        (lambda d: d["learned"]["parameters"].update(key_target={"a": [1, 2]}), "4 finite"),
        (lambda d: d["learned"]["parameters"].update(exponent=1e9), "exponent"),
    ):
        bad = json.loads(json.dumps(data))
        change(bad)
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=message) as info:
            load_model(str(path))
        assert "m.json" in str(info.value)
    with pytest.raises(ValueError, match="JSON"):
        save_model(model, tmp_path / "m.joblib")
    with pytest.raises(ValueError, match="unfitted"):
        save_model(CohenMassaro(), tmp_path / "u.json")
