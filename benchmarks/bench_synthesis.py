"""Articulatory synthesis speed and memory.

Measures, on this machine:

- trajectory synthesis for 10 s of speech (a deterministic synthetic phone string, about
  100 phones) with the default Cohen–Massaro model (fitted, shipped as data), the hand table
  (``cohen_massaro_table``), a trained CART model and the mean-target baseline, at 25 and 100
  fps (median of repeats), and the real-time factor (synthesis time / 10 s);
- CART training time on a 500-utterance synthetic corpus (the known-rule corpus of
  ``synthesis.corpora.synthetic``): ``cart_train_s`` includes fitting its Cohen–Massaro prior
  (``cm_fit_500_s``, measured alone too), ``cart_none_train_s`` is the paper-style CART with a
  global tree and no prior, in the same run;
- Cohen–Massaro fitting: on the shared real data (3 recordings + 945 vowel tokens, what the
  default is fitted on; ``null`` where ``../shared`` is absent) and on the 500 utterances;
- model files: the trained CART as JSON, its size and its load time; the default's load time;
- memory: the tracemalloc peak of one 10 s synthesis per model, and the process's peak RSS
  after training.

Prints a table, then the figures as one JSON line (the last line).
Run: ``.venv/bin/python benchmarks/bench_synthesis.py``
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

from envelope import emit

from synthesis.corpora import load_corpus, synthetic_corpus
from synthesis.corpora.synthetic import CONSONANTS, VOWELS, timed_utterance
from synthesis.models import CartArticulator, CohenMassaro, MeanTargets, load_model, save_model
from synthesis.types import Utterance

SHARED = Path(__file__).resolve().parents[2] / "shared"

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
    t0 = time.perf_counter()
    CartArticulator(prior="none").fit(corpus.recordings)
    none_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    CohenMassaro().fit(corpus.recordings)
    cm_500_s = time.perf_counter() - t0
    shared_s = None
    if (SHARED / "corpus-samples").is_dir() and (SHARED / "corpus-extra").is_dir():
        shared = load_corpus([SHARED / "corpus-samples", SHARED / "corpus-extra"])
        t0 = time.perf_counter()
        CohenMassaro().fit(shared.training_items)
        shared_s = round(time.perf_counter() - t0, 3)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cart.json"
        save_model(cart, path)
        cart_kib = path.stat().st_size / 1024
        cart_load_s = timed(lambda: load_model(str(path)), repeats=3)
    default_load_s = timed(lambda: load_model(None), repeats=3)
    models = {
        "cohen_massaro": CohenMassaro.default(),
        "cohen_massaro_table": CohenMassaro.table(),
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
        "cart_none_train_s": round(none_s, 3),
        "cart_train_vs_none": round(train_s / none_s, 3),
        "cm_fit_500_s": round(cm_500_s, 3),
        "cm_fit_shared_s": shared_s,
        "cart_json_kib": round(cart_kib, 1),
        "cart_load_s": round(cart_load_s, 4),
        "default_load_s": round(default_load_s, 4),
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
        f"{train_s:.2f} s with its Cohen-Massaro prior ({cm_500_s:.2f} s alone), "
        f"{none_s:.2f} s without; peak RSS {rss_mb:.0f} MB"
    )
    print(
        f"Cohen-Massaro fit on the shared data: {shared_s} s; CART as JSON "
        f"{cart_kib:.0f} KiB, loads in {cart_load_s:.3f} s; default loads in "
        f"{default_load_s:.4f} s"
    )
    emit("synthesis", figures)


if __name__ == "__main__":
    main()
