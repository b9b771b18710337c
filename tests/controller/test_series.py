"""controller.series.Series behaves as the list of rows it replaces in the player's Recording."""

from __future__ import annotations

import numpy as np
import pytest

from controller.series import Series


def test_rows_come_back_as_appended_across_growth() -> None:
    s = Series(np.int64)
    rows = [np.arange(6) + 10 * k for k in range(1000)]  # past several doublings of 256
    for r in rows:
        s.append(r)
    assert len(s) == 1000 and bool(s)
    np.testing.assert_array_equal(np.asarray(s), np.stack(rows))
    np.testing.assert_array_equal(s[-1], rows[-1])
    np.testing.assert_array_equal(s[3], rows[3])
    assert [int(r[0]) for r in s][:3] == [0, 10, 20]
    assert np.asarray(s, dtype=np.float64).dtype == np.float64
    assert s.nbytes == 1024 * 6 * 8  # the data only: no object per row


def test_tail_drop_and_scalars() -> None:
    s = Series()
    assert not s and len(np.asarray(s)) == 0
    for t in (0.0, 0.02, 0.04):
        s.append(t)
    del s[2:]
    assert list(np.asarray(s)) == [0.0, 0.02] and s[-1] == 0.02
    del s[5:]  # past the end: nothing
    assert len(s) == 2
    with pytest.raises(TypeError):
        del s[0]  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shape"):
        s.append([1.0, 2.0])


def test_a_row_handed_out_survives_growth() -> None:
    s = Series()
    s.append([1.0, 2.0])
    first = s[0]
    for _ in range(600):
        s.append([0.0, 0.0])
    np.testing.assert_array_equal(first, [1.0, 2.0])
