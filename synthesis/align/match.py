"""How well the text explains the recording: per-frame match ratios, impostor-normalized word
confidence, and the utterance's match score behind the wrong-transcript rule.

For each recording frame j (10 ms), ``best[j]`` is the smallest cosine distance from it to any
frame of the text's espeak-ng speech or of the cohort (:mod:`synthesis.align.cohort`), and the
*match ratio* of an alignment is ``best[j]`` over the distance along its DTW path at j
(1: the alignment uses the best frame there is). The text's own alignment is scored so, and so
is the alignment of each cohort sentence onto the same recording: those are *impostors*, texts
known to be wrong for it. The score of a stretch of frames is then how many impostor standard
deviations the text's mean ratio stands above the impostors' mean (Z-normalization, as in
speaker verification): it cancels what the voice, the channel and the speaking rate do to
every text alike.

**The rule** (measured, see :data:`MATCH_Z_MIN`): a recording whose match score is below
:data:`MATCH_Z_MIN` does not say its text. A word's confidence is its own Z over
``2 * MATCH_Z_MIN`` clipped to [0, 1], so 0.5 is a word that just passes the rule.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from synthesis.align import dtw

MATCH_Z_MIN = 2.0
"""Smallest match score (impostor standard deviations above the impostors' mean) of a right
transcript. Measured with the aligner's settings (``tools/align_devset.py`` and
``tests/synthesis/test_align_match.py``):

- real recordings: Haskins F01 (2) and GRID (3 speakers), each with its own text and with the
  7 others (5 right, 35 wrong pairs): right 2.45 to 5.05, wrong at most 1.63;
- Festival voices (Czech dita, machac, krb, ph; English kal, ked, slt), 84 sentences each with
  its own text and with another sentence of its language: right pairs 1.38 (one, the HTS voice
  slt) and otherwise 2.19 or more; wrong pairs at most 1.56 but for two at 3.1 and 3.2.

So the threshold between the real recordings' right and wrong pairs, 2.0, refuses 1 of 84
right and passes 2 of 84 wrong synthetic pairs, and none of the real ones.

With the DTW free to skip the quiet ends of a recording (``aligner.open_ends``) the real
pairs of ``test_align_match.py`` (5 right, 25 wrong) score: right 3.40 to 4.90, wrong at most
1.76. The Festival figures were not measured again (that development set is not in the
repository). A text in another language than the recording's (Czech text, ``cs``, for an
English voice) can pass: it is only compared with sentences of its own language."""
_SD_FLOOR = 1e-3  # impostors that agree to a thousandth still leave a finite score
_WORD_SD_FLOOR = 0.01  # a word's few frames: impostor spreads below this are noise


def path_ratio(
    cost: NDArray[np.float64], path: NDArray[np.int64], best: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per column of ``cost`` (n, m), ``best`` (m,) over the mean cost of the ``path`` cells
    in that column, clipped to [0, 1]; NaN where the path does not visit the column."""
    on_path = cost[path[:, 0], path[:, 1]]
    m = cost.shape[1]
    visits = np.bincount(path[:, 1], minlength=m)
    total = np.bincount(path[:, 1], weights=on_path, minlength=m)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(visits > 0, best / (total / np.maximum(visits, 1)), np.nan)
    return np.clip(ratio, 0.0, 1.0)


def impostor_ratios(
    impostors: list[NDArray[np.float64]],
    frames: NDArray[np.float64],
    target: int,
    slack: tuple[int, int],
    best: NDArray[np.float64],
    stretch: object,
) -> NDArray[np.float64]:
    """(C, m) match ratios of each impostor's frames (k_i, d), stretched to ``target`` rows as
    the text's are, DTW-aligned onto ``frames`` (m, d) with the same open ends ``slack``
    (begin, end)."""
    out = np.full((len(impostors), frames.shape[0]), np.nan)
    for c, imp in enumerate(impostors):
        if imp.shape[0] < 2:
            continue
        cost = dtw.cosine_cost(stretch(imp, target), frames)  # type: ignore[operator]
        try:
            path = dtw.dtw_path(cost, open_begin=slack[0], open_end=slack[1])
        except ValueError:
            continue
        out[c] = path_ratio(cost, path, best)
    return out


def z_score(
    ratio: NDArray[np.float64], impostors: NDArray[np.float64], floor: float = _SD_FLOOR
) -> float:
    """How far the mean of ``ratio`` (m,) stands above the impostors' means (rows of (C, m)),
    in their standard deviations (NaN frames left out). ``inf`` with no impostor to compare."""
    own = float(np.nanmean(ratio)) if np.isfinite(ratio).any() else 0.0
    with np.errstate(invalid="ignore"):
        means = np.array([np.nanmean(r) for r in impostors if np.isfinite(r).any()])
    if means.size < 2:
        return float("inf")
    return float((own - means.mean()) / max(float(means.std()), floor))


def word_confidence(ratio: NDArray[np.float64], impostors: NDArray[np.float64]) -> float:
    """A word's confidence in [0, 1] from its frames' ratios (k,) and the impostors' (C, k):
    its Z over ``2 * MATCH_Z_MIN`` (0.5 is a word that just passes the rule). Without
    impostors (a language with no cohort) the mean ratio itself."""
    if not np.isfinite(ratio).any():
        return 0.0
    z = z_score(ratio, impostors, _WORD_SD_FLOOR)
    if not np.isfinite(z):
        return float(np.clip(np.nanmean(ratio), 0.0, 1.0))
    return float(np.clip(z / (2.0 * MATCH_Z_MIN), 0.0, 1.0))
