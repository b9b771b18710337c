"""Front-end speed: text → timed phones + audio, as a real-time factor (time / audio length).

The baseline in the same run is espeak-ng's bare synthesis (``EspeakBackend.synthesize``:
audio and events only), so ``overhead_ratio`` is what our phone extraction, canonicalization
and energy add on top of the C library.
"""

from __future__ import annotations

import json
import statistics
import time

from synthesis.frontend import get_backend
from synthesis.frontend.espeak import EspeakBackend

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
    print(json.dumps({"benchmark": "frontend", **results}))


if __name__ == "__main__":
    main()
