"""An append-only series of equal-shape rows in one growing numpy buffer.

The player records several values a frame (times, goals, positions, parameters). As Python
lists of small numpy arrays that cost about 770 bytes a frame, 2.3 MB a minute at 50 Hz:
the steady memory growth of a long ``say`` (bench_soak ``rss_growth_mb_per_min``). In one
buffer a row costs its data only (48 bytes for six float64), and the buffer doubles when
full, so appending stays O(1) amortized.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

_START = 256  # rows in the first buffer


class Series:
    """Rows of one shape and dtype: ``append``, ``len``, indexing (rows or views), iteration,
    ``del s[n:]`` (drop the tail) and ``np.asarray(s)`` (shape (n, *row_shape), no copy).

    The first row appended fixes the row shape; a row of another shape raises ``ValueError``.
    Rows handed out are views: they stay valid (the buffer is replaced, never written over,
    when it grows) and must not be written to.
    """

    def __init__(self, dtype: DTypeLike = np.float64) -> None:
        self.dtype = np.dtype(dtype)
        self._buf: NDArray[Any] | None = None
        self._n = 0

    def append(self, row: ArrayLike) -> None:
        """Add one row at the end."""
        arr = np.asarray(row, dtype=self.dtype)
        if self._buf is None:
            self._buf = np.empty((_START, *arr.shape), dtype=self.dtype)
        elif arr.shape != self._buf.shape[1:]:
            raise ValueError(f"row of shape {arr.shape}; this series holds {self._buf.shape[1:]}")
        if self._n == self._buf.shape[0]:
            grown = np.empty((2 * self._n, *self._buf.shape[1:]), dtype=self.dtype)
            grown[: self._n] = self._buf
            self._buf = grown
        self._buf[self._n] = arr
        self._n += 1

    def view(self) -> NDArray[Any]:
        """The rows as one array (n, *row_shape), a view of the buffer; (0,) when empty."""
        if self._buf is None:
            return np.zeros(0, dtype=self.dtype)
        return self._buf[: self._n]

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __getitem__(self, index: Any) -> Any:
        return self.view()[index]

    def __delitem__(self, index: slice) -> None:
        # Only the tail can go (Recording.trim): `del s[n:]`.
        if not (isinstance(index, slice) and index.stop is None and index.step is None):
            raise TypeError("a Series only drops its tail: del s[n:]")
        start = 0 if index.start is None else index.start
        if start < 0:
            start = max(self._n + start, 0)
        self._n = min(self._n, start)

    def __iter__(self) -> Iterator[Any]:
        return iter(self.view())

    def __array__(self, dtype: DTypeLike | None = None, copy: bool | None = None) -> NDArray[Any]:
        view = self.view()
        if dtype is not None and np.dtype(dtype) != view.dtype:
            return view.astype(dtype)
        return view.copy() if copy else view

    @property
    def nbytes(self) -> int:
        """Bytes the buffer holds (its capacity, not only the rows in use)."""
        return 0 if self._buf is None else int(self._buf.nbytes)
