"""``talkinghead evaluate CORPUS --model MODEL``: k-fold scores against two baselines."""

from __future__ import annotations

import argparse
import json

from synthesis.corpora import load_corpus
from synthesis.evaluation import evaluate
from synthesis.models import TRAINABLE
from talkinghead.commands.train import add_corpus_arguments


def run(args: argparse.Namespace) -> int:
    """Load, score, print."""
    corpus = load_corpus(args.corpus, fmt=args.format, alphabet=args.alphabet)
    result = evaluate(corpus, args.model, folds=args.folds, seed=args.seed, refit=not args.as_saved)
    if args.json:
        print(json.dumps(result.to_dict(), ensure_ascii=False))
    else:
        print(result.table())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` subcommand."""
    p = sub.add_parser(
        "evaluate",
        help="RMSE and correlation per parameter, k-fold by utterance, with baselines",
        description="Scores MODEL, the context-free mean-target baseline and the untrained "
        "Cohen-Massaro model on CORPUS (a recording file, a directory, or synthetic:N).",
    )
    add_corpus_arguments(p)
    p.add_argument(
        "--model",
        default="cart",
        help=f"a model kind to train per fold ({', '.join(sorted(TRAINABLE))}) or a model "
        f"file (its settings are retrained per fold)",
    )
    p.add_argument("--folds", type=int, default=5, help="k of k-fold by utterance (default 5)")
    p.add_argument("--seed", type=int, default=0, help="fold shuffling seed")
    p.add_argument(
        "--as-saved",
        action="store_true",
        help="score a model file as saved, without retraining (only for held-out corpora)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)
