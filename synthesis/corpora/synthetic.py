"""A synthetic corpus with a known context rule, to test what a trained model can learn.

Utterances are random Czech-like syllable strings between pauses. Each phone's target is its
Cohen–Massaro table target (:mod:`synthesis.models.cm_table`) plus Gaussian noise, except
for **the rule**: a consonant right before u or uː takes protrusion
:data:`RULE_PROTRUSION` (anticipatory lip rounding carried from a right-hand u), whatever its
own target. The measured trajectory interpolates the targets between segment centres (PCHIP,
long pauses held) at ``fps`` and adds frame noise. Values are in normalized units already.

A context-free model (one target per phone) cannot represent the rule; CART, asking "is the
right phone u?", can.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from synthesis import inventory
from synthesis.corpora.base import Corpus, Recording
from synthesis.models.base import frame_times, phone_times
from synthesis.models.cm_table import table_entry
from synthesis.models.knots import centre_knots, interpolate
from synthesis.types import PARAMETER_RANGES, PARAMETERS, PAUSE, Phone, Trajectory, Utterance

CONSONANTS: tuple[str, ...] = ("p", "b", "m", "t", "d", "n", "s", "z", "k", "l", "r", "j", "v", "ʃ")
VOWELS: tuple[str, ...] = ("a", "e", "i", "o", "u", "aː", "iː", "uː")
ROUNDING_TRIGGERS: frozenset[str] = frozenset({"u", "uː"})
RULE_PROTRUSION = 0.8
RULE = (
    f"a consonant right before u or uː has lip protrusion {RULE_PROTRUSION} (anticipatory "
    f"rounding), whatever its own target"
)


def rule_targets(
    symbols: list[str], noise: NDArray[np.float64], rule: bool = True
) -> NDArray[np.float64]:
    """The true targets (n, 4) of a phone string: table targets + ``noise`` (n, 4), the rule."""
    base = np.array([table_entry(s).target for s in symbols]) + noise
    if rule:
        for i in range(len(symbols) - 1):
            if symbols[i + 1] in ROUNDING_TRIGGERS and inventory.get(symbols[i]).has("consonant"):
                base[i, 1] = RULE_PROTRUSION + noise[i, 1]
    lo = np.array([PARAMETER_RANGES[p][0] for p in PARAMETERS])
    hi = np.array([PARAMETER_RANGES[p][1] for p in PARAMETERS])
    return np.clip(base, lo, hi)


def timed_utterance(spec: str | Sequence[tuple[str, float]], language: str = "cs") -> Utterance:
    """An utterance from phones and durations in milliseconds, back to back from 0.

    ``spec`` is ``"m 87 a 38 m 87 a 58"`` (symbol, duration pairs) or a list of such pairs.
    Symbols are canonicalized; unknown ones raise naming the phone.
    """
    if isinstance(spec, str):
        tokens = spec.split()
        if len(tokens) % 2:
            raise ValueError(f"timed utterance {spec!r}: expected 'phone ms' pairs")
        pairs = [(tokens[k], float(tokens[k + 1])) for k in range(0, len(tokens), 2)]
    else:
        pairs = [(str(s), float(d)) for s, d in spec]
    phones, t = [], 0.0
    for symbol, ms in pairs:
        phones.append(Phone(inventory.get(symbol).symbol, t, t + ms / 1000.0))
        t += ms / 1000.0
    return Utterance(text=" ".join(s for s, _ in pairs), language=language, phones=tuple(phones))


def _phones(rng: np.random.Generator) -> list[tuple[str, float]]:
    symbols: list[str] = [PAUSE]
    for _ in range(int(rng.integers(4, 10))):
        symbols += [str(rng.choice(CONSONANTS)), str(rng.choice(VOWELS))]
        if rng.random() < 0.3:
            symbols.append(str(rng.choice(CONSONANTS)))
        if rng.random() < 0.15:
            symbols.append(PAUSE)
    if symbols[-1] != PAUSE:
        symbols.append(PAUSE)
    out = []
    for s in symbols:
        if s == PAUSE:
            ms = rng.uniform(100, 400)
        elif s in VOWELS:
            ms = rng.uniform(70, 150) * (1.6 if "ː" in s else 1.0)
        else:
            ms = rng.uniform(50, 100)
        out.append((s, ms))
    return out


def synthetic_corpus(
    n_utterances: int = 200,
    seed: int = 0,
    fps: float = 100.0,
    target_noise: float = 0.03,
    frame_noise: float = 0.01,
    rule: bool = True,
) -> Corpus:
    """``n_utterances`` recordings of speaker ``synthetic`` following :data:`RULE`."""
    if n_utterances < 1:
        raise ValueError(f"a synthetic corpus needs at least 1 utterance, got {n_utterances}")
    rng = np.random.default_rng(seed)
    recordings = []
    for k in range(n_utterances):
        utt = timed_utterance(_phones(rng))
        pt = phone_times(utt)
        noise = rng.normal(0.0, target_noise, size=(len(pt), len(PARAMETERS)))
        targets = rule_targets(list(pt.symbols), noise, rule)
        kt, kv = centre_knots(pt, targets)
        times = frame_times(utt.duration, fps)
        values = interpolate(kt, kv, times, "pchip")
        values += rng.normal(0.0, frame_noise, size=values.shape)
        traj = Trajectory(times, values, PARAMETERS)
        recordings.append(Recording(f"synthetic_{k:04d}", "synthetic", utt, traj))
    return Corpus(tuple(recordings), {}, (f"synthetic corpus (seed {seed}): {RULE}",))


CM_PHONES: tuple[str, ...] = ("p", "m", "b", "f", "v", "t", "n", "s", "ʃ", "k", "l", "j")
CM_VOWELS: tuple[str, ...] = ("a", "e", "i", "o", "u", "aː", "iː", "uː")


def cohen_massaro_corpus(
    params: object,
    n_utterances: int = 40,
    seed: int = 0,
    fps: float = 100.0,
    frame_noise: float = 0.0,
) -> Corpus:
    """Recordings whose trajectories a Cohen–Massaro model with the known ``params``
    (:class:`synthesis.models.cm_params.CMParameters`) generated, plus Gaussian frame noise:
    the test bed for :meth:`CohenMassaro.fit` recovering its parameters.

    Utterances are random CV(C) strings over :data:`CM_PHONES` and :data:`CM_VOWELS` between
    pauses, with durations as :func:`synthetic_corpus` draws them.
    """
    from synthesis.models.cohen_massaro import CohenMassaro

    if n_utterances < 1:
        raise ValueError(f"a synthetic corpus needs at least 1 utterance, got {n_utterances}")
    model = CohenMassaro.from_parameters(params)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    recordings = []
    for k in range(n_utterances):
        spec: list[tuple[str, float]] = [(PAUSE, float(rng.uniform(150, 300)))]
        for _ in range(int(rng.integers(4, 9))):
            spec.append((str(rng.choice(CM_PHONES)), float(rng.uniform(50, 100))))
            vowel = str(rng.choice(CM_VOWELS))
            spec.append((vowel, float(rng.uniform(70, 150)) * (1.6 if "ː" in vowel else 1.0)))
            if rng.random() < 0.15:
                spec.append((PAUSE, float(rng.uniform(100, 400))))
        spec.append((PAUSE, float(rng.uniform(150, 300))))
        utt = timed_utterance(spec)
        times = frame_times(utt.duration, fps)
        values = model.values_at(utt, times)
        if frame_noise > 0:
            values = values + rng.normal(0.0, frame_noise, size=values.shape)
        traj = Trajectory(times, values, PARAMETERS)
        recordings.append(Recording(f"cm_{k:04d}", "cm", utt, traj))
    return Corpus(tuple(recordings), {}, (f"Cohen–Massaro corpus (seed {seed})",))
