"""Model files: trained models as JSON data, which loading cannot turn into running code.

A model file is one JSON object::

    {"format": "talkinghead-model", "version": 1, "kind": "cohen-massaro" | "cart" |
     "mean-targets" | "acoustic", "hyperparameters": {...}, "learned": {...}, "info": {...}}

``learned`` holds numbers, strings and lists only: Cohen–Massaro parameters
(:meth:`CMParameters.to_dict`), mean targets, the audio-informed correction's weights with
its Cohen–Massaro base, and CART trees as their node arrays
(:class:`synthesis.models.pruning.TreeArrays`, predicted by the project's own code, not by an
unpickled scikit-learn object). Loading parses JSON and checks every field; it never imports
or calls anything the file names. Non-finite numbers are written as ``null``.

Pickle and joblib files (what ``train`` wrote before) can run arbitrary code when loaded, so
:func:`load_model` refuses them, without reading them as pickles, unless ``trust=True``
(``--trust-model`` on the command line); ``talkinghead train --convert OLD --trust-model --out
NEW.json`` turns a trusted old file into a JSON one once.
"""

from __future__ import annotations

import json
import math
import os
import re
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.inputs import open_regular
from synthesis.models.acoustic import CORRECTED, N_CUES, AcousticArticulator
from synthesis.models.cart import CartArticulator
from synthesis.models.cm_params import CMParameters
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.features import FeatureSpace
from synthesis.models.file_checks import (
    MAX_MODEL_NUMBER,
    PICKLE_SUFFIXES,
    looks_like_pickle,
    parse_json,
    untrusted_message,
)
from synthesis.models.mean_targets import MeanTargets
from synthesis.models.pruning import PrunedTree, TreeArrays
from synthesis.types import PARAMETERS

__all__ = [
    "ACOUSTIC_FILE",
    "DEFAULT_FILE",
    "FORMAT",
    "MAX_MODEL_FILE_BYTES",
    "MAX_MODEL_NUMBER",
    "PICKLE_SUFFIXES",
    "VERSION",
    "UntrustedModelError",
    "acoustic_default",
    "default_model",
    "default_model_info",
    "looks_like_pickle",
    "model_from_dict",
    "model_to_dict",
    "read_model_file",
    "save_model",
    "untrusted_message",
]

FORMAT = "talkinghead-model"
VERSION = 1
MAX_MODEL_FILE_BYTES = 32 * 1024 * 1024
"""Larger model files are refused before they are read or parsed. A trained model is far
smaller (CART on 300 synthetic recordings: 75 kB; the shipped default: 23 kB); parsing JSON
takes about 13 times the file's size in memory, so this bounds a load to about 0.5 GB."""

DEFAULT_FILE = "cohen_massaro_default.json"
"""The shipped default model, in ``synthesis/data/`` (its model card beside it)."""
ACOUSTIC_FILE = "acoustic_default.json"
"""The shipped audio-informed model (``cohen-massaro-audio``: the default corrected by the
recording's acoustics), in ``synthesis/data/``; the default's model card describes it."""

_NUMBER_LIST = re.compile(
    r"\[\s*((?:-?[0-9][0-9.eE+-]*|null)(?:,\s*(?:-?[0-9][0-9.eE+-]*|null))*)\s*\]"
)


class UntrustedModelError(ValueError):
    """A pickle/joblib model file was refused; the message says how to trust or convert it."""


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


def _quads(table: dict[str, Any]) -> dict[str, list[float | None]]:
    return {str(k): [_num(v) for v in np.asarray(val, dtype=float)] for k, val in table.items()}


def _floats(values: Any, what: str, n: int | None = len(PARAMETERS)) -> np.ndarray:
    """A list of numbers (``null`` -> NaN) as an array, checked."""
    if not isinstance(values, list) or (n is not None and len(values) != n):
        raise ValueError(f"{what} must be a list of {n} numbers")
    try:
        return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must hold numbers, got {values!r}") from None


# --- to data ----------------------------------------------------------------------------------


def _cm_learned(model: CohenMassaro) -> dict[str, Any]:
    return {
        "parameters": model.params_.to_dict(),
        "train_rmse": [_num(v) for v in model.train_rmse_],
        "token_r": [_num(v) for v in model.token_r_],
        "n_frames": int(model.n_frames_),
        "n_tokens": int(model.n_tokens_),
        "classes": list(model.classes_),
        "keys": list(model.keys_),
    }


def _tree_learned(model: CartArticulator) -> dict[str, Any]:
    return {
        "prior": None if model.prior_ is None else _cm_learned(model.prior_),
        "prior_hyperparameters": None if model.prior_ is None else model.prior_.get_params(),
        "vocabulary": list(model.feature_space_.vocabulary),
        "trees": [
            {
                "key": key,
                "parameter": parameter,
                "alpha": _num(t.alpha),
                "cv_mse": _num(t.cv_mse),
                "n_samples": t.n_samples,
                "tree": t.tree.to_dict(),
            }
            for (key, parameter), t in sorted(model.trees_.items())
        ],
        "phone_trees": dict(sorted(model.phone_trees_.items())),
        "fell_back": dict(sorted(model.fell_back_.items())),
        "counts": dict(sorted(model.counts_.items())),
        "skipped": int(model.skipped_),
    }


def _mean_learned(model: MeanTargets) -> dict[str, Any]:
    return {
        "targets": _quads(model.targets_),
        "group_targets": _quads(model.group_targets_),
        "global_target": None
        if model.global_target_ is None
        else [_num(v) for v in model.global_target_],
        "counts": dict(sorted(model.counts_.items())),
    }


def _acoustic_learned(model: AcousticArticulator) -> dict[str, Any]:
    base = model.base_
    if not isinstance(base, CohenMassaro):
        raise ValueError(
            f"cannot save an audio-informed model over a {type(base).__name__}; its base must "
            "be a Cohen–Massaro model"
        )
    return {
        "base": _cm_learned(base),
        "base_hyperparameters": base.get_params(),
        "corrected": list(CORRECTED),
        "weights": [[_num(v) for v in row] for row in np.asarray(model.weights_)],
        "n_frames": int(model.n_frames_),
    }


KINDS: dict[str, type] = {
    "cohen-massaro": CohenMassaro,
    "cart": CartArticulator,
    "mean-targets": MeanTargets,
    "acoustic": AcousticArticulator,
}


def model_to_dict(model: Any, info: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON object of a fitted model (``info``: free metadata kept in the file)."""
    fitted = {
        CohenMassaro: "params_",
        CartArticulator: "trees_",
        MeanTargets: "targets_",
        AcousticArticulator: "weights_",
    }
    attr = next((a for t, a in fitted.items() if isinstance(model, t)), None)
    if attr is not None and not hasattr(model, attr):
        raise ValueError(f"cannot save an unfitted {type(model).__name__}; fit it first")
    if isinstance(model, CohenMassaro):
        kind, learned = "cohen-massaro", _cm_learned(model)
    elif isinstance(model, CartArticulator):
        kind, learned = "cart", _tree_learned(model)
    elif isinstance(model, MeanTargets):
        kind, learned = "mean-targets", _mean_learned(model)
    elif isinstance(model, AcousticArticulator):
        kind, learned = "acoustic", _acoustic_learned(model)
    else:
        raise ValueError(f"cannot save a {type(model).__name__}; not an articulatory model")
    # The audio-informed model's base is an object: its parameters are in 'learned'.
    hyper = {"ridge": model.ridge} if kind == "acoustic" else model.get_params()
    return {
        "format": FORMAT,
        "version": VERSION,
        "kind": kind,
        "hyperparameters": hyper,
        "learned": learned,
        "info": info or {},
    }


def save_model(model: Any, path: str | Path, info: dict[str, Any] | None = None) -> None:
    """Write ``model`` as a JSON model file (the name must end in ``.json``)."""
    out = Path(path)
    if out.suffix.lower() != ".json":
        raise ValueError(
            f"model file {out}: models are saved as JSON data; name it {out.with_suffix('.json')}"
        )
    text = json.dumps(model_to_dict(model, info), ensure_ascii=False, indent=1, allow_nan=False)
    # One line per list of numbers (a tree's arrays, a parameter quad): readable, and small.
    text = _NUMBER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
    out.write_text(text + "\n", encoding="utf-8")


# --- from data --------------------------------------------------------------------------------


def _estimator(cls: type, hyper: Any, what: str) -> Any:
    if not isinstance(hyper, dict):
        raise ValueError(f"{what}: hyperparameters must be a JSON object")
    allowed = set(cls().get_params())
    unknown = sorted(set(hyper) - allowed)
    if unknown:
        raise ValueError(f"{what}: unknown hyperparameters {unknown}")
    for k, v in hyper.items():
        if (
            not isinstance(v, int | float | str | bool)
            and v is not None
            and not (isinstance(v, list) and all(isinstance(x, int | float) for x in v))
        ):
            raise ValueError(f"{what}: hyperparameter {k} must be a number or a string")
    return cls(**hyper)


def _cm_from(learned: Any, hyper: Any, what: str) -> CohenMassaro:
    if not isinstance(learned, dict):
        raise ValueError(f"{what}: 'learned' must be a JSON object")
    model = _estimator(CohenMassaro, hyper, what)
    params = CMParameters.from_dict(learned.get("parameters", {}))
    fitted = CohenMassaro.from_parameters(
        params,
        train_rmse=_floats(learned.get("train_rmse", [None] * 4), f"{what}: train_rmse"),
        token_r=_floats(learned.get("token_r", [None] * 4), f"{what}: token_r"),
        n_frames=int(learned.get("n_frames", 0)),
        n_tokens=int(learned.get("n_tokens", 0)),
        classes=[str(c) for c in learned.get("classes", [])],
        keys=[str(k) for k in learned.get("keys", [])],
    )
    fitted.set_params(**model.get_params())
    return fitted


def _cart_from(learned: Any, hyper: Any, what: str) -> CartArticulator:
    if not isinstance(learned, dict):
        raise ValueError(f"{what}: 'learned' must be a JSON object")
    model = _estimator(CartArticulator, hyper, what)
    prior = learned.get("prior")
    model.prior_ = (
        None
        if prior is None
        else _cm_from(prior, learned.get("prior_hyperparameters") or {}, f"{what} prior")
    )
    vocabulary = learned.get("vocabulary")
    if not isinstance(vocabulary, list) or not all(isinstance(s, str) for s in vocabulary):
        raise ValueError(f"{what}: vocabulary must be a list of phone symbols")
    model.feature_space_ = FeatureSpace(tuple(vocabulary))
    trees: dict[tuple[str, str], PrunedTree] = {}
    for k, t in enumerate(learned.get("trees", [])):
        if not isinstance(t, dict) or t.get("parameter") not in PARAMETERS:
            raise ValueError(f"{what}: tree {k} lacks a known parameter name")
        arrays = TreeArrays.from_dict(t.get("tree", {}))
        shared = not str(t["key"]).startswith("phone:")
        width = len(model.feature_space_.columns(t["parameter"], with_self=shared))
        if arrays.n_features != width:
            raise ValueError(
                f"{what}: tree {k} ({t['key']}, {t['parameter']}) expects {arrays.n_features} "
                f"features, the vocabulary gives {width}"
            )
        alpha = t.get("alpha")
        cv = t.get("cv_mse")
        trees[(str(t["key"]), t["parameter"])] = PrunedTree(
            arrays,
            float("inf") if alpha is None else float(alpha),
            float("nan") if cv is None else float(cv),
            int(t.get("n_samples", 0)),
        )
    model.trees_ = trees
    for name in ("phone_trees", "fell_back"):
        table = learned.get(name, {})
        if not isinstance(table, dict) or not all(
            isinstance(a, str) and isinstance(b, str) for a, b in table.items()
        ):
            raise ValueError(f"{what}: {name} must map phone symbols to tree names")
    model.phone_trees_ = dict(learned.get("phone_trees", {}))
    model.fell_back_ = dict(learned.get("fell_back", {}))
    model.counts_ = {str(s): int(c) for s, c in learned.get("counts", {}).items()}
    model.skipped_ = int(learned.get("skipped", 0))
    return model


def _mean_from(learned: Any, hyper: Any, what: str) -> MeanTargets:
    if not isinstance(learned, dict):
        raise ValueError(f"{what}: 'learned' must be a JSON object")
    model = _estimator(MeanTargets, hyper, what)
    model.targets_ = {
        str(s): _floats(v, f"{what}: target {s}") for s, v in learned.get("targets", {}).items()
    }
    model.group_targets_ = {
        str(g): _floats(v, f"{what}: group target {g}")
        for g, v in learned.get("group_targets", {}).items()
    }
    glob = learned.get("global_target")
    model.global_target_ = None if glob is None else _floats(glob, f"{what}: global_target")
    model.counts_ = {str(s): int(c) for s, c in learned.get("counts", {}).items()}
    return model


def _acoustic_from(learned: Any, hyper: Any, what: str) -> AcousticArticulator:
    if not isinstance(learned, dict):
        raise ValueError(f"{what}: 'learned' must be a JSON object")
    if not isinstance(hyper, dict) or set(hyper) - {"ridge"}:
        raise ValueError(f"{what}: an audio-informed model's only hyperparameter is ridge")
    if learned.get("corrected") != list(CORRECTED):
        raise ValueError(f"{what}: corrected must be {list(CORRECTED)}")
    rows = learned.get("weights")
    width = 1 + len(CORRECTED) + N_CUES
    if not isinstance(rows, list) or len(rows) != width:
        raise ValueError(f"{what}: weights must be {width} rows of {len(CORRECTED)} numbers")
    weights = np.stack(
        [_floats(r, f"{what}: weights[{i}]", len(CORRECTED)) for i, r in enumerate(rows)]
    )
    if not np.all(np.isfinite(weights)):
        raise ValueError(f"{what}: weights must be finite numbers")
    base = _cm_from(learned.get("base"), learned.get("base_hyperparameters") or {}, f"{what} base")
    ridge = hyper.get("ridge", 0.1)
    if not isinstance(ridge, int | float) or not ridge >= 0:
        raise ValueError(f"{what}: ridge must be a number >= 0, got {ridge!r}")
    model = AcousticArticulator(base, float(ridge))
    model.base_ = base
    model.weights_ = weights
    model.n_frames_ = int(learned.get("n_frames", 0))
    return model


def model_from_dict(data: Any, what: str = "model") -> Any:
    """A ready model from the JSON object of :func:`model_to_dict`; ``ValueError`` names the
    bad field (``what`` names the file in the message)."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f'{what} is not a talkinghead model file (no "format": "{FORMAT}")')
    if data.get("version") != VERSION:
        raise ValueError(
            f"{what} has model file version {data.get('version')!r}; this talkinghead reads "
            f"version {VERSION}"
        )
    kind = data.get("kind")
    readers = {
        "cohen-massaro": _cm_from,
        "cart": _cart_from,
        "mean-targets": _mean_from,
        "acoustic": _acoustic_from,
    }
    if kind not in readers:
        raise ValueError(f"{what}: unknown model kind {kind!r}; known: {', '.join(readers)}")
    try:
        return readers[kind](data.get("learned"), data.get("hyperparameters", {}), what)
    except (TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"{what}: malformed {kind} model ({type(exc).__name__}: {exc})") from None
    except ValueError as exc:
        if str(exc).startswith(what):
            raise
        raise ValueError(f"{what}: {exc}") from None


def read_model_file(path: str | Path, trust: bool = False) -> Any:
    """The model in ``path``: a JSON model file, or with ``trust`` a legacy pickle/joblib.

    Raises :class:`UntrustedModelError` for a pickle without ``trust`` (nothing in the file
    is executed) and ``ValueError`` naming the file for anything else that is not a model.
    """
    p = Path(path)
    try:
        with open_regular(p) as f:  # a FIFO or a device is refused, never waited on
            size = os.fstat(f.fileno()).st_size
            if size > MAX_MODEL_FILE_BYTES:
                raise ValueError(
                    f"model file {p} is {size} bytes, over the limit of {MAX_MODEL_FILE_BYTES} "
                    "(MAX_MODEL_FILE_BYTES); a trained model is a few MB at most"
                )
            raw = f.read(MAX_MODEL_FILE_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"model file {p} cannot be read: {exc.strerror}") from None
    if len(raw) > MAX_MODEL_FILE_BYTES:  # it grew after the size check
        raise ValueError(f"model file {p} is over the limit of {MAX_MODEL_FILE_BYTES} bytes")
    data = parse_json(raw, f"model file {p}")
    if data is not None:
        return model_from_dict(data, f"model file {p}")
    if not trust:
        if looks_like_pickle(p, raw[:8]):
            raise UntrustedModelError(untrusted_message(p))
        raise ValueError(
            f"model file {p} is neither a talkinghead JSON model nor a pickle; write one with "
            f"talkinghead train CORPUS --out MODEL.json"
        )
    from synthesis.models.legacy import load_trusted_pickle

    return load_trusted_pickle(p)


@cache
def _shipped(name: str) -> dict[str, Any]:
    """The JSON object of the shipped model file ``name`` in ``synthesis/data/``."""
    text = resources.files("synthesis").joinpath("data", name).read_text("utf-8")
    data: dict[str, Any] = json.loads(text)
    return data


def _default_data() -> dict[str, Any]:
    return _shipped(DEFAULT_FILE)


def default_model() -> CohenMassaro:
    """The shipped default Cohen–Massaro model (a fresh object each call)."""
    model = model_from_dict(_default_data(), f"the shipped default model {DEFAULT_FILE}")
    if not isinstance(model, CohenMassaro):  # pragma: no cover  (the file is ours)
        raise ValueError(f"the shipped default model {DEFAULT_FILE} is not a Cohen–Massaro model")
    return model


def default_model_info() -> dict[str, Any]:
    """The ``info`` block of the shipped default (training data, held-out scores)."""
    info = _default_data().get("info", {})
    return dict(info) if isinstance(info, dict) else {}


def acoustic_default() -> AcousticArticulator:
    """The shipped audio-informed model (``cohen-massaro-audio``; a fresh object each call)."""
    what = f"the shipped audio-informed model {ACOUSTIC_FILE}"
    model = model_from_dict(_shipped(ACOUSTIC_FILE), what)
    if not isinstance(model, AcousticArticulator):  # pragma: no cover  (the file is ours)
        raise ValueError(f"the shipped model {ACOUSTIC_FILE} is not an audio-informed model")
    return model
