"""A stand-in for hypothesis inside MicroPython: every ``@given`` test is skipped there.

Property tests run under CPython with the real hypothesis; under MicroPython they are
reported as skipped with that reason, never as passed.
"""

import pytest
from hypothesis import strategies  # noqa: F401 - makes `hypothesis.strategies` importable

REASON = "hypothesis does not run under MicroPython; this property test runs under CPython"


def given(*args, **kwargs):
    def deco(fn):
        pytest.SKIPS[fn] = REASON
        return fn

    return deco


def _identity_factory(*args, **kwargs):
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return args[0]
    return lambda fn: fn


settings = _identity_factory
example = _identity_factory
seed = _identity_factory


def assume(condition):
    return True


def note(value):
    pass


class _Anything:
    def __getattr__(self, name):
        return self

    def __call__(self, *args, **kwargs):
        return self

    def __or__(self, other):
        return self


HealthCheck = _Anything()
Verbosity = _Anything()
