"""Generic CSV recordings: marker tracks through PCA and naming, parameter tracks, labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthesis.corpora import load_corpus
from synthesis.corpora.pca import MarkerBasis
from synthesis.corpora.synthetic import timed_utterance
from synthesis.frontend import write_label_file
from synthesis.models.base import phone_times
from synthesis.models.knots import centre_knots, interpolate
from synthesis.types import PARAMETERS, Trajectory

MARKERS = ("ul", "ll", "chin", "lc", "rc")
# Per-phone targets that move each parameter with its own phones, so the four are separable:
# opening by vowels vs bilabials, protrusion by u ʃ vs i, upper lip by f v, jaw by a vs i u s.
TARGETS = {
    "sil": (0.2, 0.0, 0.2, 0.4), "p": (0.0, 0.0, 0.0, 0.4), "m": (0.0, 0.0, 0.0, 0.4),
    "f": (0.2, 0.0, 1.0, 0.4), "v": (0.2, 0.0, 1.0, 0.4), "s": (0.5, 0.0, 0.2, 0.0),
    "t": (0.5, 0.0, 0.2, 0.5), "a": (1.0, 0.0, 0.2, 1.0), "i": (1.0, -1.0, 0.2, 0.0),
    "u": (1.0, 1.0, 0.2, 0.0), "ʃ": (0.5, 1.0, 0.2, 0.5), "e": (1.0, -0.3, 0.2, 0.5),
}  # fmt: skip
# Marker displacement (mm) per unit of each parameter; x anterior, y lateral, z vertical.
LOADINGS = np.zeros((4, len(MARKERS), 3))
LOADINGS[0, 1, 2], LOADINGS[0, 0, 2] = -9.0, 1.5  # opening: lower lip down, upper lip up
LOADINGS[1, 0, 0] = LOADINGS[1, 1, 0] = 5.0  # protrusion: lips forward ...
LOADINGS[1, 3, 1], LOADINGS[1, 4, 1] = -4.0, 4.0  # ... corners inwards
LOADINGS[2, 0, 2] = 5.0  # upper lip raise
LOADINGS[3, 2, 2] = -12.0  # jaw: chin down
REST = np.array([[10, 0, 10], [9, 0, -10], [0, 0, -40], [5, 25, 0], [5, -25, 0]], float)


def _write_recordings(folder: Path, n: int, seed: int, label_suffix: str = ".lab") -> list:  # type: ignore[type-arg]
    rng = np.random.default_rng(seed)
    truths = []
    symbols = [s for s in TARGETS if s != "sil"]
    for k in range(n):
        spec = [("sil", 200.0)] + [
            (str(rng.choice(symbols)), rng.uniform(60, 140)) for _ in range(25)
        ]
        utt = timed_utterance([*spec, ("sil", 200.0)])
        pt = phone_times(utt)
        kt, kv = centre_knots(pt, np.array([TARGETS[s] for s in pt.symbols]))
        times = np.arange(0.0, utt.duration, 0.01)
        params = interpolate(kt, kv, times)
        frames = REST[None] + np.einsum("np,pmd->nmd", params, LOADINGS)
        frames += rng.normal(0.0, 0.1, size=frames.shape)
        stem = folder / f"spk1_{k:02d}"
        header = "t," + ",".join(f"{m}_{a}" for m in MARKERS for a in "xyz")
        rows = [
            ",".join(f"{v:.5f}" for v in (t, *f.reshape(-1)))
            for t, f in zip(times, frames, strict=True)
        ]
        stem.with_suffix(".csv").write_text(header + "\n" + "\n".join(rows) + "\n")
        write_label_file(utt.phones, stem.with_suffix(label_suffix))
        truths.append(params)
    return truths


def test_pca_names_the_four_components_from_the_phones(tmp_path: Path) -> None:
    truths = _write_recordings(tmp_path, 6, seed=0)
    corpus = load_corpus(tmp_path)
    basis = corpus.normalization["spk1:pca"]
    assert isinstance(basis, MarkerBasis)
    assert basis.explained_variance_ratio.sum() > 0.99  # four factors made the data
    assert np.all(basis.alignment > 0.9)
    recovered = np.concatenate([r.measured.values for r in corpus])
    true = np.concatenate(truths)
    corr = np.corrcoef(recovered.T, true.T)[:4, 4:]  # recovered (rows) vs true (columns)
    for k, name in enumerate(PARAMETERS):
        assert corr[k, k] > 0.85, (name, corr)
        assert int(np.argmax(np.abs(corr[k]))) == k, (name, corr)  # named right, sign right


def test_basis_maps_parameters_back_to_markers(tmp_path: Path) -> None:
    _write_recordings(tmp_path, 3, seed=1)
    basis = load_corpus(tmp_path).normalization["spk1:pca"]
    assert isinstance(basis, MarkerBasis)
    raw = np.array([[1.0, -2.0, 0.5, 3.0], [0.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(basis.transform(basis.inverse(raw)), raw, atol=1e-9)
    np.testing.assert_allclose(basis.inverse(np.zeros((1, 4)))[0], basis.mean)


def test_textgrid_labels_and_parameter_csv(tmp_path: Path) -> None:
    _write_recordings(tmp_path, 2, seed=2, label_suffix=".TextGrid")
    assert len(load_corpus(tmp_path)) == 2
    # a parameter CSV is taken as normalized, without PCA or renormalization
    utt = timed_utterance("sil 100 m 80 a 120 sil 100")
    traj = Trajectory(
        np.array([0.0, 0.2, 0.4]), np.array([[0.0, 0, 0, 0], [0.5, 0.1, 0.2, 0.3], [0.2, 0, 0, 0]])
    )
    (tmp_path / "params").mkdir()
    traj.to_csv(tmp_path / "params" / "x.csv")
    write_label_file(utt.phones, tmp_path / "params" / "x.lab")
    rec = load_corpus(tmp_path / "params" / "x.csv")[0]
    np.testing.assert_allclose(rec.measured.values, traj.values)
    assert rec.raw_units == "normalized"


def test_bad_csv_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "a_1.csv"
    bad.write_text("t,foo,bar\n0,1,2\n")
    write_label_file(timed_utterance("a 100").phones, tmp_path / "a_1.lab")
    with pytest.raises(ValueError, match=r"a_1\.csv.*foo"):
        load_corpus(bad)
    unlabelled = tmp_path / "b_1.csv"
    unlabelled.write_text("t,ul_x,ul_y\n0,1,2\n")
    with pytest.raises(ValueError, match=r"b_1\.lab"):
        load_corpus(unlabelled)
    mixed = tmp_path / "c_1.csv"
    mixed.write_text("t,ul_x,ul_y,ll_x\n0,1,2,3\n")
    write_label_file(timed_utterance("a 100").phones, tmp_path / "c_1.lab")
    with pytest.raises(ValueError, match="same axes"):
        load_corpus(mixed)
