"""``talkinghead evaluate CORPUS --model MODEL``: held-out scores against the baselines."""

from __future__ import annotations

import argparse
import json
from typing import Any

from synthesis.corpora import load_corpus
from synthesis.evaluation import BY, evaluate
from synthesis.models import NAMED, TRAINABLE, TRUST_HELP, load_model
from talkinghead.commands.train import add_corpus_arguments
from talkinghead.progress import working


def run(args: argparse.Namespace) -> int:
    """Load, score, print."""
    if args.folds < 2:
        raise ValueError(f"--folds must be at least 2, got {args.folds}")
    model: object = args.model
    as_saved = args.as_saved
    if args.model in NAMED and (as_saved or args.model not in TRAINABLE):
        # A ready model by name (the table, or the shipped default as saved): no training.
        model, as_saved = load_model(args.model), True
    with working("evaluate", f"loading {' '.join(args.corpus)}"):
        corpus = load_corpus(args.corpus, fmt=args.format, alphabet=args.alphabet)
    with working("evaluate", f"scoring {args.model} on {len(corpus)} recordings"):
        result = _score(args, corpus, model, as_saved)
    if args.json:
        print(json.dumps(result.to_dict(), ensure_ascii=False))
    else:
        print(result.table())
    return 0


def _score(args: argparse.Namespace, corpus: Any, model: object, as_saved: bool) -> Any:
    """``model`` scored on ``corpus``: as saved (a ready model), or refitted fold by fold."""
    if not isinstance(model, str):
        from synthesis.evaluation import score_as_saved

        result = score_as_saved(
            corpus, model, args.model, by=args.by, folds=args.folds, seed=args.seed
        )
    else:
        result = evaluate(
            corpus,
            model,
            folds=args.folds,
            seed=args.seed,
            refit=not as_saved,
            by=args.by,
            trust=args.trust_model,
        )
    return result


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` subcommand."""
    p = sub.add_parser(
        "evaluate",
        help="RMSE and correlation per parameter on held-out data, with baselines",
        description="Scores MODEL, the Cohen-Massaro model fitted per fold, the hand table "
        "(cohen-massaro-table) and the context-free mean-target baseline on CORPUS (recording "
        "files, directories, or synthetic:N), each on data its fit did not see.",
    )
    add_corpus_arguments(p)
    p.add_argument(
        "--model",
        default="cart",
        help=f"a model kind to train per fold ({', '.join(sorted(TRAINABLE))}), a ready model "
        f"(cohen-massaro-table), or a model file (its settings are retrained per fold)",
    )
    p.add_argument(
        "--by",
        choices=BY,
        help="hold out one recording or one speaker at a time (default: k-fold by utterance)",
    )
    p.add_argument("--folds", type=int, default=5, help="k of k-fold by utterance (default 5)")
    p.add_argument("--seed", type=int, default=0, help="fold shuffling seed")
    p.add_argument(
        "--as-saved",
        action="store_true",
        help="score a model file (or cohen-massaro, the shipped default) as saved, without "
        "retraining (only fair for data it was not trained on)",
    )
    p.add_argument("--trust-model", action="store_true", help=TRUST_HELP)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)
