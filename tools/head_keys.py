"""Write the head file's key table into controller/README.md, from the config's metadata.

    python tools/head_keys.py           # rewrite the block between the head-keys markers
    python tools/head_keys.py --check   # exit 1 if the README's block is not the generated one

The table is :func:`controller.config.docs.key_table`: every key of ``[head]``, ``[bus]``,
``[[servos]]`` and ``[idle]`` with its type, default, allowed values and meaning, taken from
the dataclass fields the validator checks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.config.docs import key_table, replace_block  # noqa: E402

README = ROOT / "controller" / "README.md"


def main(argv: list[str] | None = None) -> int:
    """Rewrite (or with ``--check`` compare) the README's key table; 0 if it is current."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    args = parser.parse_args(argv)
    text = README.read_text(encoding="utf-8")
    try:
        wanted = replace_block(text, key_table())
    except ValueError as exc:
        print(f"{README}: {exc}", file=sys.stderr)
        return 2
    if wanted == text:
        return 0
    if args.check:
        print(f"{README}: the head-file key table is stale; run python tools/head_keys.py")
        return 1
    README.write_text(wanted, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
