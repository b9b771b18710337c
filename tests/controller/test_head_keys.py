"""The README's head-file key table is the one generated from the fields' metadata, and
every key of every head-file table has metadata (so the table and the validator agree)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from controller.config import BusConfig, IdleConfig, ServoConfig
from controller.config.docs import END, START, TABLES, key_table, replace_block
from controller.config.fields import Setting, required_keys

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "controller" / "README.md"


def test_the_readme_table_is_the_generated_one() -> None:
    text = README.read_text(encoding="utf-8")
    block = text[text.index(START) + len(START) : text.index(END)]
    assert block == "\n" + key_table()
    # The tool agrees (and writes nothing when the table is current).
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "head_keys.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("cls", [BusConfig, ServoConfig, IdleConfig])
def test_every_field_has_a_setting_and_a_row(cls: type) -> None:
    table = key_table()
    name = dict((c, t) for t, c in TABLES)[cls]
    for f in dataclasses.fields(cls):
        assert isinstance(f.metadata.get("setting"), Setting), f.name
        assert f.metadata["setting"].doc, f.name
        assert f"| {name} | `{f.name}` |" in table, f.name


def test_the_table_shows_the_validators_figures() -> None:
    rows = {line.split(" | ")[1].strip("`"): line for line in key_table().splitlines()[2:]}
    # A range the validator enforces is the range the table shows, and a default its own.
    assert "| int | `1` | 0 .. 10 |" in rows["retries"]
    assert "`hold` " not in rows["on_exit"] and '`"torque_off"`' in rows["on_exit"]
    assert "| required |" in rows["map"]  # a default_factory, but the file must give it
    assert required_keys(ServoConfig) == ["name", "id", "model", "neutral", "min", "max", "map"]
    with pytest.raises(Exception, match="must be between 0 and 10"):
        BusConfig(retries=11)


def test_a_stale_table_is_replaced_and_missing_markers_are_refused() -> None:
    stale = f"intro\n{START}\n| old |\n{END}\nrest\n"
    assert replace_block(stale, key_table()) == f"intro\n{START}\n{key_table()}{END}\nrest\n"
    with pytest.raises(ValueError, match="markers"):
        replace_block("no markers here", key_table())
