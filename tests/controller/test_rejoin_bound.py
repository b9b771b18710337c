"""Bounded rejoins (issue 19 item 7): ``[bus] max_rejoins_per_minute`` is range-checked and
defaults to five. The flapping servo that stays lost past it, end to end with ``say``, is
tests/talkinghead/test_rejoin_e2e.py."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from controller.config import ConfigError, load_head


@pytest.mark.parametrize("value", [-1, 1001, 2.5, True])
def test_max_rejoins_per_minute_is_range_checked(
    head_file: Callable[..., Path], value: object
) -> None:
    path = head_file(
        replace={"lost_after = 3": f"lost_after = 3\nmax_rejoins_per_minute = {str(value).lower()}"}
    )
    with pytest.raises(ConfigError, match="max_rejoins_per_minute") as info:
        load_head(path)
    assert "fix:" in str(info.value)


def test_max_rejoins_per_minute_defaults_to_five() -> None:
    assert load_head().bus.max_rejoins_per_minute == 5
