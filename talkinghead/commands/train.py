"""``talkinghead train CORPUS --out MODEL``: fit an articulatory model to a corpus."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.corpora import FORMATS, load_corpus
from synthesis.corpora.labels import ALPHABETS
from synthesis.models import (
    TRAINABLE,
    TRUST_HELP,
    CartArticulator,
    CohenMassaro,
    MeanTargets,
    load_model,
    save_model,
)
from synthesis.types import PARAMETERS
from talkinghead.progress import working


def summary(model: Any) -> dict[str, Any]:
    """What a fitted model learned, JSON-ready."""
    if isinstance(model, CartArticulator):
        report = model.report()
        return {
            "model": "cart",
            "prior": report["prior"],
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
        params = model.params_
        return {
            "model": "cohen-massaro",
            "phones": len(model.keys_),
            "classes": len(model.classes_),
            "frames": model.n_frames_,
            "tokens": model.n_tokens_,
            "theta_before_scale": _per_parameter(np.exp(params.log_theta_before)),
            "theta_after_scale": _per_parameter(np.exp(params.log_theta_after)),
            "train_rmse": _per_parameter(model.train_rmse_),
            "token_r": _per_parameter(model.token_r_),
        }
    return {"model": "mean-targets", "phones": len(model.targets_), "counts": model.counts_}


def _per_parameter(values: Any) -> dict[str, float | None]:
    return {
        p: (float(v) if np.isfinite(v) else None) for p, v in zip(PARAMETERS, values, strict=True)
    }


def _text(info: dict[str, Any]) -> str:
    lines = [f"trained {info['model']} on {info.get('phones')} phones"]
    if info["model"] == "cart":
        lines[0] += (
            f", {info['occurrences']} occurrences: {info['own_trees']} phones with their own "
            f"trees, {info['n_fell_back']} fell back to a class tree or "
            f"{'the global tree' if info['prior'] == 'none' else 'the Cohen-Massaro prior'}"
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
        lines[0] += (
            f" in {info['classes']} classes, {info['frames']} frames and {info['tokens']} "
            f"vowel-midpoint tokens"
        )
        for p in PARAMETERS:
            rmse, r = info["train_rmse"][p], info["token_r"][p]
            lines.append(
                f"  {p:<16} theta x{info['theta_before_scale'][p]:.2f} before, "
                f"x{info['theta_after_scale'][p]:.2f} after  train rmse "
                f"{'n/a' if rmse is None else f'{rmse:.4f}'}  token r "
                f"{'n/a' if r is None else f'{r:.3f}'}"
            )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Load the corpus, fit, save, report (or, with ``--convert``, rewrite a model file)."""
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(
            f"--out {out}: model files are JSON data; name it {out.with_suffix('.json')}"
        )
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: directory {out.parent} does not exist")
    if args.convert is not None:
        if args.corpus:
            raise ValueError(
                "give either CORPUS (to train) or --convert OLD (to convert), not both"
            )
        model = load_model(args.convert, trust=args.trust_model)
        if not isinstance(model, CartArticulator | CohenMassaro | MeanTargets):
            raise ValueError(f"--convert {args.convert}: not a trained model file")
        save_model(model, out, {"converted_from": Path(args.convert).name})
        print(f"converted {args.convert} to {out} (JSON model file)")
        return 0
    if not args.corpus:
        raise ValueError("give CORPUS to train on (or --convert OLD to convert a model file)")
    with working("train", f"loading {' '.join(args.corpus)}"):
        corpus = load_corpus(args.corpus, fmt=args.format, alphabet=args.alphabet)
    if args.model == "cart":
        model = CartArticulator(
            min_samples_leaf=args.min_samples_leaf,
            min_occurrences=args.min_occurrences,
            prior=args.prior,
        )
    else:
        model = TRAINABLE[args.model]()
    items = corpus.training_items if args.model != "mean-targets" else corpus.recordings
    with working("train", f"fitting {args.model} to {len(corpus)} recordings"):
        model.fit(items)
    data = {
        "recordings": [r.name for r in corpus],
        "token_sets": {t.speaker: len(t) for t in corpus.token_sets},
        "speakers": list(corpus.speakers),
        "notes": list(corpus.notes),
    }
    save_model(model, out, data)
    info = summary(model)
    info["out"] = str(out)
    info["recordings"] = len(corpus)
    info["vowel_tokens"] = sum(len(t) for t in corpus.token_sets)
    info["notes"] = list(corpus.notes)
    if args.json:
        print(json.dumps(info, ensure_ascii=False, default=_json_default))
    else:
        print(_text(info))
        print(f"saved to {out} ({len(corpus)} recordings, {info['vowel_tokens']} vowel tokens)")
        for note in corpus.notes:
            print(f"note: {note}")
    return 0


def _json_default(obj: object) -> object:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def add_corpus_arguments(p: argparse.ArgumentParser, nargs: str = "+") -> None:
    """CORPUS and the options that say how to read it (shared by train and evaluate)."""
    p.add_argument(
        "corpus",
        nargs=nargs,
        help="recording files, directories (loaded as one corpus), or synthetic:N[:SEED]",
    )
    p.add_argument(
        "--format", choices=sorted(FORMATS), help="recording format (default: by extension)"
    )
    p.add_argument("--alphabet", default="auto", choices=ALPHABETS, help="label alphabet")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``train`` subcommand."""
    p = sub.add_parser(
        "train",
        help="fit an articulatory model (CART by default) to a corpus",
        description="CORPUS: recording files (.mat .txy .ema .csv, or a vowel-midpoint .csv "
        "table), directories of them, or synthetic:N[:SEED]; see synthesis.corpora. The model "
        "is written as JSON data (numbers only), which loading cannot turn into running code.",
    )
    add_corpus_arguments(p, nargs="*")
    p.add_argument("--out", required=True, help="model file to write (MODEL.json: data only)")
    p.add_argument("--model", default="cart", choices=sorted(TRAINABLE), help="model kind")
    p.add_argument(
        "--prior",
        default="cohen-massaro",
        choices=("cohen-massaro", "none"),
        help="CART: what rare phones back off to last: a Cohen-Massaro model fitted on the "
        "same data (default) or one global tree (paper 5.1)",
    )
    p.add_argument(
        "--convert",
        metavar="OLD",
        help="instead of training, rewrite the model file OLD (an old pickle/joblib file: "
        "needs --trust-model) as a JSON model file",
    )
    p.add_argument("--trust-model", action="store_true", help=TRUST_HELP)
    p.add_argument("--min-samples-leaf", type=int, default=5, help="CART N_min (default 5)")
    p.add_argument(
        "--min-occurrences", type=int, default=20, help="CART: fewer -> class tree (default 20)"
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)
