"""The README's command line is the one the parser has (issue 20 item 18): the synopsis names
every option of every subcommand, each command quoted in the READMEs parses, the recording
walk-through trains a model file ``train`` writes and speaks with that file, and ``phones``
prints a table by default and JSON with ``--json``."""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import re
import shlex
from pathlib import Path

import pytest

from talkinghead.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
ALWAYS = {"--help", "--verbose", "--quiet"}  # on every subcommand, said once at the top


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _synopsis() -> dict[str, str]:
    """The synopsis block's text per subcommand (its lines and their continuations)."""
    block = README.split("## Command line\n\n```\n", 1)[1].split("```", 1)[0]
    out: dict[str, str] = {}
    name = None
    for line in block.splitlines():
        if line.startswith("talkinghead "):
            name = line.split()[1]
        if name is not None:
            out[name] = out.get(name, "") + " " + line
    return out


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_the_synopsis_names_every_option(name: str) -> None:
    synopsis = _synopsis()
    assert name in synopsis, f"no synopsis line for {name}"
    # A hidden option (help=SUPPRESS, e.g. serve's refused --token) is not offered to users.
    options = {
        o
        for a in _subcommands()[name]._actions
        if a.help != argparse.SUPPRESS
        for o in a.option_strings
    }
    missing = sorted(o for o in options if o.startswith("--") and o not in ALWAYS)
    missing = [o for o in missing if not re.search(re.escape(o) + r"(?![\w-])", synopsis[name])]
    assert not missing, f"{name}: {missing} not in the README synopsis"


def test_the_synopsis_shows_sims_pty_as_optional_and_the_global_flags() -> None:
    synopsis = _synopsis()
    assert "[--pty]" in synopsis["sim"]
    assert "--version" in README.split("```", 2)[2] and "[-v|-vv|-q|-qq]" in README


def _quoted_commands() -> list[str]:
    text = README + (ROOT / "talkinghead" / "README.md").read_text(encoding="utf-8")
    return re.findall(r"`(talkinghead [^`]+)`", re.sub(r"\n\s*", " ", text))


def test_every_quoted_command_parses() -> None:
    parser = build_parser()
    commands = _quoted_commands()
    assert len(commands) > 10
    for command in commands:
        if command.strip() == "talkinghead --version":
            continue
        with contextlib.redirect_stderr(io.StringIO()) as err:
            try:
                parser.parse_args(shlex.split(command)[1:])
            except SystemExit:
                pytest.fail(f"README: `{command}` does not parse: {err.getvalue()}")


def test_the_walk_through_trains_a_file_train_writes_and_speaks_with_it() -> None:
    parser = build_parser()
    trained = [
        parser.parse_args(shlex.split(c)[1:])
        for c in _quoted_commands()
        if c.startswith("talkinghead train ") and "--convert" not in c
    ]
    assert trained, "the walk-through trains a model"
    for args in trained:
        assert Path(args.out).suffix == ".json", args.out  # what train writes (and refuses)
    spoken = [
        parser.parse_args(shlex.split(c)[1:])
        for c in _quoted_commands()
        if c.startswith("talkinghead say ") and "--model" in c
    ]
    assert [a.model for a in spoken] == [trained[-1].out]


def test_phones_prints_a_table_by_default_and_json_with_json(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["phones", "Dobrý den"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].startswith("'Dobrý den' (cs): 10 phones")
    assert table[1].split() == ["start", "end", "phone"]
    rows = [line.split() for line in table[2:]]
    assert [r[2] for r in rows] == ["sil", "d", "o", "b", "r", "iː", "d", "e", "n", "sil"]
    assert all(float(a[1]) == pytest.approx(float(b[0])) for a, b in itertools.pairwise(rows))
    assert main(["phones", "Dobrý den", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [p["phone"] for p in data["phones"]] == [r[2] for r in rows]
