"""Trusted legacy model files: the pickles ``talkinghead train`` wrote before JSON models.

Only reached with ``trust=True`` (``--trust-model``): unpickling runs whatever the file says.
The objects of those files have the attribute layout of the models at the time; this module
turns them into today's models (same predictions) so they can be used or converted to JSON:

- Cohen–Massaro: per-symbol targets ``targets_`` and one θ multiplier per parameter
  ``theta_scale_`` become key-target adjustments and global log-θ shifts of the unmapped table;
- CART: each scikit-learn tree becomes :class:`TreeArrays`; it has no prior (``prior="none"``);
- mean targets: unchanged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from synthesis.models.cart import CartArticulator
from synthesis.models.cm_params import CMParameters
from synthesis.models.cm_table import table_entry
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.mean_targets import MeanTargets
from synthesis.models.pruning import PrunedTree, TreeArrays


def _upgrade_cm(model: CohenMassaro) -> CohenMassaro:
    if hasattr(model, "params_"):
        return model
    targets = getattr(model, "targets_", {})
    scale = np.log(np.asarray(getattr(model, "theta_scale_", np.ones(4)), dtype=float))
    params = CMParameters(
        mapped=False,
        exponent=float(getattr(model, "exponent", 1.0)),
        key_target={
            s: tuple(np.asarray(t) - np.asarray(table_entry(s).target)) for s, t in targets.items()
        },
        log_theta_before=tuple(scale),
        log_theta_after=tuple(scale),
    )
    return CohenMassaro.from_parameters(
        params,
        train_rmse=getattr(model, "train_rmse_", [np.nan] * 4),
        n_frames=getattr(model, "n_frames_", 0),
    )


def _upgrade_cart(model: CartArticulator) -> CartArticulator:
    if "prior" not in model.__dict__:
        model.prior = "none"
    if not hasattr(model, "prior_"):
        model.prior_ = None
    for key, tree in list(model.trees_.items()):
        if not isinstance(tree.tree, TreeArrays):
            arrays = TreeArrays.from_sklearn(tree.tree)
            model.trees_[key] = PrunedTree(arrays, tree.alpha, tree.cv_mse, tree.n_samples)
    return model


def load_trusted_pickle(path: Path) -> Any:
    """Unpickle (joblib) a model file the user trusts, and bring it up to date."""
    import joblib

    try:
        model = joblib.load(path)
    except Exception as exc:  # joblib/pickle raise many types for a foreign file
        raise ValueError(
            f"model file {path} cannot be loaded ({type(exc).__name__}: {exc}); it must be "
            f"written by talkinghead train"
        ) from None
    if isinstance(model, CohenMassaro):
        return _upgrade_cm(model)
    if isinstance(model, CartArticulator):
        return _upgrade_cart(model)
    if isinstance(model, MeanTargets):
        return model
    raise ValueError(f"model file {path} holds a {type(model).__name__}, not an articulatory model")
