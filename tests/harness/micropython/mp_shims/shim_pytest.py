# ruff: noqa: UP031, SIM110, B905
# MicroPython code: kept to what MicroPython has (no zip(strict=)).
"""A tiny stand-in for pytest inside MicroPython (installed there as ``pytest``).

It gives the portable test modules what they use of pytest: ``raises``, ``approx``,
``skip``, ``fail``, ``param`` and ``mark.parametrize`` / ``mark.skipif`` / any other mark
(ignored). MicroPython functions take no attributes, so marks live in dicts keyed by the
function. Only the MicroPython runner (mp_runner.py) reads them.
"""

import re

PARAMS = {}  # function -> list of (argnames, argvalues) layers, outermost last
SKIPS = {}  # function -> reason


class Skipped(Exception):
    pass


class Failed(AssertionError):
    pass


def skip(reason=""):
    raise Skipped(reason)


def fail(reason=""):
    raise Failed(reason)


class _Param:
    def __init__(self, values, id=None):
        self.values = values
        self.id = id


def param(*values, id=None, marks=None):
    return _Param(values, id)


def fixture(*args, **kwargs):
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return args[0]
    return lambda fn: fn


class _Mark:
    def parametrize(self, argnames, argvalues, ids=None, **kwargs):
        if isinstance(argnames, str):
            names = [n.strip() for n in argnames.split(",") if n.strip()]
        else:
            names = list(argnames)

        def deco(fn):
            PARAMS.setdefault(fn, []).append((names, list(argvalues)))
            return fn

        return deco

    def skipif(self, condition, reason=""):
        def deco(fn):
            if condition:
                SKIPS[fn] = reason
            return fn

        return deco

    def skip(self, reason=""):
        def deco(fn):
            SKIPS[fn] = reason
            return fn

        return deco

    def __getattr__(self, name):
        # Any other mark (slow, filterwarnings, ...): usable bare or called.
        def mark(*args, **kwargs):
            if len(args) == 1 and callable(args[0]) and not kwargs:
                return args[0]
            return lambda fn: fn

        return mark


mark = _Mark()


class _Raises:
    def __init__(self, expected, match):
        self.expected = expected
        self.match = match
        self.value = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            raise Failed("DID NOT RAISE %r" % (self.expected,))
        if not issubclass(exc_type, self.expected):
            return False
        self.value = exc
        if self.match is not None:
            text = str(exc)
            if re.search(self.match, text) is None:
                raise Failed("%r does not match %r" % (text, self.match))
        return True


def raises(expected, *args, match=None):
    if args:
        func = args[0]
        try:
            func(*args[1:])
        except expected as exc:
            return exc
        raise Failed("DID NOT RAISE %r" % (expected,))
    return _Raises(expected, match)


class _Approx:
    def __init__(self, expected, rel, abs_):
        self.expected = expected
        self.rel = 1e-6 if rel is None else rel
        self.abs = 1e-12 if abs_ is None else abs_

    def _close(self, a, b):
        tol = max(self.rel * abs(b), self.abs)
        return abs(a - b) <= tol

    def __eq__(self, other):
        exp = self.expected
        if isinstance(exp, (list, tuple)):
            if len(other) != len(exp):
                return False
            for a, b in zip(other, exp):
                if not self._close(a, b):
                    return False
            return True
        return self._close(other, exp)

    def __ne__(self, other):
        return not self.__eq__(other)

    def __repr__(self):
        return "approx(%r)" % (self.expected,)


def approx(expected, rel=None, abs=None):
    return _Approx(expected, rel, abs)
