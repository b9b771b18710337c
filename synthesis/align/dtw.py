"""Dynamic time warping of one feature sequence onto another, and the time map it gives.

The step pattern is the symmetric one with slopes between 1/2 and 2 (steps (1,1), (1,2) and
(2,1), weighted 2, 3, 3 so that every path pays about the same per frame): it forbids the
long horizontal or vertical runs that let a path park on one frame, and because no step
stays in its row, each row of the accumulated cost depends only on the two rows before it and
is computed as one vectorized numpy operation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_INF = np.inf


def cosine_cost(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cosine distance between every row of ``a`` (n, d) and of ``b`` (m, d); shape (n, m)."""
    an = a / (np.linalg.norm(a, axis=1, keepdims=True) + 1e-12)
    bn = b / (np.linalg.norm(b, axis=1, keepdims=True) + 1e-12)
    return np.clip(1.0 - an @ bn.T, 0.0, 2.0)


def dtw_path(
    cost: NDArray[np.float64],
    open_begin: int = 0,
    open_end: int = 0,
    skip_cost: float | None = None,
    pause_rows: NDArray[np.bool_] | None = None,
) -> NDArray[np.int64]:
    """The cheapest warping path through ``cost`` (n, m) from row 0 to row n-1.

    The path starts at (0, j0) with j0 <= ``open_begin`` and ends at (n-1, j1) with
    j1 >= m - 1 - ``open_end`` (both 0: from corner to corner), so the second sequence may
    have unmatched frames at its ends (silence or noise around the speech). Each frame left
    unmatched costs ``skip_cost`` (default: the median over the second sequence's frames of
    their best match, so skipping pays what matching a frame well would), which keeps the
    path from skipping speech just because a shorter path is cheaper.

    ``pause_rows`` (n,) marks rows of the first sequence that are a pause: there the path may
    also step (0, 1) and (1, 0), weight 1, so a pause may last any time in the second
    sequence (a speaker who stops for a second where the text has a comma, or not at all).
    A same-row step makes the row a min-plus scan, still one vectorized operation.
    Returns (k, 2) index pairs, non-decreasing in both columns. Raises ``ValueError`` when
    no path fits the slopes.
    """
    c = np.asarray(cost, dtype=np.float64)
    n, m = c.shape
    if n < 1 or m < 1:
        raise ValueError(f"cost must be a non-empty (n, m) matrix, got shape {c.shape}")
    skip = float(np.median(c.min(axis=0))) if skip_cost is None else float(skip_cost)
    pauses = np.zeros(n, dtype=bool) if pause_rows is None else np.asarray(pause_rows, bool)
    acc = np.full((n, m), _INF)
    step = np.zeros((n, m), dtype=np.int8)  # 0: (1,1), 1: (1,2), 2: (2,1), 3: (1,0), 4: (0,1)
    first = min(open_begin, m - 1) + 1
    acc[0, :first] = 2.0 * c[0, :first] + skip * np.arange(first)
    if pauses[0]:
        _row_scan(acc[0], step[0], c[0])
    cols = np.arange(m)
    for i in range(1, n):
        cands = np.full((4, m), _INF)
        cands[0, 1:] = acc[i - 1, :-1] + 2.0 * c[i, 1:]
        cands[1, 2:] = acc[i - 1, :-2] + 3.0 * c[i, 2:]
        if i >= 2:
            cands[2, 1:] = acc[i - 2, :-1] + 3.0 * c[i, 1:]
        if pauses[i] or pauses[i - 1]:
            cands[3] = acc[i - 1] + c[i]
        best = np.argmin(cands, axis=0)
        acc[i] = cands[best, cols]
        step[i] = best
        if pauses[i]:
            _row_scan(acc[i], step[i], c[i])
    ends = np.arange(max(m - 1 - open_end, 0), m)
    total = acc[n - 1, ends] + skip * (m - 1 - ends)
    if not np.isfinite(total).any():
        raise ValueError(
            f"no warping path between {n} and {m} frames within slope 1/2..2; "
            "the two sequences differ too much in length"
        )
    i, j = n - 1, int(ends[int(np.argmin(total))])
    path = [(i, j)]
    moves = ((1, 1), (1, 2), (2, 1), (1, 0), (0, 1))
    while i > 0 or step[i, j] == 4:
        di, dj = moves[step[i, j]]
        i, j = i - di, j - dj
        path.append((i, j))
    return np.array(path[::-1], dtype=np.int64)


def _row_scan(acc: NDArray[np.float64], step: NDArray[np.int8], c: NDArray[np.float64]) -> None:
    """Allow (0, 1) steps within one row, in place: acc[j] = min(acc[j], acc[j-1] + c[j]).

    With S = cumsum(c), the recurrence's solution is S[j] + min over k <= j of
    (acc[k] - S[k]); cells whose minimum comes from an earlier k took the step."""
    s = np.cumsum(c)
    best = np.minimum.accumulate(acc - s)
    scanned = s + best
    took = scanned < acc - 1e-12
    acc[took] = scanned[took]
    step[took] = 4


def path_map(path: NDArray[np.int64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Map frame positions ``points`` (k,) of the first sequence through ``path`` (p, 2) to
    positions in the second; frames the path visits several times map to the mean, and
    positions between frames are interpolated linearly."""
    i = path[:, 0]
    j = path[:, 1].astype(np.float64)
    ui, inverse = np.unique(i, return_inverse=True)
    mean_j = np.bincount(inverse, weights=j) / np.bincount(inverse)
    return np.interp(np.asarray(points, dtype=np.float64), ui, mean_j)
