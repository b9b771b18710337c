"""What the ``kill -9`` tests and bench_guardian share: the sentence they speak and finding a
controller's guardian process."""

from __future__ import annotations

import time
from pathlib import Path

TEXT = (
    "Dobrý den, jak se máte? Dnes je krásný den a venku svítí slunce. "
    "Maminka peče bábovku a tatínek čte noviny."
)
GUARD_S = 120.0
"""Hang guard of every wait (not a timing: on time the waits end far sooner)."""


def guardian_of(pid: int) -> int:
    """The pid of ``pid``'s guardian (its command line names the controller's pid)."""
    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                args = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"controller.guardian" in args and str(pid).encode() in args:
                return int(entry.name)
        time.sleep(0.05)
    raise AssertionError(f"no guardian of pid {pid}")
