"""Viterbi refinement of a phone segmentation: small HMMs trained on the recording itself.

After DTW has placed the phones roughly, each phone type gets a left-to-right HMM of
:data:`STATES` states with one diagonal Gaussian each, estimated from the frames that the
current segmentation gives it (all its occurrences pooled, variances shrunk towards the
recording's global variance so a rare phone is not over-fitted). A forced Viterbi pass then
re-segments the recording, each phone kept within :data:`WINDOW_S` of where DTW put it.
Pauses between words are optional states (the speaker may pause where the text has none, or
run on over a comma). A few rounds of this are the embedded re-estimation of the seed system's
HMM labelling (Viterbi training), on one recording or several of one speaker.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

STATES = 3
"""Emitting states per phone (begin, middle, end)."""
WINDOW_S = 0.08
"""How far (seconds) a phone may move from its DTW place in the Viterbi pass."""
ROUNDS = 3
"""Rounds of re-estimation and re-segmentation."""

_NEG = -1e30
_SHRINK_FRAMES = 5.0  # a state with n frames keeps n / (n + 5) of its own variance
_VAR_FLOOR = 0.05  # of the global variance


@dataclass(frozen=True)
class Segment:
    """One unit of the state graph: a phone (or a pause) and its initial frame span.

    ``optional`` units (pauses between words) may take no frames at all.
    """

    symbol: str
    start: int
    end: int
    optional: bool = False


def _gaussians(
    x: NDArray[np.float64], units: Sequence[Segment], bounds: NDArray[np.int64]
) -> tuple[dict[tuple[str, int], NDArray[np.float64]], dict[tuple[str, int], NDArray[np.float64]]]:
    """Per (symbol, state) mean and variance from the frames of ``bounds`` (len(units)+1)."""
    gvar = x.var(axis=0) + 1e-6
    gmean = x.mean(axis=0)
    sums: dict[tuple[str, int], list[NDArray[np.float64]]] = {}
    for u, a, b in zip(units, bounds[:-1], bounds[1:], strict=True):
        if b <= a:
            continue
        edges = np.linspace(a, b, STATES + 1).round().astype(np.int64)
        for k in range(STATES):
            lo = int(edges[k])
            hi = min(max(int(edges[k + 1]), lo + 1), int(b))
            if hi > lo:
                sums.setdefault((u.symbol, k), []).append(x[lo:hi])
    means, variances = {}, {}
    for u in units:
        for k in range(STATES):
            key = (u.symbol, k)
            if key in means:
                continue
            chunks = sums.get(key)
            if not chunks:
                means[key], variances[key] = gmean, gvar
                continue
            f = np.vstack(chunks)
            n = f.shape[0]
            own = f.var(axis=0) if n > 1 else gvar
            lam = n / (n + _SHRINK_FRAMES)
            means[key] = f.mean(axis=0)
            variances[key] = np.maximum(lam * own + (1 - lam) * gvar, _VAR_FLOOR * gvar)
    return means, variances


def _emissions(
    x: NDArray[np.float64],
    units: Sequence[Segment],
    means: dict[tuple[str, int], NDArray[np.float64]],
    variances: dict[tuple[str, int], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Log-likelihood (T, S) of every frame under every state of the unit sequence."""
    keys = list(dict.fromkeys((u.symbol, k) for u in units for k in range(STATES)))
    col = {key: i for i, key in enumerate(keys)}
    mu = np.stack([means[k] for k in keys])
    var = np.stack([variances[k] for k in keys])
    inv = 1.0 / var
    # (x - mu)^2 / var summed over d, for every frame and key, without a (T, K, d) array.
    quad = (x**2) @ inv.T - 2.0 * x @ (mu * inv).T + np.sum(mu**2 * inv, axis=1)[None, :]
    ll = -0.5 * (quad + np.sum(np.log(2 * np.pi * var), axis=1)[None, :])
    order = [col[(u.symbol, k)] for u in units for k in range(STATES)]
    return ll[:, order]


def viterbi_segment(
    emit: NDArray[np.float64],
    units: Sequence[Segment],
    allowed: NDArray[np.bool_],
    stay: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Forced alignment through ``units`` (each :data:`STATES` states, left to right).

    ``emit`` and ``allowed`` are (T, S) with S = STATES * len(units); ``stay`` (S,) is each
    state's log self-loop probability. The path starts in the first unit's first state and
    ends in the last unit's last state; an optional unit may be skipped. Returns the unit
    boundaries, shape (len(units) + 1,), in frames (a skipped unit has zero width).
    """
    t_len, s_len = emit.shape
    advance = np.log1p(-np.exp(stay))
    # A state may be entered from the previous state, or, past a skippable unit, from the
    # last state of the unit before it.
    skip_from = np.full(s_len, -1)
    for u in range(1, len(units)):
        if units[u - 1].optional and u >= 2:
            skip_from[u * STATES] = (u - 1) * STATES - 1
    has_skip = skip_from >= 0
    delta = np.full(s_len, _NEG)
    delta[0] = emit[0, 0]
    if units[0].optional and len(units) > 1:
        delta[STATES] = emit[0, STATES]  # the path may start past an optional first unit
    back = np.zeros((t_len, s_len), dtype=np.int8)  # 0 stay, 1 previous state, 2 skip
    for t in range(1, t_len):
        cand_stay = delta + stay
        cand_next = np.full(s_len, _NEG)
        cand_next[1:] = delta[:-1] + advance[:-1]
        cand_skip = np.full(s_len, _NEG)
        cand_skip[has_skip] = delta[skip_from[has_skip]] + advance[skip_from[has_skip]]
        stacked = np.stack([cand_stay, cand_next, cand_skip])
        choice = np.argmax(stacked, axis=0)
        delta = stacked[choice, np.arange(s_len)] + emit[t]
        delta[~allowed[t]] = _NEG
        back[t] = choice
    state = s_len - 1
    if units[-1].optional and len(units) > 1 and delta[s_len - 1 - STATES] > delta[state]:
        state = s_len - 1 - STATES  # ... and end before an optional last unit
    if delta[state] <= _NEG / 2:
        raise ValueError("no Viterbi path through the phones within the search window")
    first_frame = np.full(s_len, t_len, dtype=np.int64)
    for t in range(t_len - 1, -1, -1):
        first_frame[state] = t
        move = back[t, state]
        if t == 0:
            break
        state = state if move == 0 else state - 1 if move == 1 else int(skip_from[state])
    # A unit starts where its first state starts; a skipped unit starts where the next does.
    starts = first_frame[::STATES].copy()
    for u in range(len(units) - 1, -1, -1):
        nxt = starts[u + 1] if u + 1 < len(units) else t_len
        starts[u] = min(starts[u], nxt)
    return np.append(starts, t_len)


def refine(
    x: NDArray[np.float64],
    units: Sequence[Segment],
    rounds: int = ROUNDS,
    window_frames: int = 16,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Re-segment ``x`` (T, d) into ``units`` by Viterbi training.

    Returns the unit boundaries (len(units) + 1,) in frames and the per-frame log-likelihood
    ratio (T,) of the forced state against the best state of any unit (<= 0; near 0 where
    the text explains the frame as well as anything could).
    """
    t_len = x.shape[0]
    init = np.array([u.start for u in units] + [units[-1].end], dtype=np.int64)
    init = np.clip(np.maximum.accumulate(init), 0, t_len)
    init[0], init[-1] = 0, t_len
    s_len = STATES * len(units)
    allowed = np.zeros((t_len, s_len), dtype=bool)
    stay = np.zeros(s_len)
    for u, _unit in enumerate(units):
        a, b = int(init[u]), int(init[u + 1])
        lo = 0 if u == 0 else max(0, a - window_frames)
        hi = t_len if u == len(units) - 1 else min(t_len, b + window_frames)
        allowed[lo:hi, u * STATES : (u + 1) * STATES] = True
        per_state = max((b - a) / STATES, 1.0)
        stay[u * STATES : (u + 1) * STATES] = np.log(per_state / (per_state + 1.0))
    bounds = init
    means, variances = _gaussians(x, units, bounds)
    emit = _emissions(x, units, means, variances)
    for _ in range(rounds):
        try:
            bounds = viterbi_segment(emit, units, allowed, stay)
        except ValueError:
            break
        means, variances = _gaussians(x, units, bounds)
        emit = _emissions(x, units, means, variances)
    state_of_frame = np.zeros(t_len, dtype=np.int64)
    for u in range(len(units)):
        a, b = int(bounds[u]), int(bounds[u + 1])
        if b > a:
            edges = np.linspace(a, b, STATES + 1).round().astype(np.int64)
            for k in range(STATES):
                state_of_frame[edges[k] : edges[k + 1]] = u * STATES + k
    forced = emit[np.arange(t_len), state_of_frame]
    return bounds, forced - emit.max(axis=1)
