"""Front-end speed: text → timed phones + audio, as a real-time factor (time / audio length).

The baseline in the same run is espeak-ng's bare synthesis (``EspeakBackend.synthesize``:
audio and events only), so ``overhead_ratio`` is what our phone extraction, canonicalization
and energy add on top of the C library.

Memory (issue #14 item 7): the peak RSS of ``talkinghead phones TEXT --json`` run as its own
process at the text limit (``MAX_TEXT_CHARS``), against the same command on a short sentence
in the same run (the interpreter and libraries alone); the bound is 1 GB.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from envelope import emit

from synthesis.frontend import get_backend
from synthesis.frontend.espeak import EspeakBackend
from synthesis.frontend.text import MAX_TEXT_CHARS

SENTENCE = "Dobrý den, jak se máte? Dnes je krásné počasí."
PARAGRAPH = (
    "Mluvící hlava převádí psaný text na řeč a současně na pohyby rtů, čelisti a jazyka. "
    "Řeřicha roste na zahradě u domu a děti si hrají na písku. "
    "Přečtěte si prosím tuto větu nahlas, pomalu a zřetelně. "
)


def _best(fn: object, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return min(times) if repeats < 3 else statistics.median(times)


def _phones_peak_rss_mb(text: str) -> tuple[float, float]:
    """Peak RSS (MB) and wall time of ``talkinghead phones TEXT --json`` in a fresh process."""
    code = (
        "import resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        "p = subprocess.run([sys.executable, '-m', 'talkinghead', 'phones', sys.argv[1], '--json'],"
        " stdout=subprocess.DEVNULL)\n"
        "assert p.returncode == 0\n"
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,"
        " time.perf_counter() - t)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, text], capture_output=True, text=True, check=True
    )
    rss, wall = out.stdout.split()
    return float(rss), float(wall)


def main() -> None:
    espeak = get_backend("espeak")
    assert isinstance(espeak, EspeakBackend)
    long_text = (PARAGRAPH * 20)[:2000]
    results: dict[str, float] = {}
    for label, text, repeats in (("sentence", SENTENCE, 7), ("2000_chars", long_text, 3)):
        utt = espeak.utterance(text)
        full = _best(lambda t=text: espeak.utterance(t), repeats)
        raw = _best(lambda t=text: espeak.synthesize(t), repeats)
        results[f"{label}_audio_s"] = round(utt.duration, 3)
        results[f"{label}_time_s"] = round(full, 4)
        results[f"{label}_rtf"] = round(full / utt.duration, 5)
        results[f"{label}_bare_synth_rtf"] = round(raw / utt.duration, 5)
        results[f"{label}_overhead_ratio"] = round(full / raw, 3)
        results[f"{label}_phones"] = len(utt.phones)
    rules = get_backend("czech-rules")
    results["rules_2000_chars_time_s"] = round(_best(lambda: rules.utterance(long_text), 3), 4)
    limit_text = (PARAGRAPH * (MAX_TEXT_CHARS // len(PARAGRAPH) + 1))[:MAX_TEXT_CHARS]
    peak, wall = _phones_peak_rss_mb(limit_text)
    base, _ = _phones_peak_rss_mb(SENTENCE)
    results["phones_limit_chars"] = MAX_TEXT_CHARS
    results["phones_limit_peak_rss_mb"] = round(peak, 1)
    results["phones_sentence_peak_rss_mb"] = round(base, 1)
    results["phones_limit_time_s"] = round(wall, 2)
    results["phones_limit_under_1gb"] = peak < 1024
    emit("frontend", results)


if __name__ == "__main__":
    main()
