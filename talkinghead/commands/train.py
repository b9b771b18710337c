"""``talkinghead train CORPUS --out MODEL``: fit an articulatory model to a corpus."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.corpora import FORMATS, load_corpus
from synthesis.corpora.labels import ALPHABETS
from synthesis.models import TRAINABLE, CartArticulator, CohenMassaro, save_model
from synthesis.types import PARAMETERS


def summary(model: Any) -> dict[str, Any]:
    """What a fitted model learned, JSON-ready."""
    if isinstance(model, CartArticulator):
        report = model.report()
        return {
            "model": "cart",
            "phones": report["phones"],
            "occurrences": report["occurrences"],
            "own_trees": len(report["own_trees"]),
            "n_fell_back": report["n_fell_back"],
            "fell_back": report["fell_back"],
            "parameters": {
                p: {
                    "cv_rmse": v["cv_rmse"],
                    "trees": len(v["trees"]),
                    "total_leaves": v["total_leaves"],
                    "alphas": [t["alpha"] for t in v["trees"].values()],
                    "tree_sizes": {k: t["leaves"] for k, t in v["trees"].items()},
                }
                for p, v in report["parameters"].items()
            },
        }
    if isinstance(model, CohenMassaro):
        return {
            "model": "cohen-massaro",
            "phones": len(model.targets_),
            "frames": model.n_frames_,
            "theta_scale": dict(zip(PARAMETERS, map(float, model.theta_scale_), strict=True)),
            "train_rmse": dict(zip(PARAMETERS, map(float, model.train_rmse_), strict=True)),
        }
    return {"model": "mean-targets", "phones": len(model.targets_), "counts": model.counts_}


def _text(info: dict[str, Any]) -> str:
    lines = [f"trained {info['model']} on {info.get('phones')} phones"]
    if info["model"] == "cart":
        lines[0] += (
            f", {info['occurrences']} occurrences: {info['own_trees']} phones with their own "
            f"trees, {info['n_fell_back']} fell back to a class or the global tree"
        )
        for p, v in info["parameters"].items():
            alphas = [a for a in v["alphas"] if a is not None]
            rng = f"{min(alphas):.2e}..{max(alphas):.2e}" if alphas else "n/a"
            cv = "n/a" if v["cv_rmse"] is None else f"{v['cv_rmse']:.4f}"
            lines.append(
                f"  {p:<16} trees {v['trees']:>3}  leaves {v['total_leaves']:>4}  "
                f"alpha {rng}  CV rmse {cv}"
            )
    elif info["model"] == "cohen-massaro":
        for p in PARAMETERS:
            lines.append(
                f"  {p:<16} theta x{info['theta_scale'][p]:.2f}  "
                f"train rmse {info['train_rmse'][p]:.4f}"
            )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Load the corpus, fit, save, report."""
    corpus = load_corpus(args.corpus, fmt=args.format, alphabet=args.alphabet)
    if args.model == "cart":
        model: Any = CartArticulator(
            min_samples_leaf=args.min_samples_leaf, min_occurrences=args.min_occurrences
        )
    else:
        model = TRAINABLE[args.model]()
    model.fit(corpus.recordings)
    out = Path(args.out)
    save_model(model, out)
    info = summary(model)
    info["out"] = str(out)
    info["recordings"] = len(corpus)
    info["notes"] = list(corpus.notes)
    if args.json:
        print(json.dumps(info, ensure_ascii=False, default=_json_default))
    else:
        print(_text(info))
        print(f"saved to {out} ({len(corpus)} recordings)")
        for note in corpus.notes:
            print(f"note: {note}")
    return 0


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def add_corpus_arguments(p: argparse.ArgumentParser) -> None:
    """CORPUS and the options that say how to read it (shared by train and evaluate)."""
    p.add_argument("corpus", help="recording file, directory, or synthetic:N[:SEED]")
    p.add_argument(
        "--format", choices=sorted(FORMATS), help="recording format (default: by extension)"
    )
    p.add_argument("--alphabet", default="auto", choices=ALPHABETS, help="label alphabet")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``train`` subcommand."""
    p = sub.add_parser(
        "train",
        help="fit an articulatory model (CART by default) to a corpus",
        description="CORPUS: a recording file (.mat .txy .ema .csv), a directory of them, "
        "or synthetic:N[:SEED]; see synthesis.corpora.",
    )
    add_corpus_arguments(p)
    p.add_argument("--out", required=True, help="model file to write (joblib)")
    p.add_argument("--model", default="cart", choices=sorted(TRAINABLE), help="model kind")
    p.add_argument("--min-samples-leaf", type=int, default=5, help="CART N_min (default 5)")
    p.add_argument(
        "--min-occurrences", type=int, default=20, help="CART: fewer -> class tree (default 20)"
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)
