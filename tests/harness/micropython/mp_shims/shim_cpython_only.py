"""Stand-in, inside MicroPython, for a CPython-only module a test module imports.

Installed under that module's name (``dynamixel_sdk``, used as an independent oracle in
the codec tests). Importing names from it works; using one skips the test that does, with
the reason, so nothing is reported as passed that did not run.
"""

import pytest

REASON = "uses a CPython-only library (the dynamixel_sdk oracle); runs under CPython"


class _Unavailable:
    def __init__(self, *args, **kwargs):
        raise pytest.Skipped(REASON)

    def __getattr__(self, name):
        raise pytest.Skipped(REASON)


def __getattr__(name):
    return _Unavailable
