"""Articulatory synthesis speed and memory.

Measures, on this machine:

- trajectory synthesis for 10 s of speech (a deterministic synthetic phone string, about
  100 phones) with the default Cohen–Massaro model, a trained CART model and the mean-target
  baseline, at 25 and 100 fps (median of repeats), and the real-time factor (synthesis time /
  10 s);
- CART training time on a 500-utterance synthetic corpus (the known-rule corpus of
  ``synthesis.corpora.synthetic``);
- memory: the tracemalloc peak of one 10 s synthesis per model, and the process's peak RSS
  after training.

Prints a table, then the figures as one JSON line (the last line).
Run: ``.venv/bin/python benchmarks/bench_synthesis.py``
"""

from __future__ import annotations

import json
import resource
import statistics
import time
import tracemalloc

from synthesis.corpora import synthetic_corpus
from synthesis.corpora.synthetic import CONSONANTS, VOWELS, timed_utterance
from synthesis.models import CartArticulator, CohenMassaro, MeanTargets
from synthesis.types import Utterance

SPEECH_SECONDS = 10.0
TRAIN_UTTERANCES = 500
REPEATS = 7


def ten_seconds() -> Utterance:
    """~10 s of CV syllables with a pause every few words, deterministic."""
    spec: list[tuple[str, float]] = [("sil", 200.0)]
    total, k = 200.0, 0
    while total < SPEECH_SECONDS * 1000 - 400:
        c, v = CONSONANTS[k % len(CONSONANTS)], VOWELS[(3 * k) % len(VOWELS)]
        spec += [(c, 70.0), (v, 110.0)]
        total += 180.0
        if k % 9 == 8:
            spec.append(("sil", 250.0))
            total += 250.0
        k += 1
    spec.append(("sil", SPEECH_SECONDS * 1000 - total))
    return timed_utterance(spec)


def timed(fn: object, repeats: int = REPEATS) -> float:
    """Median wall time of ``fn()`` in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    utt = ten_seconds()
    corpus = synthetic_corpus(TRAIN_UTTERANCES, seed=0)
    t0 = time.perf_counter()
    cart = CartArticulator().fit(corpus.recordings)
    train_s = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    models = {
        "cohen_massaro": CohenMassaro.default(),
        "cart": cart,
        "mean_targets": MeanTargets.default(),
    }
    figures: dict[str, object] = {
        "speech_s": round(utt.duration, 3),
        "phones": len(utt.phones),
        "cart_train_s": round(train_s, 3),
        "cart_train_utterances": TRAIN_UTTERANCES,
        "cart_train_occurrences": int(sum(cart.counts_.values())),
        "cart_trees": len(cart.trees_),
        "peak_rss_mb_after_training": round(rss_mb, 1),
    }
    for name, model in models.items():
        for fps in (25.0, 100.0):
            seconds = timed(lambda m=model, f=fps: m.trajectory(utt, fps=f))
            figures[f"{name}_{int(fps)}fps_s"] = round(seconds, 5)
            figures[f"{name}_{int(fps)}fps_rtf"] = round(seconds / utt.duration, 6)
        tracemalloc.start()
        model.trajectory(utt, fps=100.0)
        figures[f"{name}_100fps_peak_kib"] = round(tracemalloc.get_traced_memory()[1] / 1024, 1)
        tracemalloc.stop()
    figures["cart_vs_cm_25fps"] = round(
        float(figures["cart_25fps_s"]) / float(figures["cohen_massaro_25fps_s"]),
        3,  # type: ignore[arg-type]
    )
    print(f"10 s of speech ({figures['phones']} phones), median of {REPEATS}:")
    for name in models:
        print(
            f"  {name:<14} 25 fps {figures[f'{name}_25fps_s']:.4f} s   "
            f"100 fps {figures[f'{name}_100fps_s']:.4f} s   "
            f"peak {figures[f'{name}_100fps_peak_kib']} KiB"
        )
    print(
        f"CART training on {TRAIN_UTTERANCES} utterances "
        f"({figures['cart_train_occurrences']} occurrences, {figures['cart_trees']} trees): "
        f"{train_s:.2f} s; peak RSS {rss_mb:.0f} MB"
    )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
